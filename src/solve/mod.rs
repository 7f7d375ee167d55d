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
pub mod held_flow;
pub mod iterate;
pub mod operator;
pub mod separable;
mod sweep2d;
pub mod write_cert;

use crate::format::problem_model::{HorizonModel, ProblemModel, SystemModel};
use crate::format::problem_v1::{CostKind, Method, SignGate, Step};
use dynamics::{Air3d, Dubins3d, Dynamics, Linear};
use grid::Lattice;
use held_flow::Held;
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
    /// The problem's exact spacings, in f64 (periodic axes: P / n).
    pub spacing: Vec<f64>,
    /// Per axis: periodic.
    pub periodic: Vec<bool>,
    /// Whether the checker's `sign` check can decide cells of this problem (a linear system
    /// with an exact flow, no game, no periodic axis): only then are sign claims made.
    pub sign_claims: bool,
    /// Whether the checker's foot points are exact rationals (a linear system); nonlinear
    /// feet are enclosed with a width that grows over a finite horizon's steps.
    pub exact_feet: bool,
}

/// Why a problem cannot be solved by this solver.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error("grid.axes: the solver handles state dimensions 1 to {MAX_SOLVER_DIM}, not {0}")]
    Dimension(usize),
    #[error("solver.method: policy iteration evaluates a fixed control, which a game's inner optimum over disturbances does not allow; use value_iteration or gauss_seidel")]
    GameMethod,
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
    let fixed_point = m.horizon == HorizonModel::Infinite;
    if m.is_game() && fixed_point && opts.method == Method::PolicyIteration {
        return Err(SolveError::GameMethod);
    }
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
            // the solution has the problem's shape (its ghosts stripped)
            v.iter()
                .zip(&sol.values)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        }
        HorizonModel::Infinite => build_operator::<D>(m).residual(&add_ghosts(m, v)).0,
    }
}

/// The solver's lattice of a problem: its grid, with one ghost node at the end of every
/// periodic axis (at lo + P, standing for node 0; [`strip_ghosts`] removes them).
pub fn lattice(m: &ProblemModel) -> Lattice {
    let ghost = |a: &hjrl_check::format::problem_model::AxisModel| usize::from(a.periodic());
    Lattice::new(
        m.axes.iter().map(|a| f(&a.lo)).collect(),
        m.axes.iter().map(|a| f(&a.hi)).collect(),
        m.axes.iter().map(|a| a.nodes + ghost(a)).collect(),
    )
    .with_periodic(m.axes.iter().map(|a| a.periodic()).collect())
}

/// The problem's nodes of a grid on [`lattice`]'s nodes (the ghosts left out), C order.
pub fn strip_ghosts<T: Copy>(m: &ProblemModel, padded: &[T]) -> Vec<T> {
    if !m.any_periodic() {
        return padded.to_vec();
    }
    let g = lattice(m);
    let shape = m.shape();
    let mut out = Vec::with_capacity(m.node_count);
    for (flat, &v) in padded.iter().enumerate() {
        let idx = g.multi_index(flat);
        if idx.iter().zip(&shape).all(|(i, n)| i < n) {
            out.push(v);
        }
    }
    out
}

/// A grid of the problem's shape on [`lattice`]'s nodes: every ghost takes the value of
/// the node it stands for (index 0 on its periodic axes).
pub fn add_ghosts(m: &ProblemModel, v: &[f64]) -> Vec<f64> {
    if !m.any_periodic() {
        return v.to_vec();
    }
    let g = lattice(m);
    let shape = m.shape();
    let mut strides = vec![1usize; shape.len()];
    for k in (0..shape.len().saturating_sub(1)).rev() {
        strides[k] = strides[k + 1] * shape[k + 1];
    }
    (0..g.len)
        .map(|flat| {
            let idx = g.multi_index(flat);
            let at: usize = (idx.iter().zip(&shape).zip(&strides))
                .map(|((&i, &n), &s)| (if i == n { 0 } else { i }) * s)
                .sum();
            v.get(at).copied().unwrap_or(f64::NAN)
        })
        .collect()
}

/// The system's dynamics in f64 (Euler step unless the problem asks for the exact flow:
/// a linear nilpotent system's, or the nonlinear systems' closed form, `held_flow`).
fn dynamics(m: &ProblemModel) -> Box<dyn Dynamics> {
    match &m.system {
        SystemModel::Linear { a, b, .. } => {
            let to_f = |q: &Vec<Vec<num_rational::BigRational>>| -> Vec<Vec<f64>> {
                q.iter().map(|r| r.iter().map(f).collect()).collect()
            };
            let linear = Linear::new(to_f(a), to_f(b));
            Box::new(match m.step {
                Step::Euler => linear,
                Step::Exact => linear.with_exact_step(f(&m.dt)),
            })
        }
        SystemModel::Dubins3d { speed } => {
            let d = Dubins3d { speed: f(speed) };
            match m.step {
                Step::Euler => Box::new(d),
                Step::Exact => Box::new(Held(d)),
            }
        }
        SystemModel::Air3d {
            evader_speed,
            pursuer_speed,
        } => {
            let a = Air3d {
                evader_speed: f(evader_speed),
                pursuer_speed: f(pursuer_speed),
            };
            match m.step {
                Step::Euler => Box::new(a),
                Step::Exact => Box::new(Held(a)),
            }
        }
    }
}

/// The scheme's inputs: every (control, disturbance) pair, the control's entries first
/// (a = u * nd + d; the controls alone without a game).
fn inputs(m: &ProblemModel) -> Vec<Vec<f64>> {
    m.actions
        .iter()
        .flat_map(|u| {
            m.disturbances
                .iter()
                .map(move |d| u.iter().chain(d).map(f).collect())
        })
        .collect()
}

/// Builds the f64 operator of a validated problem (on [`lattice`]).
pub fn build_operator<const D: usize>(m: &ProblemModel) -> Operator<D> {
    let (gamma, w) = discount(m);
    let gamma = if m.cost.kind == CostKind::Reach {
        1.0
    } else {
        gamma
    };
    Operator::new(
        lattice(m),
        dynamics(m),
        OperatorParams {
            actions: inputs(m),
            dt: f(&m.dt),
            gamma,
            w,
            kind: m.cost.kind,
            mode: m.mode,
            alpha: f(&m.cost.alpha),
            radius: f(&m.cost.radius),
            coords: m.cost.coords.clone(),
            sign_gate: m.sign_gate == SignGate::Reach,
            disturbances: m.disturbances.len(),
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
    // a ghost equals its node after a synchronous sweep; after Gauss-Seidel or policy
    // evaluation it may lag: the residual and the claims read node 0's value at a seam
    op.grid.sync_ghosts(&mut it.values);
    op.grid.sync_ghosts(&mut it.policy);
    if opts.f32_output {
        it.values.iter_mut().for_each(|v| *v = f64::from(*v as f32));
    }
    let (residual, residual_node) = match m.horizon {
        HorizonModel::Infinite => {
            let (r, i) = op.residual(&it.values);
            // a ghost is node 0 of its periodic axis
            let idx = op.grid.multi_index(i);
            let idx = idx
                .iter()
                .zip(m.shape())
                .map(|(&i, n)| if i == n { 0 } else { i });
            (Some(r), Some(idx.collect()))
        }
        HorizonModel::Finite { .. } => (None, None),
    };
    Solution {
        shape: m.shape(),
        values: strip_ghosts(m, &it.values),
        policy: strip_ghosts(m, &it.policy),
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
        spacing: m.axes.iter().map(|a| f(&a.spacing())).collect(),
        periodic: m.axes.iter().map(|a| a.periodic()).collect(),
        sign_claims: hjrl_check::verify::sign::Classifier::scope(m).is_ok(),
        exact_feet: m.linear().is_some(),
    }
}
