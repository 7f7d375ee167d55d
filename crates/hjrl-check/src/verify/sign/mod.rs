//! Cell classification against the strict backward reachable tube of the continuous system.
//!
//! A cell is the box between adjacent grid nodes. For every point of a box at once the
//! checker tries to prove (semantics.md, "Sign semantics"; paper, Propositions "Negative
//! sublevel equals strict BRT" and "Zero level equals complement"):
//! - **inside**: one piecewise-constant control (constant over steps of length dt, values in
//!   the action set, hence in U) drives the whole box, by the exact affine step map of
//!   [`Flow`], strictly inside the open target at a step time k dt < T. The image of a box
//!   under an affine map is the convex hull of its corners' images, and the target disc is
//!   convex, so it suffices that every corner image lies in the open disc.
//! - **outside** (finite horizon only): no measurable control with values in the box U
//!   reaches the target on [0, T). For a time slab [t_a, t_b] and a direction d in the
//!   target's coordinates, every state reachable at a time t in the slab satisfies
//!   d.x(t) >= min_{x0 in cell} (e^{A^T t} d).x0 - int_0^{t_b} max(0, rho_U(-B^T e^{A^T s} d)) ds
//!   (support functions of the linear flow); when this lower bound is >= r ||d|| the
//!   slab's reachable states satisfy ||x_D|| >= r (Cauchy-Schwarz), outside the open target.
//!   Slabs covering [0, T] are split in halves when no direction works.
//! - **undecided** otherwise.
//!
//! The pieces (a bisection tree per cell) and the witness controls come from `hints.sign`
//! (`hint.rs`); the checker never searches for them. `hjrl prove` (the producer crate's
//! `prove::sign`) finds them with the public proof tests below ("The proof obligations").
//!
//! One file per proof: `inside.rs` (witness controls), `outside.rs` (support bounds),
//! `avoid.rs` (avoid mode), `hint.rs` (the hint's index and tree walk), `walk.rs` (the cell
//! walk in chunks, piece value bounds); this file holds the classifier's data, its
//! construction and the proof obligations the prover calls.

use super::exact::{enclose, ge_f64_rat, le_f64_rat};
use super::flow::{affine, eval_poly, Flow, IMatrix};
use super::interval_model::IntervalModel;
use super::ival::{self, Ival};
use crate::format::problem_model::{HorizonModel, ProblemModel};
use crate::format::problem_v1::{CostKind, Mode};
use num_bigint::BigInt;
use num_rational::BigRational;
use rayon::prelude::*;

mod avoid;
mod cover;
mod hint;
mod inside;
mod outside;
mod unicycle;
mod walk;

use avoid::{build_avoid, Avoid};
pub use cover::{COVER_BOXES, COVER_CELLS, COVER_TESTS, COVER_TOKENS};
pub use hint::{CellHint, HintError, HintIndex};
use inside::corner_offsets;
pub use inside::runs_of;
use outside::{build_outside, Outside, TABLE_PER_STEP, TABLE_SUB};
pub use unicycle::{hinted_players, Piece as UnicyclePiece, Unicycles, CONTROL, DISTURBANCE};
pub use walk::{Classified, Requirement, CHUNK};

/// The unicycle proofs' table sizes, for the work budget.
pub mod unicycle_limits {
    pub use super::unicycle::{BINS, FAN_LEVELS, FAN_STEPS, LATTICE_ENTRIES, SLAB_TRIES, SUBSTEPS};
}

/// The units of a unicycle system whose bounded inputs may get fan tables (0: any other).
pub fn unicycle_units(p: &ProblemModel) -> u64 {
    use crate::format::problem_model::SystemModel;
    match p.system {
        SystemModel::Dubins3d { .. } => 1,
        SystemModel::Air3d { .. } => 2,
        SystemModel::Linear { .. } => 0,
    }
}

/// Largest number of witness steps for an infinite horizon.
pub const MAX_WITNESS_STEPS: usize = 4000;
/// The most steps one witness run can carry (its low 16 bits).
pub const RUN_MAX_STEPS: usize = 0xffff;

/// Up to this dimension a box is tested against the target corner by corner (2^n corners,
/// exact for the box's image); above it through the interval hull of its image.
pub const CORNER_DIM: usize = 6;

/// A verdict on one box.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Verdict {
    Inside,
    Outside,
    Undecided,
}

/// Top-level cell categories, as written by `--cells-out`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellClass {
    Undecided = 0,
    Inside = 1,
    Outside = 2,
    Mixed = 3,
}

/// A decided piece whose value contradicts its verdict.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PieceMismatch {
    pub verdict: Verdict,
    /// bisection level and local piece index per axis
    pub level: u32,
    pub local: Vec<u64>,
    #[serde(with = "crate::verify::shard::bits")]
    pub value_lo: f64,
    #[serde(with = "crate::verify::shard::bits")]
    pub value_hi: f64,
}

/// The classification and sign result of one top-level cell.
#[derive(Clone, Debug, PartialEq)]
pub struct CellResult {
    pub class: CellClass,
    /// area of the inside, outside and undecided pieces, in units of 2^(-n depth) cells
    pub area: [u64; 3],
    pub mismatches: Vec<PieceMismatch>,
}

/// The area of a piece at `level` in units of 2^(-n depth) cells: 2^(n (depth - level)).
/// `depth` is capped by [`effective_depth`], so the shift stays below 64.
pub fn piece_area(n: usize, depth: u32, level: u32) -> u64 {
    let bits = u32::try_from(n)
        .unwrap_or(u32::MAX)
        .saturating_mul(depth.saturating_sub(level));
    1u64.checked_shl(bits).unwrap_or(u64::MAX)
}

/// The bisection depth actually used: at most `requested`, and at most 9 / n (a cell is
/// split into 2^n children per level: 2D up to depth 4, 4D up to 2, 6D up to 1), so that
/// an undecided cell costs at most 2^9 pieces.
pub fn effective_depth(n: usize, requested: u32) -> u32 {
    requested.min(u32::try_from(9 / n.max(1)).unwrap_or(0))
}

/// Why no classification was attempted, if so.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Unsupported {
    NotNilpotent,
    Avoid,
    /// No proof method applies: a linear system with a game or a periodic axis (its exact
    /// flow is over R^n, unwrapped, and has no disturbance), or a unicycle problem outside
    /// [`unicycle::scope`] (a target not on the position axes, a periodic position axis).
    Nonlinear,
}

/// Everything the classification needs, built once per certificate.
pub struct Classifier {
    pub n: usize,
    coords: Vec<usize>,
    r_sq: Ival,
    phi: IMatrix,
    /// Gamma u for each action
    gamma_u: Vec<Vec<Ival>>,
    /// witness steps allowed: step k is at time k dt, which must be < T
    max_steps: usize,
    /// gens[k][r][j] = (Phi^k)[D_r][j] h_j / 2: the level-0 box's image at step k is
    /// Phi^k c + gens[k] eps, eps in [-1, 1]^n
    gens: Vec<Vec<Vec<Ival>>>,
    /// offsets[k][corner] = gens[k] eps for the corner's sign pattern eps; only for
    /// n <= [`CORNER_DIM`] (memory (K + 1) 2^n |D|), else the box test uses `gens`
    offsets: Vec<Vec<Vec<Ival>>>,
    /// run tables of hinted witnesses: pow[s] = Phi^s and drift[a][s] = sum_{j<s} Phi^j Gamma
    /// u_a (s <= max_steps), so that a run of s steps of action a is one affine map
    pow: Vec<IMatrix>,
    drift: Vec<Vec<Vec<Ival>>>,
    /// level-0 half widths h_k / 2
    half: Vec<Ival>,
    lo: Vec<Ival>,
    h: Vec<Ival>,
    /// cells per axis, which axes are periodic, and which periodic axes hold the whole circle
    /// (period >= 2 pi, `cover::holds_circle`): the covered pieces' look-ups
    cell_shape: Vec<usize>,
    periodic: Vec<bool>,
    circle: Vec<bool>,
    outside: Option<Outside>,
    /// `avoid`: the two machines with roles flipped (module docs of `checks/sign.rs`)
    avoid: Option<Avoid>,
    flow: Flow,
    /// the scheme step dt and the number of steps K (avoid witnesses)
    dt: Ival,
    actions_enc: Vec<Vec<Ival>>,
    radius: Ival,
    steps: usize,
    /// the Dubins car and Air3D: the unicycle proofs replace every linear one
    /// (`unicycle.rs`); the linear tables above are then empty
    uni: Option<Unicycles>,
}

fn q_int(k: usize) -> BigRational {
    BigRational::from_integer(BigInt::from(k))
}

/// A grid index as a point interval (ENTIRE if it does not fit: no proof can then succeed).
fn index_ival(i: usize) -> Ival {
    u64::try_from(i)
        .ok()
        .and_then(ival::point_u64)
        .unwrap_or(ival::ENTIRE)
}

/// Phi^s and sum_{j<s} Phi^j g_a for s = 0..=steps, by the recurrences P_{s+1} = Phi P_s and
/// S_{s+1} = Phi S_s + g_a in intervals (each an enclosure of the exact matrix or vector).
fn run_tables(
    phi: &IMatrix,
    gamma_u: &[Vec<Ival>],
    steps: usize,
) -> (Vec<IMatrix>, Vec<Vec<Vec<Ival>>>) {
    let n = phi.len();
    let zero = vec![ival::ZERO; n];
    let mut p: IMatrix = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| if i == j { ival::ONE } else { ival::ZERO })
                .collect()
        })
        .collect();
    let mut pow = Vec::with_capacity(steps + 1);
    for _ in 0..=steps {
        let next: IMatrix = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| (0..n).fold(ival::ZERO, |s, l| phi[i][l].mul_add(p[l][j], s)))
                    .collect()
            })
            .collect();
        pow.push(std::mem::replace(&mut p, next));
    }
    let drift = gamma_u
        .iter()
        .map(|g| {
            let mut d = Vec::with_capacity(steps + 1);
            let mut sum = zero.clone();
            for _ in 0..=steps {
                let next = affine(phi, &sum, g);
                d.push(std::mem::replace(&mut sum, next));
            }
            d
        })
        .collect();
    (pow, drift)
}

/// Per axis: periodic with a period that holds the whole circle ([`cover::holds_circle`]).
fn circles(m: &IntervalModel) -> Vec<bool> {
    (0..m.dim)
        .map(|k| {
            let nodes = BigRational::from_integer(BigInt::from(m.shape[k]));
            m.periodic[k] && cover::holds_circle(&(&m.h_exact[k] * nodes))
        })
        .collect()
}

fn norm_sq_d(coords: &[usize], x: &[Ival]) -> Ival {
    coords.iter().fold(ival::ZERO, |s, &k| s + ival::sqr(x[k]))
}

impl Classifier {
    /// The exact flow of `p` (`None`: a unicycle system, proved by `unicycle.rs`), or why the
    /// problem is out of the classifier's scope (cheap: no table is built).
    pub fn scope(p: &ProblemModel) -> Result<Option<Flow>, Unsupported> {
        if p.mode == Mode::Avoid && (p.horizon == HorizonModel::Infinite || p.cost.coords.len() > 2)
        {
            return Err(Unsupported::Avoid);
        }
        if p.linear().is_none() {
            return unicycle::scope(p).map(|()| None);
        }
        if p.is_game() || p.any_periodic() {
            return Err(Unsupported::Nonlinear);
        }
        let (a, b) = p.linear().ok_or(Unsupported::Nonlinear)?;
        Flow::new(a, b).map(Some).ok_or(Unsupported::NotNilpotent)
    }

    /// Builds the classifier, or says why the problem is out of scope.
    pub fn new(p: &ProblemModel, m: &IntervalModel) -> Result<Classifier, Unsupported> {
        let Some(flow) = Classifier::scope(p)? else {
            return Classifier::unicycles(p, m);
        };
        let n = p.dim;
        let (phi, gamma) = flow.step(&p.dt);
        let gamma_u: Vec<Vec<Ival>> = m
            .actions
            .iter()
            .map(|u| affine(&gamma, u, &vec![ival::ZERO; n]))
            .collect();
        let max_steps = match p.horizon {
            // step k is at time k dt < T = K dt: k <= K - 1
            HorizonModel::Finite { steps, .. } => {
                usize::try_from(steps.saturating_sub(1)).unwrap_or(0)
            }
            HorizonModel::Infinite => MAX_WITNESS_STEPS,
        };
        let two = ival::point(2.0).unwrap_or(ival::ONE);
        let half: Vec<Ival> = m.h.iter().map(|&h| h / two).collect();
        // Phi^k diag(half) restricted to the D rows (and, in low dimension, applied to
        // every sign pattern)
        let mut pk: IMatrix = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| if i == j { ival::ONE } else { ival::ZERO })
                    .collect()
            })
            .collect();
        let mut gens = Vec::with_capacity(max_steps + 1);
        let mut offsets = Vec::new();
        for _ in 0..=max_steps {
            let g: Vec<Vec<Ival>> = p
                .cost
                .coords
                .iter()
                .map(|&row| (0..n).map(|j| pk[row][j] * half[j]).collect())
                .collect();
            if n <= CORNER_DIM {
                offsets.push(corner_offsets(&g, n));
            }
            gens.push(g);
            pk = (0..n)
                .map(|i| {
                    (0..n)
                        .map(|j| (0..n).fold(ival::ZERO, |s, l| phi[i][l].mul_add(pk[l][j], s)))
                        .collect()
                })
                .collect();
        }
        // one witness run has at most 65,535 steps (format/sign_hint.rs)
        let (pow, drift) = run_tables(&phi, &gamma_u, max_steps.min(RUN_MAX_STEPS));
        let outside = match &p.horizon {
            HorizonModel::Finite { t, steps } if p.cost.coords.len() <= 2 => {
                Some(build_outside(&flow, p, m, t, *steps))
            }
            _ => None,
        };
        Ok(Classifier {
            n,
            coords: p.cost.coords.clone(),
            r_sq: m.radius_sq,
            phi,
            gamma_u,
            max_steps,
            gens,
            offsets,
            pow,
            drift,
            half,
            lo: m.lo.clone(),
            h: m.h.clone(),
            cell_shape: m.cell_shape(),
            periodic: m.periodic.clone(),
            circle: circles(m),
            avoid: if p.mode == Mode::Avoid {
                outside.as_ref().map(|o| build_avoid(&flow, p, o))
            } else {
                None
            },
            dt: enclose(&p.dt),
            actions_enc: m.actions.clone(),
            radius: m.radius,
            steps: match p.horizon {
                HorizonModel::Finite { steps, .. } => usize::try_from(steps).unwrap_or(0),
                HorizonModel::Infinite => 0,
            },
            flow,
            outside,
            uni: None,
        })
    }

    /// The classifier of a unicycle system: the shared fields, no linear tables.
    fn unicycles(p: &ProblemModel, m: &IntervalModel) -> Result<Classifier, Unsupported> {
        let n = p.dim;
        let (max_steps, steps) = match p.horizon {
            HorizonModel::Finite { steps, .. } => {
                let k = usize::try_from(steps).unwrap_or(usize::MAX);
                (k.saturating_sub(1), k)
            }
            HorizonModel::Infinite => (MAX_WITNESS_STEPS, 0),
        };
        let uni = Unicycles::new(p, m, max_steps)?;
        // no linear proof runs: a zero system stands in for the flow field
        let zero =
            |r: usize, c: usize| vec![vec![BigRational::from_integer(BigInt::from(0)); c]; r];
        let flow = Flow::new(&zero(n, n), &zero(n, 1)).ok_or(Unsupported::Nonlinear)?;
        let two = ival::point(2.0).unwrap_or(ival::ONE);
        Ok(Classifier {
            n,
            coords: p.cost.coords.clone(),
            r_sq: m.radius_sq,
            phi: Vec::new(),
            gamma_u: Vec::new(),
            max_steps,
            gens: Vec::new(),
            offsets: Vec::new(),
            pow: Vec::new(),
            drift: Vec::new(),
            half: m.h.iter().map(|&h| h / two).collect(),
            lo: m.lo.clone(),
            h: m.h.clone(),
            cell_shape: m.cell_shape(),
            periodic: m.periodic.clone(),
            circle: circles(m),
            outside: None,
            avoid: None,
            flow,
            dt: enclose(&p.dt),
            actions_enc: m.actions.clone(),
            radius: m.radius,
            steps,
            uni: Some(uni),
        })
    }

    /// The unicycle proofs' data, for a Dubins or Air3D problem.
    pub fn unicycle(&self) -> Option<&Unicycles> {
        self.uni.as_ref()
    }

    /// The unicycle proofs' view of a piece (center `c`, scale of the level-0 half widths).
    pub fn unicycle_piece(&self, c: &[Ival], scale: Ival) -> UnicyclePiece {
        let hw: Vec<Ival> = self.half.iter().map(|&h| h * scale).collect();
        UnicyclePiece::new(c, &hw)
    }

    /// True when outside proofs are attempted (finite horizon, |D| <= 2).
    pub fn proves_outside(&self) -> bool {
        self.outside.is_some() || (self.uni.is_some() && self.steps > 0)
    }

    /// The center and the scale of a box: level-0 cell with lowest node `idx`, piece `local`
    /// at `level` (center = lo + h (idx + (local + 1/2) / 2^level), scale 2^-level).
    fn box_center(&self, idx: &[usize], level: u32, local: &[u64]) -> (Vec<Ival>, Ival) {
        let scale = ival::ONE / ival::point_u64(1u64 << level).unwrap_or(ival::ONE);
        let c: Vec<Ival> = (0..self.n)
            .map(|k| {
                let i = index_ival(idx[k]);
                let l = ival::point_u64(local[k]).unwrap_or(ival::ENTIRE);
                let half = ival::point(0.5).unwrap_or(ival::ENTIRE);
                self.h[k].mul_add(i + (l + half) * scale, self.lo[k])
            })
            .collect();
        (c, scale)
    }

    /// The proof obligations, public for the prover (`hjrl prove` tests its candidates
    /// with exactly the checks the hint walk applies, so a hint it writes passes).
    /// Whether this is avoid mode (inside: every control reaches; outside: a witness avoids).
    pub fn is_avoid(&self) -> bool {
        self.avoid.is_some()
    }

    /// The box of a piece: center and scale (see [`Classifier::box_center`]).
    pub fn piece_box(&self, idx: &[usize], level: u32, local: &[u64]) -> (Vec<Ival>, Ival) {
        self.box_center(idx, level, local)
    }

    /// Outside: no control reaches the target from the box (support bounds; finite horizon).
    pub fn outside_holds(&self, c: &[Ival], scale: Ival) -> bool {
        self.outside.is_some() && self.outside(c, scale)
    }

    /// Inside (reach mode): the witness `runs` ends with the whole box in the open target.
    pub fn reach_holds(&self, c: &[Ival], scale: Ival, runs: &[u32]) -> bool {
        self.witness_ends_inside(c, scale, runs)
    }

    /// Inside (avoid mode): every control reaches the open target before T.
    pub fn all_reach_holds(&self, c: &[Ival], scale: Ival) -> bool {
        self.avoid
            .as_ref()
            .is_some_and(|av| self.every_control_reaches(av, c, scale))
    }

    /// Outside (avoid mode): the control sequence `seq` keeps the box out of the target.
    pub fn avoid_holds(&self, c: &[Ival], scale: Ival, seq: &[usize]) -> bool {
        self.avoid.is_some() && self.avoids_with(c, scale, seq)
    }

    /// The first step at which `seq` has put the whole box in the open target, if any.
    pub fn first_hit(
        &self,
        c: &[Ival],
        scale: Ival,
        seq: impl Iterator<Item = usize>,
    ) -> Option<usize> {
        self.witness_steps(c, scale, seq)
    }

    /// The most witness steps a reach witness may have (K - 1, or [`MAX_WITNESS_STEPS`]),
    /// and the horizon's K (0 for an infinite horizon).
    pub fn step_limits(&self) -> (usize, usize) {
        (self.max_steps, self.steps)
    }

    /// The level-0 half widths h_k / 2 (f64 midpoints, for the prover's heuristics).
    pub fn half_widths(&self) -> Vec<f64> {
        self.half.iter().map(|&h| ival::mid(h)).collect()
    }

    /// One scheme step in f64 midpoints, for the prover's simulations: Phi (row-major) and
    /// Gamma u_a per action.
    pub fn step_mids(&self) -> (Vec<f64>, Vec<Vec<f64>>) {
        let phi = self.phi.iter().flatten().map(|&x| ival::mid(x)).collect();
        let gu = self
            .gamma_u
            .iter()
            .map(|g| g.iter().map(|&x| ival::mid(x)).collect())
            .collect();
        (phi, gu)
    }
}
