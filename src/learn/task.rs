//! The problem data the TD loop needs, in f64 (`Task`), and uniform samples of its ROI.

use crate::format::problem_model::{HorizonModel, ProblemModel};
use crate::format::problem_v1::{CostKind, Mode};
use anyhow::bail;
use num_traits::ToPrimitive;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The dynamics, in f64.
#[derive(Clone, Debug)]
pub enum TaskSystem {
    /// f = A x + B u (row-major A: dim x dim, B: dim x m)
    Linear { a: Vec<f64>, b: Vec<f64>, m: usize },
    /// f = (v cos th, v sin th, u)
    Dubins { v: f64 },
    /// f = (-v_e + v_p cos psi + u y, v_p sin psi - u x, d - u)
    Air3d { ve: f64, vp: f64 },
}

/// The problem data the loop needs, in f64.
#[derive(Clone, Debug)]
pub struct Task {
    pub dim: usize,
    pub system: TaskSystem,
    /// the (control, disturbance) pairs, a = u * nd + d (an empty disturbance without a game)
    pub pairs: Vec<(Vec<f64>, Vec<f64>)>,
    /// disturbances per control (1 without a game)
    pub nd: usize,
    pub dt: f64,
    pub lambda: f64,
    pub gamma: f64,
    pub w: f64,
    pub alpha: f64,
    pub radius: f64,
    pub coords: Vec<usize>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    /// the period of each periodic axis (next states are wrapped into [lo, lo + P))
    pub period: Vec<Option<f64>>,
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
        use crate::format::problem_model::SystemModel;
        if p.step == crate::format::problem_v1::Step::Exact && p.linear().is_none() {
            bail!("discretization.step: the TD trainer takes the Euler step for dubins3d and air3d (the network checks do too)");
        }
        let system = match &p.system {
            SystemModel::Linear { a, b, .. } => TaskSystem::Linear {
                a: a.iter().flatten().map(f).collect(),
                b: b.iter().flatten().map(f).collect(),
                m: p.control_dim,
            },
            SystemModel::Dubins3d { speed } => TaskSystem::Dubins { v: f(speed) },
            SystemModel::Air3d {
                evader_speed,
                pursuer_speed,
            } => TaskSystem::Air3d {
                ve: f(evader_speed),
                vp: f(pursuer_speed),
            },
        };
        let floats = |v: &[num_rational::BigRational]| v.iter().map(f).collect::<Vec<f64>>();
        let pairs: Vec<(Vec<f64>, Vec<f64>)> = crate::verify::system::pairs(p)
            .into_iter()
            .map(|(u, d)| (floats(u), floats(d)))
            .collect();
        let lo: Vec<f64> = p.axes.iter().map(|x| f(&x.lo)).collect();
        let hi: Vec<f64> = p.axes.iter().map(|x| f(&x.hi)).collect();
        let (gamma, w) = crate::solve::discount(p);
        Ok(Task {
            dim: p.dim,
            system,
            nd: pairs.len() / p.actions.len().max(1),
            pairs,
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
            period: p
                .axes
                .iter()
                .map(|ax| ax.periodic().then(|| f(&(&ax.hi - &ax.lo))))
                .collect(),
            lo,
            hi,
            avoid: p.mode == Mode::Avoid,
        })
    }

    /// f(x, u_a, d_a) for the pair `a`.
    pub fn field(&self, x: &[f64], a: usize, out: &mut [f64]) {
        let (u, d) = (&self.pairs[a].0, &self.pairs[a].1);
        let first = |v: &[f64]| v.first().copied().unwrap_or(0.0);
        match &self.system {
            TaskSystem::Linear { a, b, m } => {
                for (i, o) in out.iter_mut().enumerate().take(self.dim) {
                    let ax: f64 = (0..self.dim).map(|j| a[i * self.dim + j] * x[j]).sum();
                    let bu: f64 = (0..*m).map(|j| b[i * m + j] * u[j]).sum();
                    *o = ax + bu;
                }
            }
            TaskSystem::Dubins { v } => {
                out[0] = v * x[2].cos();
                out[1] = v * x[2].sin();
                out[2] = first(u);
            }
            TaskSystem::Air3d { ve, vp } => {
                let w = first(u);
                out[0] = -ve + vp * x[2].cos() + w * x[1];
                out[1] = vp * x[2].sin() - w * x[0];
                out[2] = first(d) - w;
            }
        }
    }

    /// The Euler step x + dt f(x, u_a, d_a), clamped to the ROI on clamped axes and wrapped
    /// into [lo, lo + P) on periodic ones (as the grid's feet are).
    pub fn step(&self, x: &[f64], a: usize, fx: &mut [f64], y: &mut [f64]) {
        self.field(x, a, fx);
        for k in 0..self.dim {
            let v = x[k] + self.dt * fx[k];
            y[k] = match self.period[k] {
                // rem_euclid may round up to p: that point is lo again
                Some(p) => {
                    let w = self.lo[k] + (v - self.lo[k]).rem_euclid(p);
                    if w >= self.hi[k] {
                        self.lo[k]
                    } else {
                        w
                    }
                }
                None => v.clamp(self.lo[k], self.hi[k]),
            };
        }
    }

    /// opt_u opp_d cost(a) over the pairs (reach: min over controls of the max over
    /// disturbances; avoid the reverse).
    pub fn game(&self, mut cost: impl FnMut(usize) -> f64) -> f64 {
        let nd = self.nd.max(1);
        let mut best = 0.0;
        for (ui, first) in (0..self.pairs.len()).step_by(nd).enumerate() {
            let mut inner = 0.0;
            for a in first..(first + nd).min(self.pairs.len()) {
                let c = cost(a);
                // the disturbance plays the opposite optimum
                if a == first || self.better(inner, c) {
                    inner = c;
                }
            }
            if ui == 0 || self.better(inner, best) {
                best = inner;
            }
        }
        best
    }

    /// h(x) = alpha min(0, ||x_D|| - r).
    pub fn h(&self, x: &[f64]) -> f64 {
        let n = self.coords.iter().map(|&k| x[k] * x[k]).sum::<f64>().sqrt();
        self.alpha * (n - self.radius).min(0.0)
    }

    /// Whether `c` is better than `best` for the controls (lower for reach, higher for avoid).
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
