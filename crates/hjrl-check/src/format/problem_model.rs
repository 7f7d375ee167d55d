//! The validated problem: every field checked, every real number an exact rational.
//!
//! [`ProblemModel::from_format`] is the one place where a `hjrl/problem/v1` document is
//! judged well-formed: dimensions agree, `lambda > 0` for an infinite horizon, `K = T/dt`
//! is an integer, actions lie in the control box, the node count is within the limit. Both
//! the solver and the checker build on this model; the arithmetic here is exact
//! (`BigRational`), so no rounding can make an invalid problem look valid.

use super::decimal::Dec;
use super::error::InputError;
use super::error::InputErrorKind;
use super::limits::Limits;
use super::problem_v1::{
    Boundary, Controls, CostKind, Discretization, Horizon, Method, Mode, Problem, SignGate, Step,
    SystemKind, PROBLEM_SCHEMA,
};
use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{One, Signed, ToPrimitive, Zero};

/// A matrix of exact rationals, row-major.
pub type QMatrix = Vec<Vec<BigRational>>;

/// Largest magnitude accepted for a problem parameter.
pub const MAX_PARAM_MAGNITUDE: i64 = 1_000_000_000;
/// Most actions in the finite action set.
pub const MAX_ACTIONS: usize = 4096;
/// Most steps of a finite-horizon recursion.
pub const MAX_STEPS: u64 = 1_000_000;

/// The dynamics: linear x' = A x + B u, or one of the nonlinear systems by name.
#[derive(Clone, Debug, PartialEq)]
pub enum SystemModel {
    Linear {
        kind: SystemKind,
        /// n x n
        a: QMatrix,
        /// n x m
        b: QMatrix,
    },
    /// x' = v cos th, y' = v sin th, th' = u (one control).
    Dubins3d { speed: BigRational },
    /// x' = -v_e + v_p cos psi + u y, y' = v_p sin psi - u x, psi' = d - u (one control,
    /// one disturbance).
    Air3d {
        evader_speed: BigRational,
        pursuer_speed: BigRational,
    },
}

impl SystemModel {
    /// (state, control, disturbance) dimensions.
    pub fn dims(&self) -> (usize, usize, usize) {
        match self {
            SystemModel::Linear { a, b, .. } => (a.len(), b.first().map_or(0, |r| r.len()), 0),
            SystemModel::Dubins3d { .. } => (3, 1, 0),
            SystemModel::Air3d { .. } => (3, 1, 1),
        }
    }

    /// The system's kind.
    pub fn kind(&self) -> SystemKind {
        match self {
            SystemModel::Linear { kind, .. } => *kind,
            SystemModel::Dubins3d { .. } => SystemKind::Dubins3d,
            SystemModel::Air3d { .. } => SystemKind::Air3d,
        }
    }
}

/// The running cost over the coordinates `coords`.
#[derive(Clone, Debug, PartialEq)]
pub struct CostModel {
    pub kind: CostKind,
    /// alpha > 0 (travel); 1 for the reach cost, where it is unused.
    pub alpha: BigRational,
    /// r > 0.
    pub radius: BigRational,
    /// distinct coordinates, each < n
    pub coords: Vec<usize>,
}

/// The horizon.
#[derive(Clone, Debug, PartialEq)]
pub enum HorizonModel {
    /// Stationary discounted fixed point (lambda > 0).
    Infinite,
    /// K = T / dt steps of the recursion from V = 0.
    Finite { t: BigRational, steps: u64 },
}

/// One axis: `nodes >= 2` nodes from `lo` to `hi > lo` (clamped), or `nodes` nodes on the
/// circle [lo, hi) of period hi - lo (periodic).
#[derive(Clone, Debug, PartialEq)]
pub struct AxisModel {
    pub lo: BigRational,
    pub hi: BigRational,
    pub nodes: usize,
    pub boundary: Boundary,
}

impl AxisModel {
    /// The exact spacing: (hi - lo) / (nodes - 1) when clamped, (hi - lo) / nodes when
    /// periodic (hi is node 0 again).
    pub fn spacing(&self) -> BigRational {
        let cells = match self.boundary {
            Boundary::Clamp => self.nodes - 1,
            Boundary::Periodic => self.nodes,
        };
        (&self.hi - &self.lo) / BigRational::from_integer(BigInt::from(cells))
    }

    /// Whether the axis is a circle.
    pub fn periodic(&self) -> bool {
        self.boundary == Boundary::Periodic
    }
}

/// Solver settings with defaults applied (paper: 1e-6, 2000, value iteration).
#[derive(Clone, Debug, PartialEq)]
pub struct SolverModel {
    pub tolerance: Dec,
    pub max_iterations: u64,
    pub method: Method,
}

/// A validated problem.
#[derive(Clone, Debug, PartialEq)]
pub struct ProblemModel {
    /// State dimension n.
    pub dim: usize,
    /// Control dimension m.
    pub control_dim: usize,
    pub system: SystemModel,
    /// Control box U = [u_lo, u_hi].
    pub u_lo: Vec<BigRational>,
    pub u_hi: Vec<BigRational>,
    /// The finite action set, each in U.
    pub actions: Vec<Vec<BigRational>>,
    /// Disturbance dimension (0: no game).
    pub disturbance_dim: usize,
    /// Disturbance box D = [d_lo, d_hi] (empty vectors without a game).
    pub d_lo: Vec<BigRational>,
    pub d_hi: Vec<BigRational>,
    /// The finite disturbance set, each in D; one empty vector without a game, so that
    /// every operator takes opt over `actions` of opp over `disturbances` alike.
    pub disturbances: Vec<Vec<BigRational>>,
    pub cost: CostModel,
    pub mode: Mode,
    pub lambda: BigRational,
    pub dt: BigRational,
    pub horizon: HorizonModel,
    pub axes: Vec<AxisModel>,
    /// Product of the axes' node counts (<= the node limit).
    pub node_count: usize,
    /// Foot points: Euler or the exact flow (a linear system's A is then nilpotent, checked
    /// here; Dubins and Air3D have closed forms).
    pub step: Step,
    /// The reach-cost sign gate of the travel continuation (finite horizon, travel cost).
    pub sign_gate: SignGate,
    pub solver: SolverModel,
}

/// Whether A^n = 0 exactly (then e^{At} is a polynomial in t of degree < n).
pub fn is_nilpotent(a: &QMatrix) -> bool {
    let n = a.len();
    let mut power = a.clone();
    for _ in 1..n {
        power = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| (0..n).fold(BigRational::zero(), |s, l| s + &power[i][l] * &a[l][j]))
                    .collect()
            })
            .collect();
    }
    power.iter().flatten().all(|v| v.is_zero())
}

fn q(n: i64) -> BigRational {
    BigRational::from_integer(BigInt::from(n))
}

/// A parameter with its field path, checked for magnitude.
fn param(d: &Dec, field: &str) -> Result<BigRational, InputError> {
    let v = d.to_rational();
    if v.abs() > q(MAX_PARAM_MAGNITUDE) {
        return Err(InputError::invalid(
            field,
            format!("`{d}` is larger in magnitude than {MAX_PARAM_MAGNITUDE}"),
        ));
    }
    Ok(v)
}

fn matrix(m: &[Vec<Dec>], rows: usize, cols: usize, field: &str) -> Result<QMatrix, InputError> {
    if m.len() != rows {
        return Err(InputError::invalid(
            field,
            format!("has {} rows, the system needs {rows}", m.len()),
        ));
    }
    m.iter()
        .enumerate()
        .map(|(i, row)| {
            if row.len() != cols {
                return Err(InputError::invalid(
                    format!("{field}[{i}]"),
                    format!("has {} entries, the system needs {cols}", row.len()),
                ));
            }
            row.iter()
                .enumerate()
                .map(|(j, d)| param(d, &format!("{field}[{i}][{j}]")))
                .collect()
        })
        .collect()
}

/// A(i, j) = 1 for the listed pairs, else 0.
fn pattern(rows: usize, cols: usize, ones: &[(usize, usize)]) -> QMatrix {
    let mut m = vec![vec![BigRational::zero(); cols]; rows];
    for &(i, j) in ones {
        m[i][j] = BigRational::one();
    }
    m
}

/// A speed parameter of a nonlinear system: present and > 0.
fn speed(d: &Option<Dec>, field: &str) -> Result<BigRational, InputError> {
    let d = d
        .as_ref()
        .ok_or_else(|| InputError::invalid(field, "missing: this system needs it"))?;
    let v = param(d, field)?;
    if !v.is_positive() {
        return Err(InputError::invalid(field, format!("`{d}` must be > 0")));
    }
    Ok(v)
}

/// `system`: the fields a kind takes and no others (`a`, `b` for `linear`; `speed` for
/// `dubins3d`; `evader_speed`, `pursuer_speed` for `air3d`).
fn system_fields(p: &Problem) -> Result<(), InputError> {
    let s = &p.system;
    let takes: &[&str] = match s.kind {
        SystemKind::Linear => &["a", "b"],
        SystemKind::Dubins3d => &["speed"],
        SystemKind::Air3d => &["evader_speed", "pursuer_speed"],
        _ => &[],
    };
    let present = [
        ("a", s.a.is_some()),
        ("b", s.b.is_some()),
        ("speed", s.speed.is_some()),
        ("evader_speed", s.evader_speed.is_some()),
        ("pursuer_speed", s.pursuer_speed.is_some()),
    ];
    for (name, here) in present {
        if here && !takes.contains(&name) {
            return Err(InputError::invalid(
                format!("system.{name}"),
                format!("not a parameter of kind {:?}", s.kind),
            ));
        }
    }
    Ok(())
}

/// `system`: the named systems' matrices or parameters, or a validated explicit `a`, `b`
/// (1 to 16 states and controls).
fn system_model(p: &Problem) -> Result<SystemModel, InputError> {
    system_fields(p)?;
    let named = |kind: SystemKind, a: QMatrix, b: QMatrix| SystemModel::Linear { kind, a, b };
    let system = match p.system.kind {
        SystemKind::DoubleIntegrator => named(
            SystemKind::DoubleIntegrator,
            pattern(2, 2, &[(0, 1)]),
            pattern(2, 1, &[(1, 0)]),
        ),
        SystemKind::PlanarDoubleIntegrator => named(
            SystemKind::PlanarDoubleIntegrator,
            pattern(4, 4, &[(0, 2), (1, 3)]),
            pattern(4, 2, &[(2, 0), (3, 1)]),
        ),
        SystemKind::ChainedIntegrator => named(
            SystemKind::ChainedIntegrator,
            pattern(6, 6, &[(0, 2), (1, 3), (2, 4), (3, 5)]),
            pattern(6, 2, &[(4, 0), (5, 1)]),
        ),
        SystemKind::Dubins3d => SystemModel::Dubins3d {
            speed: speed(&p.system.speed, "system.speed")?,
        },
        SystemKind::Air3d => SystemModel::Air3d {
            evader_speed: speed(&p.system.evader_speed, "system.evader_speed")?,
            pursuer_speed: speed(&p.system.pursuer_speed, "system.pursuer_speed")?,
        },
        SystemKind::Linear => {
            let a = p.system.a.as_ref().ok_or_else(|| {
                InputError::invalid("system.a", "missing: kind `linear` needs `a` and `b`")
            })?;
            let b = p.system.b.as_ref().ok_or_else(|| {
                InputError::invalid("system.b", "missing: kind `linear` needs `a` and `b`")
            })?;
            let n = a.len();
            if n == 0 || n > 16 {
                return Err(InputError::invalid(
                    "system.a",
                    format!("has {n} rows; the state dimension must be 1 to 16"),
                ));
            }
            let m = b.first().map_or(0, |r| r.len());
            if m == 0 || m > 16 {
                return Err(InputError::invalid(
                    "system.b",
                    "needs 1 to 16 columns (the control dimension)",
                ));
            }
            SystemModel::Linear {
                kind: SystemKind::Linear,
                a: matrix(a, n, n, "system.a")?,
                b: matrix(b, n, m, "system.b")?,
            }
        }
    };
    Ok(system)
}

/// A validated box and its actions: (lo, hi, actions).
type ActionSet = (Vec<BigRational>, Vec<BigRational>, Vec<Vec<BigRational>>);

/// `controls` (or `disturbances`, by `field`): the box (lo <= hi) and the actions, each
/// inside the box.
fn controls_model(c: &Controls, control_dim: usize, field: &str) -> Result<ActionSet, InputError> {
    let cb = &c.bounds;
    for (name, v) in [("lo", &cb.lo), ("hi", &cb.hi)] {
        if v.len() != control_dim {
            return Err(InputError::invalid(
                format!("{field}.box.{name}"),
                format!(
                    "has {} entries, the system has {control_dim} {field}",
                    v.len()
                ),
            ));
        }
    }
    let u_lo: Vec<BigRational> = (cb.lo.iter().enumerate())
        .map(|(i, d)| param(d, &format!("{field}.box.lo[{i}]")))
        .collect::<Result<_, _>>()?;
    let u_hi: Vec<BigRational> = (cb.hi.iter().enumerate())
        .map(|(i, d)| param(d, &format!("{field}.box.hi[{i}]")))
        .collect::<Result<_, _>>()?;
    for i in 0..control_dim {
        if u_lo[i] > u_hi[i] {
            return Err(InputError::invalid(
                format!("{field}.box.lo[{i}]"),
                format!("lo {} is above hi {}", cb.lo[i], cb.hi[i]),
            ));
        }
    }
    if c.actions.is_empty() {
        return Err(InputError::invalid(
            format!("{field}.actions"),
            "the action set is empty",
        ));
    }
    if c.actions.len() > MAX_ACTIONS {
        return Err(InputError::new(
            format!("{field}.actions"),
            InputErrorKind::Limit(format!("more than {MAX_ACTIONS} actions")),
        ));
    }
    let mut actions = Vec::with_capacity(c.actions.len());
    for (k, act) in c.actions.iter().enumerate() {
        let field = format!("{field}.actions[{k}]");
        if act.len() != control_dim {
            return Err(InputError::invalid(
                &field,
                format!(
                    "has {} entries, the system has {control_dim} {field}",
                    act.len()
                ),
            ));
        }
        let mut u = Vec::with_capacity(control_dim);
        for (i, d) in act.iter().enumerate() {
            let v = param(d, &format!("{field}[{i}]"))?;
            if v < u_lo[i] || v > u_hi[i] {
                return Err(InputError::invalid(
                    format!("{field}[{i}]"),
                    format!(
                        "action component {d} lies outside the control box [{}, {}]",
                        cb.lo[i], cb.hi[i]
                    ),
                ));
            }
            u.push(v);
        }
        actions.push(u);
    }
    Ok((u_lo, u_hi, actions))
}

/// `disturbances`: present exactly when the system has a disturbance; then validated as
/// the controls are, with the action pairs (controls x disturbances) within
/// [`MAX_ACTIONS`]. Without a game: no box and one empty disturbance.
fn disturbances_model(p: &Problem, dim: usize, controls: usize) -> Result<ActionSet, InputError> {
    match (&p.disturbances, dim) {
        (None, 0) => Ok((Vec::new(), Vec::new(), vec![Vec::new()])),
        (Some(_), 0) => Err(InputError::invalid(
            "disturbances",
            format!("kind {:?} has no disturbance input", p.system.kind),
        )),
        (None, _) => Err(InputError::invalid(
            "disturbances",
            format!("missing: kind {:?} has a disturbance input", p.system.kind),
        )),
        (Some(d), _) => {
            let set = controls_model(d, dim, "disturbances")?;
            if set.2.len().saturating_mul(controls) > MAX_ACTIONS {
                return Err(InputError::new(
                    "disturbances.actions",
                    InputErrorKind::Limit(format!(
                        "more than {MAX_ACTIONS} (control, disturbance) pairs"
                    )),
                ));
            }
            Ok(set)
        }
    }
}

/// `lambda` >= 0, `dt` > 0 and the horizon (an infinite one needs lambda > 0; a finite T
/// must be a multiple of dt, at most [`MAX_STEPS`] steps): (lambda, dt, horizon).
fn scalars_model(p: &Problem) -> Result<(BigRational, BigRational, HorizonModel), InputError> {
    let lambda = param(&p.lambda, "lambda")?;
    if lambda.is_negative() {
        return Err(InputError::invalid(
            "lambda",
            format!("lambda = {} < 0", p.lambda),
        ));
    }
    let dt = param(&p.dt, "dt")?;
    if !dt.is_positive() {
        return Err(InputError::invalid(
            "dt",
            format!("dt = {} must be > 0", p.dt),
        ));
    }
    let horizon = match &p.horizon {
        Horizon::Infinite => {
            if !lambda.is_positive() {
                return Err(InputError::invalid(
                    "lambda",
                    format!(
                        "an infinite horizon needs lambda > 0 (a contraction), got {}",
                        p.lambda
                    ),
                ));
            }
            HorizonModel::Infinite
        }
        Horizon::Finite(t_dec) => {
            let t = param(t_dec, "horizon.finite")?;
            if !t.is_positive() {
                return Err(InputError::invalid(
                    "horizon.finite",
                    format!("T = {t_dec} must be > 0"),
                ));
            }
            let k = &t / &dt;
            if !k.is_integer() {
                return Err(InputError::invalid(
                    "horizon.finite",
                    format!("dt = {} does not divide T = {t_dec} (T/dt = {k})", p.dt),
                ));
            }
            let steps = k.to_integer().to_u64().filter(|&s| s <= MAX_STEPS);
            let Some(steps) = steps else {
                return Err(InputError::new(
                    "horizon.finite",
                    InputErrorKind::Limit(format!("T/dt = {k} steps, over {MAX_STEPS}")),
                ));
            };
            HorizonModel::Finite { t, steps }
        }
    };
    Ok((lambda, dt, horizon))
}

/// `cost`: radius and alpha > 0 (the reach cost: no alpha, lambda = 0, a finite horizon),
/// distinct coordinates of the state.
fn cost_model(
    p: &Problem,
    dim: usize,
    lambda: &BigRational,
    horizon: &HorizonModel,
) -> Result<CostModel, InputError> {
    let c = &p.cost;
    let radius = param(&c.radius, "cost.radius")?;
    if !radius.is_positive() {
        return Err(InputError::invalid(
            "cost.radius",
            format!("r = {} must be > 0", c.radius),
        ));
    }
    let alpha = match (c.kind, &c.alpha) {
        (CostKind::Travel, Some(a)) => {
            let v = param(a, "cost.alpha")?;
            if !v.is_positive() {
                return Err(InputError::invalid(
                    "cost.alpha",
                    format!("alpha = {a} must be > 0"),
                ));
            }
            v
        }
        (CostKind::Travel, None) => {
            return Err(InputError::invalid(
                "cost.alpha",
                "missing: the travel cost needs alpha",
            ))
        }
        (CostKind::Reach, Some(_)) => {
            return Err(InputError::invalid(
                "cost.alpha",
                "the reach cost takes no alpha",
            ))
        }
        (CostKind::Reach, None) => BigRational::one(),
    };
    if c.kind == CostKind::Reach {
        if !lambda.is_zero() {
            return Err(InputError::invalid(
                "lambda",
                "the reach cost recursion is undiscounted: lambda must be 0",
            ));
        }
        if *horizon == HorizonModel::Infinite {
            return Err(InputError::invalid(
                "horizon",
                "the reach cost needs a finite horizon",
            ));
        }
    }
    if c.coords.is_empty() {
        return Err(InputError::invalid("cost.coords", "no coordinates given"));
    }
    for (i, &k) in c.coords.iter().enumerate() {
        if k >= dim {
            return Err(InputError::invalid(
                format!("cost.coords[{i}]"),
                format!("coordinate {k} does not exist in a {dim}-dimensional state"),
            ));
        }
        if c.coords[..i].contains(&k) {
            return Err(InputError::invalid(
                format!("cost.coords[{i}]"),
                format!("coordinate {k} is listed twice"),
            ));
        }
    }
    Ok(CostModel {
        kind: c.kind,
        alpha,
        radius,
        coords: c.coords.clone(),
    })
}

/// `grid.axes`: one per state coordinate, lo < hi, at least 2 nodes, the node count within
/// `limits.max_nodes` (checked axis by axis, before anything is allocated): (axes, nodes).
fn grid_model(
    p: &Problem,
    dim: usize,
    limits: &Limits,
) -> Result<(Vec<AxisModel>, usize), InputError> {
    if p.grid.axes.len() != dim {
        return Err(InputError::invalid(
            "grid.axes",
            format!(
                "has {} axes, the system's state has dimension {dim}",
                p.grid.axes.len()
            ),
        ));
    }
    let mut axes = Vec::with_capacity(dim);
    let mut count: u64 = 1;
    for (k, ax) in p.grid.axes.iter().enumerate() {
        let field = format!("grid.axes[{k}]");
        if ax.nodes < 2 {
            return Err(InputError::invalid(
                format!("{field}.nodes"),
                format!("{} node(s); an axis needs at least 2", ax.nodes),
            ));
        }
        let lo = param(&ax.lo, &format!("{field}.lo"))?;
        let hi = param(&ax.hi, &format!("{field}.hi"))?;
        if lo >= hi {
            return Err(InputError::invalid(
                format!("{field}.lo"),
                format!("lo = {} is not below hi = {}", ax.lo, ax.hi),
            ));
        }
        count = count.checked_mul(ax.nodes).ok_or_else(|| {
            InputError::new(
                "grid.axes",
                InputErrorKind::Limit("the node count overflows 64 bits".into()),
            )
        })?;
        if count > limits.max_nodes {
            return Err(InputError::new(
                "grid.axes",
                InputErrorKind::Limit(format!(
                    "the grid has more than {} nodes (--max-nodes)",
                    limits.max_nodes
                )),
            ));
        }
        axes.push(AxisModel {
            lo,
            hi,
            nodes: usize::try_from(ax.nodes).unwrap_or(usize::MAX),
            boundary: ax.boundary.or(p.grid.boundary).unwrap_or_default(),
        });
    }
    let node_count = usize::try_from(count).unwrap_or(usize::MAX);
    Ok((axes, node_count))
}

/// `discretization`: an exact step needs a nilpotent A (linear systems) or a Dubins or Air3D
/// system; the reach gate the travel cost and a
/// finite horizon.
fn discretization_model(
    p: &Problem,
    system: &SystemModel,
    cost: CostKind,
    horizon: &HorizonModel,
) -> Result<Discretization, InputError> {
    let disc = p.discretization.clone().unwrap_or_default();
    if disc.step == Step::Exact {
        // the nonlinear systems' exact flow with the input held is closed-form (held_flow.rs)
        let closed_form = match system {
            SystemModel::Linear { a, .. } => is_nilpotent(a),
            SystemModel::Dubins3d { .. } | SystemModel::Air3d { .. } => true,
        };
        if !closed_form {
            return Err(InputError::invalid(
                "discretization.step",
                "`exact` needs a nilpotent A (A^n = 0, e.g. an integrator chain) for a linear system",
            ));
        }
    }
    if disc.sign_gate == SignGate::Reach {
        if cost != CostKind::Travel {
            return Err(InputError::invalid(
                "discretization.sign_gate",
                "the reach gate applies to the travel cost only",
            ));
        }
        if *horizon == HorizonModel::Infinite {
            return Err(InputError::invalid(
                "discretization.sign_gate",
                "the reach gate needs a finite horizon",
            ));
        }
    }
    Ok(disc)
}

/// `solver`: tolerance > 0, 1 to 10^7 iterations (settings of the untrusted solver, kept in
/// the model so that the certificate's problem is one object).
fn solver_model(p: &Problem) -> Result<SolverModel, InputError> {
    let s = p.solver.clone().unwrap_or_default();
    let tolerance = s.tolerance.unwrap_or_else(|| Dec::literal("1e-6"));
    if !tolerance.to_rational().is_positive() {
        return Err(InputError::invalid("solver.tolerance", "must be > 0"));
    }
    let max_iterations = s.max_iterations.unwrap_or(2000);
    if max_iterations == 0 || max_iterations > 10_000_000 {
        return Err(InputError::invalid(
            "solver.max_iterations",
            "must be 1 to 10000000",
        ));
    }
    Ok(SolverModel {
        tolerance,
        max_iterations,
        method: s.method.unwrap_or(Method::ValueIteration),
    })
}

impl ProblemModel {
    /// Validates a problem document against `limits`.
    pub fn from_format(p: &Problem, limits: &Limits) -> Result<ProblemModel, InputError> {
        if p.schema != PROBLEM_SCHEMA {
            return Err(InputError::new(
                "schema",
                InputErrorKind::Schema {
                    found: p.schema.clone(),
                    expected: PROBLEM_SCHEMA,
                },
            ));
        }
        let system = system_model(p)?;
        let (dim, control_dim, disturbance_dim) = system.dims();
        let (u_lo, u_hi, actions) = controls_model(&p.controls, control_dim, "controls")?;
        let (d_lo, d_hi, disturbances) = disturbances_model(p, disturbance_dim, actions.len())?;
        let (lambda, dt, horizon) = scalars_model(p)?;
        let cost = cost_model(p, dim, &lambda, &horizon)?;
        let (axes, node_count) = grid_model(p, dim, limits)?;
        let disc = discretization_model(p, &system, cost.kind, &horizon)?;
        if disturbance_dim > 0 && disc.sign_gate == SignGate::Reach {
            return Err(InputError::invalid(
                "discretization.sign_gate",
                "the reach gate is not defined for games in this version",
            ));
        }
        let solver = solver_model(p)?;

        Ok(ProblemModel {
            dim,
            control_dim,
            system,
            u_lo,
            u_hi,
            actions,
            disturbance_dim,
            d_lo,
            d_hi,
            disturbances,
            cost,
            mode: p.mode,
            lambda,
            dt,
            horizon,
            axes,
            node_count,
            step: disc.step,
            sign_gate: disc.sign_gate,
            solver,
        })
    }

    /// Shape of the value grid (nodes per axis).
    pub fn shape(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.nodes).collect()
    }

    /// A (n x n) and B (n x m) of x' = A x + B u; `None` for a nonlinear system.
    pub fn linear(&self) -> Option<(&QMatrix, &QMatrix)> {
        match &self.system {
            SystemModel::Linear { a, b, .. } => Some((a, b)),
            _ => None,
        }
    }

    /// Whether some axis is periodic.
    pub fn any_periodic(&self) -> bool {
        self.axes.iter().any(AxisModel::periodic)
    }

    /// Whether the problem is a game (a disturbance input).
    pub fn is_game(&self) -> bool {
        self.disturbance_dim > 0
    }
}
