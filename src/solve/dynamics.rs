//! Dynamics x' = f(x, u) for the solver (untrusted, f64).
//!
//! The trait is the extension point for nonlinear systems: the solver only ever calls
//! [`Dynamics::f`]. Every system of `hjrl/problem/v1` is [`Linear`].

/// A vector field f(x, u).
pub trait Dynamics: Send + Sync {
    /// State dimension n.
    fn dim(&self) -> usize;
    /// Control dimension m.
    fn control_dim(&self) -> usize;
    /// Writes f(x, u) into `out` (length n).
    fn f(&self, x: &[f64], u: &[f64], out: &mut [f64]);
}

/// x' = A x + B u, with A (n x n) and B (n x m) dense, row-major.
#[derive(Clone, Debug)]
pub struct Linear {
    n: usize,
    m: usize,
    a: Vec<f64>,
    b: Vec<f64>,
}

impl Linear {
    /// Builds the system from row-major A and B.
    pub fn new(a: Vec<Vec<f64>>, b: Vec<Vec<f64>>) -> Self {
        let n = a.len();
        let m = b.first().map_or(0, |r| r.len());
        Linear {
            n,
            m,
            a: a.into_iter().flatten().collect(),
            b: b.into_iter().flatten().collect(),
        }
    }
}

impl Dynamics for Linear {
    fn dim(&self) -> usize {
        self.n
    }
    fn control_dim(&self) -> usize {
        self.m
    }
    fn f(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate().take(self.n) {
            let mut s = 0.0;
            for (j, xj) in x.iter().enumerate() {
                let aij = self.a[i * self.n + j];
                if aij != 0.0 {
                    s += aij * xj;
                }
            }
            for (j, uj) in u.iter().enumerate() {
                let bij = self.b[i * self.m + j];
                if bij != 0.0 {
                    s += bij * uj;
                }
            }
            *o = s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_integrator() {
        let d = Linear::new(
            vec![vec![0.0, 1.0], vec![0.0, 0.0]],
            vec![vec![0.0], vec![1.0]],
        );
        let mut out = [0.0; 2];
        d.f(&[3.0, -2.0], &[1.0], &mut out);
        assert_eq!(out, [-2.0, 1.0]);
    }
}
