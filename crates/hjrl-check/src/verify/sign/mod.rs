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
//! - **undecided** otherwise; undecided boxes are bisected (all axes) up to a depth.
//!
//! Candidates (control sequences, directions) come from untrusted heuristics
//! ([`crate::search`]); only their interval checks count.
//!
//! One file per proof: `inside.rs` (witness controls), `outside.rs` (support bounds),
//! `avoid.rs` (avoid mode), `walk.rs` (the cell walk, bisection, piece value bounds); this file
//! holds the classifier's data, its construction and the dispatch of one box.

use super::exact::{enclose, ge_f64_rat, le_f64_rat};
use super::flow::{affine, eval_poly, Flow, IMatrix};
use super::ival::{self, Ival};
use super::model::IntervalModel;
use crate::format::model::{HorizonModel, ProblemModel};
use crate::format::problem_v1::{CostKind, Mode};
use crate::search::witness::Greedy;
use num_bigint::BigInt;
use num_rational::BigRational;
use rayon::prelude::*;

mod avoid;
mod hint;
mod inside;
mod outside;
mod walk;

use avoid::{build_avoid, Avoid};
pub use hint::{CellHint, HintError, HintIndex};
use inside::corner_offsets;
use outside::{build_outside, Outside, TABLE_PER_STEP, TABLE_SUB};
pub use walk::{Classified, HintSource, Requirement, CHUNK};

/// Largest number of witness steps for an infinite horizon.
pub const MAX_WITNESS_STEPS: usize = 4000;
/// The most steps one witness run can carry (its low 16 bits).
pub const RUN_MAX_STEPS: usize = 0xffff;
/// Switch steps the two-phase bang-bang search tries (evenly spaced).
pub const TWO_PHASE_SWITCHES: usize = 32;

/// The two-phase candidate of one level-0 cell, searched at most once.
pub type TwoPhase = std::cell::OnceCell<Option<Vec<u16>>>;

/// Up to this dimension a box is tested against the target corner by corner (2^n corners,
/// exact for the box's image); above it through the interval hull of its image.
pub const CORNER_DIM: usize = 6;

/// A verdict on one box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Inside,
    Outside,
    Undecided,
}

/// What the search found for one box: its verdict and the witness record its proof uses
/// (reach inside: the control sequence; avoid outside: the avoiding sequence, empty for a
/// support-bound proof; otherwise none).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Found {
    pub verdict: Verdict,
    pub witness: Option<Vec<usize>>,
    /// undecided only: whether bisecting may pay (the prover's heuristic: some candidate
    /// brought the box's center into the target)
    pub near: bool,
}

impl Found {
    fn new(verdict: Verdict, witness: Option<Vec<usize>>) -> Found {
        Found {
            verdict,
            witness,
            near: true,
        }
    }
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
#[derive(Clone, Debug, PartialEq)]
pub struct PieceMismatch {
    pub verdict: Verdict,
    /// bisection level and local piece index per axis
    pub level: u32,
    pub local: Vec<u64>,
    pub value_lo: f64,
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
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Unsupported {
    NotNilpotent,
    Avoid,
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
    outside: Option<Outside>,
    search: Greedy,
    pub depth: u32,
    /// `avoid`: the two machines with roles flipped (module docs of `checks/sign.rs`)
    avoid: Option<Avoid>,
    flow: Flow,
    /// the scheme step dt and the number of steps K (avoid witnesses)
    dt: Ival,
    actions_enc: Vec<Vec<Ival>>,
    radius: Ival,
    steps: usize,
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

fn norm_sq_d(coords: &[usize], x: &[Ival]) -> Ival {
    coords.iter().fold(ival::ZERO, |s, &k| s + ival::sqr(x[k]))
}

impl Classifier {
    /// Builds the classifier, or says why the problem is out of scope.
    pub fn new(
        p: &ProblemModel,
        m: &IntervalModel,
        values: &[f64],
        depth: u32,
    ) -> Result<Classifier, Unsupported> {
        if p.mode == Mode::Avoid && (p.horizon == HorizonModel::Infinite || p.cost.coords.len() > 2)
        {
            return Err(Unsupported::Avoid);
        }
        let (a, b) = p.linear();
        let flow = Flow::new(a, b).ok_or(Unsupported::NotNilpotent)?;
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
        let mids =
            |v: &IMatrix| -> Vec<f64> { v.iter().flatten().map(|&x| ival::mid(x)).collect() };
        let search = Greedy {
            n,
            phi: mids(&phi),
            gamma: mids(&gamma),
            actions: m
                .actions
                .iter()
                .map(|u| u.iter().map(|&x| ival::mid(x)).collect())
                .collect(),
            lo: m.lo.iter().map(|&x| ival::mid(x)).collect(),
            h: m.h.iter().map(|&x| ival::mid(x)).collect(),
            nodes: m.shape.clone(),
            strides: m.strides.clone(),
            values: values.to_vec(),
            coords: p.cost.coords.clone(),
            radius: ival::mid(m.radius),
            maximize: false,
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
            avoid: if p.mode == Mode::Avoid {
                outside
                    .as_ref()
                    .map(|o| build_avoid(&flow, p, m, o, &search))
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
            search,
            depth: effective_depth(n, depth),
        })
    }

    /// Caps the witness length at `k` steps (a cell that needs longer stays undecided).
    /// With at most 400 steps the two-phase bang-bang candidates are tried too.
    pub fn limit_witness_steps(&mut self, k: usize) {
        self.max_steps = self.max_steps.min(k);
        self.gens.truncate(self.max_steps + 1);
        self.offsets.truncate(self.max_steps + 1);
        let runs = self.max_steps.min(RUN_MAX_STEPS) + 1;
        self.pow.truncate(runs);
        for d in &mut self.drift {
            d.truncate(runs);
        }
    }

    /// True when outside proofs are attempted (finite horizon, |D| <= 2).
    pub fn proves_outside(&self) -> bool {
        self.outside.is_some()
    }

    /// Classifies every grid node as a point (a box of width 0): `Inside` when some
    /// candidate control sequence takes it into the open target before T, `Outside` when no
    /// control reaches the target on [0, T]; the same proofs as for cells. C order.
    pub fn classify_nodes(&self, m: &IntervalModel) -> Vec<Verdict> {
        (0..m.node_count)
            .into_par_iter()
            .map(|flat| {
                let idx = m.multi_index(flat);
                let c: Vec<Ival> = (0..self.n)
                    .map(|k| self.h[k].mul_add(index_ival(idx[k]), self.lo[k]))
                    .collect();
                self.decide(&c, ival::ZERO, &TwoPhase::new())
            })
            .collect()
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

    /// The verdict on the box with center `c`.
    fn decide(&self, c: &[Ival], scale: Ival, two_phase: &TwoPhase) -> Verdict {
        self.search_box(c, scale, two_phase).verdict
    }

    /// Searches a proof for the box with center `c` and half widths `scale` times the
    /// level-0 ones (avoid mode's proofs, or outside then inside). UNTRUSTED in spirit: the
    /// prover's search; the checker only checks what it found ([`hint`]).
    pub fn search_box(&self, c: &[Ival], scale: Ival, two_phase: &TwoPhase) -> Found {
        if let Some(av) = &self.avoid {
            return self.classify_avoid(av, c, scale);
        }
        // most cells of a finite-horizon grid are far from the tube: try the cheap outside
        // proof first there (the order changes only the work, not what is proved)
        if self.outside.is_some() && self.outside(c, scale) {
            Found::new(Verdict::Outside, None)
        } else {
            match self.find_inside(c, scale, two_phase) {
                Ok(seq) => Found::new(Verdict::Inside, Some(seq)),
                Err(near) => Found {
                    // bisect every undecided box where it is cheap (2^n children) or
                    // where outside proofs may decide the children
                    near: near || self.n <= 3 || self.outside.is_some(),
                    ..Found::new(Verdict::Undecided, None)
                },
            }
        }
    }
}
