//! The exact flow of a nilpotent linear system x' = A x + B u, in exact rationals, enclosed.
//!
//! When A^n = 0 (every integrator chain of `hjrl/problem/v1`; checked exactly here), the
//! matrix exponential is the finite sum e^{A t} = sum_{j<n} A^j t^j / j!, so:
//! - a step of length tau under a constant control u is the affine map
//!   x -> Phi x + Gamma u, Phi = e^{A tau}, Gamma = (int_0^tau e^{A s} ds) B
//!   = sum_{j<n} A^j tau^{j+1} / (j+1)! B, computed exactly and then enclosed;
//! - e^{A^T t} d = sum_{j<n} c_j t^j with c_j = (A^T)^j d / j!, a polynomial in t that is
//!   evaluated in interval arithmetic for an interval t (the time slabs of `sign`).
//!
//! A non-nilpotent A is refused (`None`): its exponential would need a remainder bound this
//! module does not implement, and the sign check then reports every cell undecided.

use super::exact::enclose;
use super::ival::{self, Ival};
use crate::format::problem_model::QMatrix;
use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Zero};

/// An interval matrix, row-major.
pub type IMatrix = Vec<Vec<Ival>>;

/// The exact flow data of a nilpotent linear system.
#[derive(Clone, Debug)]
pub struct Flow {
    pub n: usize,
    pub m: usize,
    /// A^j / j! for j = 0..n (exact); A^n = 0.
    a_terms: Vec<QMatrix>,
    b: QMatrix,
    /// the terms and B, enclosed once
    terms_enc: Vec<IMatrix>,
    b_enc: IMatrix,
}

fn q_int(k: usize) -> BigRational {
    BigRational::from_integer(BigInt::from(k))
}

fn matmul(x: &QMatrix, y: &QMatrix) -> QMatrix {
    let (r, k, c) = (x.len(), y.len(), y.first().map_or(0, |row| row.len()));
    (0..r)
        .map(|i| {
            (0..c)
                .map(|j| (0..k).fold(BigRational::zero(), |s, l| s + &x[i][l] * &y[l][j]))
                .collect()
        })
        .collect()
}

fn scale(x: &QMatrix, s: &BigRational) -> QMatrix {
    x.iter()
        .map(|r| r.iter().map(|v| v * s).collect())
        .collect()
}

fn add(x: &QMatrix, y: &QMatrix) -> QMatrix {
    x.iter()
        .zip(y)
        .map(|(a, b)| a.iter().zip(b).map(|(p, q)| p + q).collect())
        .collect()
}

fn enclose_matrix(x: &QMatrix) -> IMatrix {
    x.iter().map(|r| r.iter().map(enclose).collect()).collect()
}

impl Flow {
    /// The flow data, or `None` when A is not nilpotent.
    pub fn new(a: &QMatrix, b: &QMatrix) -> Option<Flow> {
        let n = a.len();
        let m = b.first().map_or(0, |r| r.len());
        let identity: QMatrix = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        if i == j {
                            BigRational::one()
                        } else {
                            BigRational::zero()
                        }
                    })
                    .collect()
            })
            .collect();
        let mut terms = vec![identity];
        let mut power = a.clone();
        for j in 1..=n {
            if j == n {
                // A^n must vanish exactly
                if power.iter().flatten().any(|v| !v.is_zero()) {
                    return None;
                }
                break;
            }
            let fact: BigRational = (1..=j).map(q_int).fold(BigRational::one(), |p, k| p * k);
            terms.push(scale(&power, &(BigRational::one() / fact)));
            power = matmul(&power, a);
        }
        Some(Flow {
            n,
            m,
            terms_enc: terms.iter().map(enclose_matrix).collect(),
            b_enc: enclose_matrix(b),
            a_terms: terms,
            b: b.clone(),
        })
    }

    /// (Phi, Gamma) of a step of exact length `tau`, exactly: the step maps x to
    /// Phi x + Gamma u under the constant control u.
    pub fn step_exact(&self, tau: &BigRational) -> (QMatrix, QMatrix) {
        let zero_n: QMatrix = vec![vec![BigRational::zero(); self.n]; self.n];
        let mut phi = zero_n.clone();
        let mut integral = zero_n;
        let mut tau_pow = BigRational::one(); // tau^j
        for (j, term) in self.a_terms.iter().enumerate() {
            phi = add(&phi, &scale(term, &tau_pow));
            // A^j / j! * tau^{j+1} / (j+1)
            let coeff = &tau_pow * tau / q_int(j + 1);
            integral = add(&integral, &scale(term, &coeff));
            tau_pow = &tau_pow * tau;
        }
        let gamma = matmul(&integral, &self.b);
        (phi, gamma)
    }

    /// (Phi, Gamma) of a step of exact length `tau`, enclosed entrywise.
    pub fn step(&self, tau: &BigRational) -> (IMatrix, IMatrix) {
        let (phi, gamma) = self.step_exact(tau);
        (enclose_matrix(&phi), enclose_matrix(&gamma))
    }

    /// The coefficients c_j (j < n) of e^{A^T t} d = sum_j c_j t^j, for an interval vector d.
    pub fn adjoint_coeffs(&self, d: &[Ival]) -> Vec<Vec<Ival>> {
        self.a_terms
            .iter()
            .map(|term| {
                let t = enclose_matrix(term);
                // (A^j/j!)^T d
                (0..self.n)
                    .map(|col| {
                        (0..self.n).fold(ival::ZERO, |s, row| t[row][col].mul_add(d[row], s))
                    })
                    .collect()
            })
            .collect()
    }

    /// B^T c for an interval vector c (the control-side coefficients of a polynomial).
    pub fn b_transpose(&self, c: &[Ival]) -> Vec<Ival> {
        let b = enclose_matrix(&self.b);
        (0..self.m)
            .map(|j| (0..self.n).fold(ival::ZERO, |s, i| b[i][j].mul_add(c[i], s)))
            .collect()
    }

    /// (int_0^t e^{A s} ds) B for an interval t >= 0, enclosed: sum_j A^j/j! t^{j+1}/(j+1) B,
    /// evaluated term by term in interval arithmetic (every t in the interval is covered).
    pub fn gamma_at(&self, t: Ival) -> IMatrix {
        let mut integral: IMatrix = vec![vec![ival::ZERO; self.n]; self.n];
        let mut t_pow = t; // t^{j+1}
        for (j, term) in self.terms_enc.iter().enumerate() {
            let c = t_pow / ival::point_u64(j as u64 + 1).unwrap_or(ival::ENTIRE);
            for (row, trow) in integral.iter_mut().zip(term) {
                for (o, &a) in row.iter_mut().zip(trow) {
                    *o = a.mul_add(c, *o);
                }
            }
            t_pow *= t;
        }
        (0..self.n)
            .map(|i| {
                (0..self.m)
                    .map(|k| {
                        (0..self.n).fold(ival::ZERO, |s, l| {
                            integral[i][l].mul_add(self.b_enc[l][k], s)
                        })
                    })
                    .collect()
            })
            .collect()
    }

    /// e^{A t} for an interval t, enclosed (Horner in t over the exact terms).
    pub fn exp_at(&self, t: Ival) -> IMatrix {
        let terms = &self.terms_enc;
        let mut out: IMatrix = vec![vec![ival::ZERO; self.n]; self.n];
        for term in terms.iter().rev() {
            for i in 0..self.n {
                for j in 0..self.n {
                    out[i][j] = out[i][j].mul_add(t, term[i][j]);
                }
            }
        }
        out
    }
}

/// Evaluates sum_j c_j t^j (vector coefficients) at an interval t by Horner's rule.
pub fn eval_poly(coeffs: &[Vec<Ival>], t: Ival) -> Vec<Ival> {
    let len = coeffs.first().map_or(0, |c| c.len());
    let mut out = vec![ival::ZERO; len];
    for c in coeffs.iter().rev() {
        for (o, &ci) in out.iter_mut().zip(c) {
            *o = o.mul_add(t, ci);
        }
    }
    out
}

/// y = M x + c (interval matrix-vector product).
pub fn affine(mat: &IMatrix, x: &[Ival], c: &[Ival]) -> Vec<Ival> {
    mat.iter()
        .zip(c)
        .map(|(row, &ci)| row.iter().zip(x).fold(ci, |s, (&a, &b)| a.mul_add(b, s)))
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_cmp)]
mod tests {
    use super::*;

    fn q(n: i64, d: i64) -> BigRational {
        BigRational::new(n.into(), d.into())
    }

    fn di() -> (QMatrix, QMatrix) {
        (
            vec![vec![q(0, 1), q(1, 1)], vec![q(0, 1), q(0, 1)]],
            vec![vec![q(0, 1)], vec![q(1, 1)]],
        )
    }

    #[test]
    fn double_integrator_step_is_exact() {
        let (a, b) = di();
        let f = Flow::new(&a, &b).unwrap();
        let (phi, gamma) = f.step(&q(1, 2));
        // Phi = [[1, 1/2], [0, 1]], Gamma = [1/8, 1/2]
        assert_eq!(phi[0][1], ival::point(0.5).unwrap());
        assert_eq!(phi[1][1], ival::ONE);
        assert_eq!(gamma[0][0], ival::point(0.125).unwrap());
        assert_eq!(gamma[1][0], ival::point(0.5).unwrap());
    }

    #[test]
    fn non_nilpotent_is_refused() {
        let a = vec![vec![q(1, 1)]];
        assert!(Flow::new(&a, &vec![vec![q(1, 1)]]).is_none());
    }

    #[test]
    fn adjoint_polynomial() {
        let (a, b) = di();
        let f = Flow::new(&a, &b).unwrap();
        // e^{A^T t} d for d = (1, 0): (1, t)
        let c = f.adjoint_coeffs(&[ival::ONE, ival::ZERO]);
        let v = eval_poly(&c, ival::point(3.0).unwrap());
        assert_eq!(v[0], ival::ONE);
        assert_eq!(v[1], ival::point(3.0).unwrap());
        // B^T (e^{A^T t} d) = t
        assert_eq!(f.b_transpose(&v)[0], ival::point(3.0).unwrap());
        let e = f.exp_at(ival::point(2.0).unwrap());
        assert_eq!(e[0][1], ival::point(2.0).unwrap());
    }

    #[test]
    fn gamma_at_encloses_the_exact_step_on_an_interval() {
        let (a, b) = di();
        let f = Flow::new(&a, &b).unwrap();
        // Gamma(t) = [t^2/2, t]: at t = 1/2 exactly, and over [1/4, 1/2] it contains both ends
        let g = f.gamma_at(ival::point(0.5).unwrap());
        assert_eq!(g[0][0], ival::point(0.125).unwrap());
        assert_eq!(g[1][0], ival::point(0.5).unwrap());
        let g = f.gamma_at(ival::hull(
            ival::point(0.25).unwrap(),
            ival::point(0.5).unwrap(),
        ));
        for t in [0.25f64, 0.375, 0.5] {
            assert!(g[0][0].contains(t * t / 2.0) && g[1][0].contains(t));
        }
    }
}
