//! UNTRUSTED: the f64 semi-Lagrangian solver behind `hjrl solve`.
//!
//! Nothing here is relied on by the checker: the solver's numbers are claims. The layout
//! follows the math: [`dynamics`] (the vector field), [`grid`] (interpolation),
//! [`operator`] (the discrete Bellman operator T), [`iterate`] (value iteration,
//! Gauss-Seidel, policy iteration, the finite-horizon recursion), [`write_cert`]
//! (the certificate, written atomically); [`sweep2d`] (the 2-D two-action sweep in AVX2, the same
//! bits); [`axis_feet`] and [`separable`] (the sweep of a
//! grid too large for a cache of feet: per-axis tables, one-dimensional passes).

pub mod axis_feet;
pub mod dynamics;
pub mod grid;
pub mod iterate;
pub mod operator;
pub mod separable;
mod sweep2d;
pub mod write_cert;

use crate::format::problem_model::{HorizonModel, ProblemModel};
use crate::format::problem_v1::{CostKind, Method, SignGate, Step};
use dynamics::Linear;
use grid::Lattice;
use iterate::{Iterated, Progress};
use num_traits::ToPrimitive;
use operator::{Operator, OperatorParams};
use std::time::Instant;

/// Largest state dimension the solver handles (2^D interpolation corners).
pub const MAX_SOLVER_DIM: usize = 8;

/// How to solve.
#[derive(Clone, Debug)]
pub struct SolveOptions {
    pub method: Method,
    /// Stopping tolerance (value iteration: sup change; accelerated: Bellman residual).
    pub tolerance: f64,
    pub max_iterations: u64,
    /// Ship float32 values: the values are rounded to f32 before the residual is computed.
    pub f32_output: bool,
}

impl SolveOptions {
    /// The problem's own settings.
    pub fn from_model(m: &ProblemModel) -> Self {
        SolveOptions {
            method: m.solver.method,
            tolerance: m.solver.tolerance.as_str().parse().unwrap_or(1e-6),
            max_iterations: m.solver.max_iterations,
            f32_output: false,
        }
    }
}

/// A solved problem.
#[derive(Clone, Debug)]
pub struct Solution {
    pub shape: Vec<usize>,
    pub values: Vec<f64>,
    pub policy: Vec<u16>,
    /// "value_iteration", "gauss_seidel", "policy_iteration" or "finite_horizon"
    pub method: String,
    pub iterations: u64,
    pub sweeps: u64,
    pub final_change: f64,
    pub converged: bool,
    /// max_i |(T V)_i - V_i| in f64 (infinite horizon), else `None`
    pub residual: Option<f64>,
    /// node where the residual is attained
    pub residual_node: Option<Vec<usize>>,
    /// gamma = e^{-lambda dt} in f64
    pub gamma: f64,
    pub seconds: f64,
    pub threads: usize,
}

/// Why a problem cannot be solved by this solver.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error("grid.axes: the solver handles state dimensions 1 to {MAX_SOLVER_DIM}, not {0}")]
    Dimension(usize),
}

fn f(q: &num_rational::BigRational) -> f64 {
    q.to_f64().unwrap_or(f64::NAN)
}

/// gamma = e^{-lambda dt} and w = (1 - gamma)/lambda (w = dt for lambda = 0), in f64.
pub fn discount(m: &ProblemModel) -> (f64, f64) {
    let (lambda, dt) = (f(&m.lambda), f(&m.dt));
    if lambda == 0.0 {
        (1.0, dt)
    } else {
        ((-lambda * dt).exp(), -(-lambda * dt).exp_m1() / lambda)
    }
}

/// Solves a validated problem.
pub fn solve(
    m: &ProblemModel,
    opts: &SolveOptions,
    progress: Progress<'_>,
) -> Result<Solution, SolveError> {
    match m.dim {
        1 => Ok(solve_d::<1>(m, opts, progress)),
        2 => Ok(solve_d::<2>(m, opts, progress)),
        3 => Ok(solve_d::<3>(m, opts, progress)),
        4 => Ok(solve_d::<4>(m, opts, progress)),
        5 => Ok(solve_d::<5>(m, opts, progress)),
        6 => Ok(solve_d::<6>(m, opts, progress)),
        7 => Ok(solve_d::<7>(m, opts, progress)),
        8 => Ok(solve_d::<8>(m, opts, progress)),
        d => Err(SolveError::Dimension(d)),
    }
}

/// An f64 estimate (not a proof) of the distance the checker's `bellman_residual` /
/// `finite_horizon` row measures for an arbitrary grid `v` of the problem's shape (one another
/// tool computed, say): max_i |v_i - (T v)_i| for an infinite horizon, max_i |v_i - (R^K
/// init)_i| for a finite one (the problem's own K-step recursion, solved here).
pub fn distance_to_scheme(m: &ProblemModel, v: &[f64]) -> Result<f64, SolveError> {
    match m.dim {
        1 => Ok(distance_d::<1>(m, v)),
        2 => Ok(distance_d::<2>(m, v)),
        3 => Ok(distance_d::<3>(m, v)),
        4 => Ok(distance_d::<4>(m, v)),
        5 => Ok(distance_d::<5>(m, v)),
        6 => Ok(distance_d::<6>(m, v)),
        7 => Ok(distance_d::<7>(m, v)),
        8 => Ok(distance_d::<8>(m, v)),
        d => Err(SolveError::Dimension(d)),
    }
}

fn distance_d<const D: usize>(m: &ProblemModel, v: &[f64]) -> f64 {
    match m.horizon {
        HorizonModel::Finite { .. } => {
            let sol = solve_d::<D>(m, &SolveOptions::from_model(m), &|_, _| {});
            v.iter()
                .zip(&sol.values)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        }
        HorizonModel::Infinite => build_operator::<D>(m).residual(v).0,
    }
}

/// Builds the f64 operator of a validated problem.
pub fn build_operator<const D: usize>(m: &ProblemModel) -> Operator<D> {
    let grid = Lattice::new(
        m.axes.iter().map(|a| f(&a.lo)).collect(),
        m.axes.iter().map(|a| f(&a.hi)).collect(),
        m.axes.iter().map(|a| a.nodes).collect(),
    );
    let (a, b) = m.linear();
    let to_f = |q: &Vec<Vec<num_rational::BigRational>>| -> Vec<Vec<f64>> {
        q.iter().map(|r| r.iter().map(f).collect()).collect()
    };
    let linear = Linear::new(to_f(a), to_f(b));
    let dynamics = Box::new(match m.step {
        Step::Euler => linear,
        Step::Exact => linear.with_exact_step(f(&m.dt)),
    });
    let (gamma, w) = discount(m);
    let gamma = if m.cost.kind == CostKind::Reach {
        1.0
    } else {
        gamma
    };
    Operator::new(
        grid,
        dynamics,
        OperatorParams {
            actions: m
                .actions
                .iter()
                .map(|u| u.iter().map(f).collect())
                .collect(),
            dt: f(&m.dt),
            gamma,
            w,
            kind: m.cost.kind,
            mode: m.mode,
            alpha: f(&m.cost.alpha),
            radius: f(&m.cost.radius),
            coords: m.cost.coords.clone(),
            sign_gate: m.sign_gate == SignGate::Reach,
        },
    )
}

/// [`solve`] in `D` dimensions, run on a worker of rayon's pool: every sweep's parallel
/// split then starts from inside the pool instead of being handed to it and waited for
/// (20-25% of a Stage II sweep on this machine, `benches/solve.rs`).
fn solve_d<const D: usize>(
    m: &ProblemModel,
    opts: &SolveOptions,
    progress: Progress<'_>,
) -> Solution {
    rayon::scope(|_| solve_in_pool::<D>(m, opts, progress))
}

fn solve_in_pool<const D: usize>(
    m: &ProblemModel,
    opts: &SolveOptions,
    progress: Progress<'_>,
) -> Solution {
    let start = Instant::now();
    let op = build_operator::<D>(m);
    let (it, method): (Iterated, &str) = match m.horizon {
        HorizonModel::Finite { steps, .. } => {
            let init = match m.cost.kind {
                CostKind::Travel => vec![0.0; op.grid.len],
                CostKind::Reach => op.cost.clone(),
            };
            (
                iterate::finite_horizon(&op, init, steps, progress),
                "finite_horizon",
            )
        }
        HorizonModel::Infinite => match opts.method {
            Method::ValueIteration => (
                iterate::value_iteration(&op, opts.tolerance, opts.max_iterations, progress),
                "value_iteration",
            ),
            Method::GaussSeidel => (
                iterate::gauss_seidel(&op, opts.tolerance, opts.max_iterations, progress),
                "gauss_seidel",
            ),
            Method::PolicyIteration => (
                iterate::policy_iteration(&op, opts.tolerance, opts.max_iterations, progress),
                "policy_iteration",
            ),
        },
    };
    let mut it = it;
    if opts.f32_output {
        it.values.iter_mut().for_each(|v| *v = f64::from(*v as f32));
    }
    let (residual, residual_node) = match m.horizon {
        HorizonModel::Infinite => {
            let (r, i) = op.residual(&it.values);
            (Some(r), Some(op.grid.multi_index(i)))
        }
        HorizonModel::Finite { .. } => (None, None),
    };
    Solution {
        shape: m.shape(),
        values: it.values,
        policy: it.policy,
        method: method.to_string(),
        iterations: it.iterations,
        sweeps: it.sweeps,
        final_change: it.final_change,
        converged: it.converged,
        residual,
        residual_node,
        gamma: op.gamma,
        seconds: start.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
    }
}
