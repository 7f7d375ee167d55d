//! `hjrl/problem/v1`: the problem file, exactly as it is written on disk.
//!
//! Plain data mirroring the JSON: no defaults that change meaning, `deny_unknown_fields`
//! everywhere, every real number a [`Dec`]. Semantic validation (dimensions agree, `dt`
//! divides `T`, limits) lives in [`crate::format::problem_model`].

use super::decimal::Dec;
use serde::{Deserialize, Serialize};

/// Schema identifier of this format.
pub const PROBLEM_SCHEMA: &str = "hjrl/problem/v1";

/// A reachability problem: dynamics, controls, running cost, discount, horizon and grid.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Problem {
    /// Always `"hjrl/problem/v1"`.
    pub schema: String,
    /// A short name, for reports only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Free text, for reports only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    pub system: System,
    pub controls: Controls,
    /// The disturbance box D and its finite action set (a game: the operator takes the
    /// controls' optimum of the disturbances' opposite optimum). Absent: no disturbance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbances: Option<Controls>,
    pub cost: Cost,
    /// `reach`: minimize over actions (some control reaches the target);
    /// `avoid`: maximize (every control reaches it; paper, remark on avoid problems).
    pub mode: Mode,
    /// Discount rate lambda >= 0 (paper, "Relative Exponential Discount").
    pub lambda: Dec,
    /// Time step dt > 0 of the scheme (the paper's Delta tau).
    pub dt: Dec,
    pub horizon: Horizon,
    pub grid: Grid,
    /// The scheme's discretization choices (absent: the paper's scheme, Euler foot points
    /// and no sign gate). Part of the discrete operator, so the checker reads it too.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub discretization: Option<Discretization>,
    /// How to solve; not part of the mathematical problem.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<SolverSettings>,
}

/// The dynamics x' = f(x, u).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct System {
    pub kind: SystemKind,
    /// `linear` only: the n x n matrix A of x' = A x + B u, row by row.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a: Option<Vec<Vec<Dec>>>,
    /// `linear` only: the n x m matrix B of x' = A x + B u, row by row.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub b: Option<Vec<Vec<Dec>>>,
    /// `dubins3d` only: the constant forward speed v > 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<Dec>,
    /// `air3d` only: the evader's forward speed v_e > 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evader_speed: Option<Dec>,
    /// `air3d` only: the pursuer's forward speed v_p > 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pursuer_speed: Option<Dec>,
}

/// The systems known by name: four linear ones and two nonlinear ones (each a visible edit
/// to the checker's system abstraction, `verify/system.rs`).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum SystemKind {
    /// 2D: x1' = x2, x2' = u (paper, eq. "double-int").
    DoubleIntegrator,
    /// 4D: (px, py, vx, vy), p' = v, v' = u, u in R^2 (appendix, eq. 4D).
    PlanarDoubleIntegrator,
    /// 6D: (px, py, vx, vy, ax, ay), p' = v, v' = a, a' = j, j in R^2 (appendix, eq. 6D).
    ChainedIntegrator,
    /// x' = A x + B u with A and B given.
    Linear,
    /// 3D Dubins car: (x, y, th), x' = v cos th, y' = v sin th, th' = u (u the turn rate).
    Dubins3d,
    /// 3D relative dynamics of an evader (control: its turn rate u) and a pursuer
    /// (disturbance: its turn rate d), in the evader's frame (x, y, psi):
    /// x' = -v_e + v_p cos psi + u y, y' = v_p sin psi - u x, psi' = d - u.
    Air3d,
}

/// The control box U (continuous semantics) and the finite action set of the scheme.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Controls {
    /// U = [lo_1, hi_1] x ... x [lo_m, hi_m].
    #[serde(rename = "box")]
    pub bounds: ControlBox,
    /// The actions the scheme minimizes (maximizes) over; each lies in the box.
    pub actions: Vec<Vec<Dec>>,
}

/// An axis-aligned box.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ControlBox {
    pub lo: Vec<Dec>,
    pub hi: Vec<Dec>,
}

/// The running cost.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Cost {
    pub kind: CostKind,
    /// `travel` only: the scale alpha > 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<Dec>,
    /// Radius r > 0 of the open target disk {||x_D|| < r}.
    pub radius: Dec,
    /// The state coordinates D (0-based) whose Euclidean norm defines the target.
    pub coords: Vec<usize>,
}

/// Which running cost.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum CostKind {
    /// The paper's travel cost h(x) = alpha min(0, ||x_D|| - r) (eq. "travel-cost").
    Travel,
    /// The classical reach cost l(x) = ||x_D|| - r with R <- min(l, min_u R(next)).
    Reach,
}

/// Optimization direction over actions.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    Reach,
    Avoid,
}

/// `"infinite"`: the stationary discounted fixed point (needs lambda > 0);
/// `{"finite": "T"}`: K = T/dt steps of the recursion from V = 0.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Horizon {
    Infinite,
    Finite(Dec),
}

/// A uniform Cartesian grid; node i of axis k at lo_k + i (hi_k - lo_k) / (n_k - 1).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Grid {
    pub axes: Vec<Axis>,
    /// The boundary of every axis that does not name its own (absent: `clamp`, the paper's
    /// treatment). Until problem files had per-axis boundaries this field was required.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boundary: Option<Boundary>,
}

/// One grid axis.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Axis {
    pub lo: Dec,
    pub hi: Dec,
    /// Number of nodes, at least 2.
    pub nodes: u64,
    /// This axis's boundary (absent: the grid's `boundary`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boundary: Option<Boundary>,
}

/// Boundary treatment of off-grid queries, per axis.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum Boundary {
    /// Foot points are clamped to [lo, hi]; nodes lo + i (hi - lo) / (n - 1).
    #[default]
    Clamp,
    /// The axis is a circle of period P = hi - lo (an angle): foot coordinates are taken
    /// modulo P; nodes lo + i P / n, i < n (hi is node 0 again, not a node of its own).
    Periodic,
}

/// Discretization choices of the semi-Lagrangian scheme (proofs-notes/semantics.md,
/// "Discretizations").
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Discretization {
    /// Foot points: `euler` (x + dt f(x, u), the paper's; the default) or `exact` (the exact
    /// flow of x' = Ax + Bu over dt under the constant action; A must be nilpotent).
    #[serde(default)]
    pub step: Step,
    /// `none` (the default) or `reach`: the continuation of the travel cost is kept only where
    /// the classical reach recursion R (same grid, same foot points, R_0 = l) is negative at
    /// the foot point, and is 0 elsewhere; keeps the zero set sharp (finite horizon, travel
    /// cost only).
    #[serde(default)]
    pub sign_gate: SignGate,
}

/// How foot points are computed.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum Step {
    /// y = x + dt f(x, u) (paper).
    #[default]
    Euler,
    /// The exact flow over dt with the input held constant: y = e^{A dt} x +
    /// (int_0^dt e^{A s} ds) B u for a linear system (A nilpotent), the closed-form flow for
    /// `dubins3d` and `air3d` (the heading moves linearly over the step).
    Exact,
}

/// Whether the travel-cost continuation is gated by the sign of a reach-cost companion.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum SignGate {
    /// No gate (paper).
    #[default]
    None,
    /// Gate by the reach-cost recursion.
    Reach,
}

/// Solver settings (how to solve, not what).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct SolverSettings {
    /// Stop when the sup-norm change of one sweep is below this (paper: 1e-6).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerance: Option<Dec>,
    /// Iteration cap (paper: 2000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_iterations: Option<u64>,
    /// `value_iteration` (the paper's synchronous iteration), `gauss_seidel` or
    /// `policy_iteration`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub method: Option<Method>,
}

/// Fixed-point method for infinite-horizon problems.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Synchronous value iteration V <- T V (the paper's method).
    ValueIteration,
    /// In-place Gauss-Seidel sweeps (alternating direction).
    GaussSeidel,
    /// Howard's policy iteration with exact policy evaluation.
    PolicyIteration,
}
