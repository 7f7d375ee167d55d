//! Dynamics x' = f(x, u) for the solver (untrusted, f64).
//!
//! The solver only ever calls [`Dynamics::step`] (by default the Euler step of
//! [`Dynamics::f`]). [`Linear`] is every linear system of `hjrl/problem/v1`; [`Dubins3d`]
//! and [`Air3d`] are the nonlinear ones. A game's input is the control followed by the
//! disturbance, `u = (u, d)`.

/// A vector field f(x, u).
pub trait Dynamics: Send + Sync {
    /// State dimension n.
    fn dim(&self) -> usize;
    /// Control dimension m.
    fn control_dim(&self) -> usize;
    /// Writes f(x, u) into `out` (length n).
    fn f(&self, x: &[f64], u: &[f64], out: &mut [f64]);
    /// Writes the foot point of one step of length `dt` under the constant control `u` into
    /// `out`: the Euler step x + dt f(x, u) unless the system knows its exact flow.
    fn step(&self, x: &[f64], u: &[f64], dt: f64, out: &mut [f64]) {
        self.f(x, u, out);
        for (o, xi) in out.iter_mut().zip(x) {
            *o = xi + dt * *o;
        }
    }
    /// The state coordinates that coordinate `k` of [`Dynamics::step`] reads (`k` first),
    /// when that is known: the others do not enter its arithmetic at all, so the step's
    /// coordinate k computed with any values of them is the same to the bit. `None`: unknown
    /// (every coordinate may matter).
    fn step_reads(&self, _k: usize) -> Option<Vec<usize>> {
        None
    }
}

/// x' = A x + B u, with A (n x n) and B (n x m) dense, row-major.
#[derive(Clone, Debug)]
pub struct Linear {
    n: usize,
    m: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    /// (Phi, Gamma) row-major when the step is the exact flow x -> Phi x + Gamma u.
    exact: Option<(Vec<f64>, Vec<f64>)>,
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
            exact: None,
        }
    }

    /// The same system whose [`Dynamics::step`] is the exact flow over `dt` of a constant
    /// control: Phi = sum_j A^j dt^j / j!, Gamma = sum_j A^j dt^{j+1} / (j+1)! B, the
    /// series summed until A^j vanishes (A nilpotent, validated by the problem model; the
    /// series is cut after n terms in any case).
    pub fn with_exact_step(mut self, dt: f64) -> Self {
        let n = self.n;
        let mut phi = vec![0.0; n * n];
        let mut integral = vec![0.0; n * n];
        // term = A^j dt^j / j!
        let mut term: Vec<f64> = (0..n * n)
            .map(|k| if k / n == k % n { 1.0 } else { 0.0 })
            .collect();
        for j in 0..n {
            for k in 0..n * n {
                phi[k] += term[k];
                integral[k] += term[k] * dt / (j + 1) as f64;
            }
            let mut next = vec![0.0; n * n];
            for r in 0..n {
                for c in 0..n {
                    next[r * n + c] = (0..n)
                        .map(|l| term[r * n + l] * self.a[l * n + c])
                        .sum::<f64>()
                        * dt
                        / (j + 1) as f64;
                }
            }
            term = next;
        }
        let m = self.m;
        let gamma = (0..n * m)
            .map(|k| {
                let (r, c) = (k / m, k % m);
                (0..n)
                    .map(|l| integral[r * n + l] * self.b[l * m + c])
                    .sum()
            })
            .collect();
        self.exact = Some((phi, gamma));
        self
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
    fn step_reads(&self, k: usize) -> Option<Vec<usize>> {
        // Euler: x_k + dt (sum of the nonzero A_kj x_j + ...); exact: the nonzero Phi_kj x_j
        // (`f` and `step` skip zero coefficients, so the others are never read)
        let row = match &self.exact {
            None => &self.a[k * self.n..(k + 1) * self.n],
            Some((phi, _)) => &phi[k * self.n..(k + 1) * self.n],
        };
        let mut reads = vec![k];
        reads.extend((0..self.n).filter(|&j| j != k && row[j] != 0.0));
        Some(reads)
    }
    fn step(&self, x: &[f64], u: &[f64], dt: f64, out: &mut [f64]) {
        let Some((phi, gamma)) = &self.exact else {
            self.f(x, u, out);
            for (o, xi) in out.iter_mut().zip(x) {
                *o = xi + dt * *o;
            }
            return;
        };
        for (i, o) in out.iter_mut().enumerate().take(self.n) {
            let mut s = 0.0;
            for (j, xj) in x.iter().enumerate() {
                let p = phi[i * self.n + j];
                if p != 0.0 {
                    s += p * xj;
                }
            }
            for (j, uj) in u.iter().enumerate() {
                let g = gamma[i * self.m + j];
                if g != 0.0 {
                    s += g * uj;
                }
            }
            *o = s;
        }
    }
}

/// The Dubins car: x' = v cos th, y' = v sin th, th' = u.
#[derive(Clone, Debug)]
pub struct Dubins3d {
    pub speed: f64,
}

impl Dynamics for Dubins3d {
    fn dim(&self) -> usize {
        3
    }
    fn control_dim(&self) -> usize {
        1
    }
    fn f(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        let (s, c) = x[2].sin_cos();
        out[0] = self.speed * c;
        out[1] = self.speed * s;
        out[2] = u[0];
    }
    fn step_reads(&self, k: usize) -> Option<Vec<usize>> {
        Some(if k == 2 { vec![2] } else { vec![k, 2] })
    }
}

/// Air3D, the evader's frame: x' = -v_e + v_p cos psi + u y, y' = v_p sin psi - u x,
/// psi' = d - u, with the input (u, d).
#[derive(Clone, Debug)]
pub struct Air3d {
    pub evader_speed: f64,
    pub pursuer_speed: f64,
}

impl Dynamics for Air3d {
    fn dim(&self) -> usize {
        3
    }
    fn control_dim(&self) -> usize {
        2
    }
    fn f(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        let (s, c) = x[2].sin_cos();
        out[0] = -self.evader_speed + self.pursuer_speed * c + u[0] * x[1];
        out[1] = self.pursuer_speed * s - u[0] * x[0];
        out[2] = u[1] - u[0];
    }
    fn step_reads(&self, k: usize) -> Option<Vec<usize>> {
        Some(match k {
            0 => vec![0, 1, 2],
            1 => vec![1, 0, 2],
            _ => vec![2],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dubins_and_air3d() {
        let mut out = [0.0; 3];
        Dubins3d { speed: 2.0 }.f(&[1.0, 1.0, 0.0], &[0.5], &mut out);
        assert_eq!(out, [2.0, 0.0, 0.5]);
        let air = Air3d {
            evader_speed: 5.0,
            pursuer_speed: 4.0,
        };
        // psi = 0: x' = -5 + 4 + u y, y' = -u x, psi' = d - u
        air.f(&[2.0, 3.0, 0.0], &[1.0, -1.0], &mut out);
        assert_eq!(out, [2.0, -2.0, -2.0]);
    }

    #[test]
    fn double_integrator() {
        let d = Linear::new(
            vec![vec![0.0, 1.0], vec![0.0, 0.0]],
            vec![vec![0.0], vec![1.0]],
        );
        let mut out = [0.0; 2];
        d.f(&[3.0, -2.0], &[1.0], &mut out);
        assert_eq!(out, [-2.0, 1.0]);
        // Euler: (3 - 0.5 * 2, -2 + 0.5)
        d.step(&[3.0, -2.0], &[1.0], 0.5, &mut out);
        assert_eq!(out, [2.0, -1.5]);
        // exact: p + v dt + u dt^2 / 2, v + u dt
        let e = d.clone().with_exact_step(0.5);
        e.step(&[3.0, -2.0], &[1.0], 0.5, &mut out);
        assert_eq!(out, [2.125, -1.5]);
    }
}
