//! The problem data the TD loop needs, in f64 (`Task`), and uniform samples of its ROI.

use crate::format::problem_model::{HorizonModel, ProblemModel};
use crate::format::problem_v1::{CostKind, Mode};
use anyhow::bail;
use num_traits::ToPrimitive;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The problem data the loop needs, in f64.
#[derive(Clone, Debug)]
pub struct Task {
    pub dim: usize,
    pub a: Vec<f64>,
    pub b: Vec<f64>,
    pub m: usize,
    pub actions: Vec<Vec<f64>>,
    pub dt: f64,
    pub lambda: f64,
    pub gamma: f64,
    pub w: f64,
    pub alpha: f64,
    pub radius: f64,
    pub coords: Vec<usize>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    pub avoid: bool,
    /// z = scale x + offset: the ROI mapped to [-1, 1]
    pub in_scale: Vec<f64>,
    pub in_offset: Vec<f64>,
}

fn f(q: &num_rational::BigRational) -> f64 {
    q.to_f64().unwrap_or(f64::NAN)
}

impl Task {
    /// The task of a validated problem: travel cost, infinite horizon.
    pub fn new(p: &ProblemModel) -> anyhow::Result<Task> {
        if p.cost.kind != CostKind::Travel {
            bail!("cost.kind: the TD trainer learns the travel-cost value");
        }
        if p.horizon != HorizonModel::Infinite {
            bail!("horizon: the TD trainer learns the stationary (infinite-horizon) value");
        }
        let Some((a, b)) = p.linear() else {
            bail!("system.kind: the TD trainer learns linear systems only (nonlinear systems are solved on grids; issue 18)");
        };
        if p.is_game() || p.any_periodic() {
            bail!("the TD trainer does not learn games or periodic axes yet (they are solved on grids)");
        }
        let lo: Vec<f64> = p.axes.iter().map(|x| f(&x.lo)).collect();
        let hi: Vec<f64> = p.axes.iter().map(|x| f(&x.hi)).collect();
        let (gamma, w) = crate::solve::discount(p);
        Ok(Task {
            dim: p.dim,
            a: a.iter().flatten().map(f).collect(),
            b: b.iter().flatten().map(f).collect(),
            m: p.control_dim,
            actions: p
                .actions
                .iter()
                .map(|u| u.iter().map(f).collect())
                .collect(),
            dt: f(&p.dt),
            lambda: f(&p.lambda),
            gamma,
            w,
            alpha: f(&p.cost.alpha),
            radius: f(&p.cost.radius),
            coords: p.cost.coords.clone(),
            in_scale: lo.iter().zip(&hi).map(|(l, h)| 2.0 / (h - l)).collect(),
            in_offset: lo
                .iter()
                .zip(&hi)
                .map(|(l, h)| -(h + l) / (h - l))
                .collect(),
            lo,
            hi,
            avoid: p.mode == Mode::Avoid,
        })
    }

    /// f(x, u) = A x + B u.
    pub fn field(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate().take(self.dim) {
            let ax: f64 = (0..self.dim).map(|j| self.a[i * self.dim + j] * x[j]).sum();
            let bu: f64 = (0..self.m).map(|j| self.b[i * self.m + j] * u[j]).sum();
            *o = ax + bu;
        }
    }

    /// h(x) = alpha min(0, ||x_D|| - r).
    pub fn h(&self, x: &[f64]) -> f64 {
        let n = self.coords.iter().map(|&k| x[k] * x[k]).sum::<f64>().sqrt();
        self.alpha * (n - self.radius).min(0.0)
    }

    pub(super) fn better(&self, c: f64, best: f64) -> bool {
        if self.avoid {
            c > best
        } else {
            c < best
        }
    }

    pub(super) fn map_in(&self, x: &[f64], out: &mut Vec<f32>) {
        for ((s, o), xk) in self.in_scale.iter().zip(&self.in_offset).zip(x) {
            out.push((s * xk + o) as f32);
        }
    }
}

/// Draws an iid uniform sample of `n` states of the ROI (for dense residual estimates).
pub fn uniform_states(task: &Task, n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n * task.dim)
        .map(|j| {
            let k = j % task.dim;
            rng.random_range(task.lo[k]..=task.hi[k])
        })
        .collect()
}
