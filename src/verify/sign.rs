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

/// Largest number of witness steps for an infinite horizon.
pub const MAX_WITNESS_STEPS: usize = 4000;
/// Switch steps the two-phase bang-bang search tries (evenly spaced).
pub const TWO_PHASE_SWITCHES: usize = 32;

/// The two-phase candidate of one level-0 cell, searched at most once.
type TwoPhase = std::cell::OnceCell<Option<Vec<u16>>>;

/// Up to this dimension a box is tested against the target corner by corner (2^n corners,
/// exact for the box's image); above it through the interval hull of its image.
pub const CORNER_DIM: usize = 6;

/// gens eps for every sign pattern eps in {-1, 1}^n (corner `c`: bit j set = +1).
fn corner_offsets(gens: &[Vec<Ival>], n: usize) -> Vec<Vec<Ival>> {
    (0..1usize << n)
        .map(|c| {
            gens.iter()
                .map(|g| {
                    (0..n).fold(ival::ZERO, |s, j| {
                        if c >> j & 1 == 1 {
                            s + g[j]
                        } else {
                            s - g[j]
                        }
                    })
                })
                .collect()
        })
        .collect()
}
/// Candidate directions for the outside proofs (|D| = 2).
const DIRECTIONS: usize = 64;
/// Time-grid points per scheme step for the support-integral table.
const TABLE_PER_STEP: usize = 8;
/// Sub-intervals per table interval in the integral's upper Riemann sum.
const TABLE_SUB: usize = 4;

/// A verdict on one box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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

/// What avoid mode adds (finite horizon, |D| <= 2).
struct Avoid {
    /// upper[dir][i] >= int_0^{i delta} max(0, rho_U(B^T e^{A^T s} d)) ds
    upper: Vec<Vec<f64>>,
    /// per consecutive direction pair (j, j + 1 mod N): an enclosure of 1 / cos(theta_j / 2),
    /// theta_j the angle between them (|D| = 2); `None` when the directions do not turn
    /// strictly counterclockwise by less than pi (then containment is not attempted)
    inv_half_cos: Option<Vec<Ival>>,
    /// the greedy candidate maximizes the value
    search: Greedy,
}

struct Outside {
    /// directions (n-vectors, zero off D) and their norms ||d||
    dirs: Vec<Vec<Ival>>,
    r_norm: Vec<Ival>,
    /// coefficients of e^{A^T t} d per direction
    coeffs: Vec<Vec<Vec<Ival>>>,
    /// table[dir][i] >= int_0^{i delta} max(0, rho_U(-B^T e^{A^T s} d)) ds
    table: Vec<Vec<f64>>,
    delta: Ival,
    points: usize,
    /// e^{A t} at each table interval's midpoint, for direction guesses
    exp_mid: Vec<IMatrix>,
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
    }

    /// True when outside proofs are attempted (finite horizon, |D| <= 2).
    pub fn proves_outside(&self) -> bool {
        self.outside.is_some()
    }

    /// Whether the box with center `c` and half widths `hw` (= level-0 half widths times
    /// `scale`) is inside: some candidate control sequence puts every corner image in the
    /// open target at a step k <= max_steps.
    fn inside(&self, c: &[Ival], scale: Ival, two_phase: &TwoPhase) -> bool {
        // the greedy sequence of the grid first (it usually works), then constant actions
        let start: Vec<f64> = c.iter().map(|&x| ival::mid(x)).collect();
        let seq = self.search.sequence(&start, self.max_steps);
        if self.witness_ok(c, scale, seq.into_iter().map(usize::from)) {
            return true;
        }
        let constant_steps = self.max_steps.min(400);
        if (0..self.gamma_u.len())
            .any(|a| self.witness_ok(c, scale, (0..constant_steps).map(|_| a)))
        {
            return true;
        }
        // short witness budgets: the deepest two-phase bang-bang sequence of the level-0
        // cell's center (searched once per cell, at its first piece that needs it)
        if self.max_steps <= 400 {
            let seq = two_phase.get_or_init(|| {
                self.search
                    .two_phase(&start, self.max_steps, TWO_PHASE_SWITCHES)
            });
            if let Some(seq) = seq {
                return self.witness_ok(c, scale, seq.iter().map(|&a| usize::from(a)));
            }
        }
        false
    }

    fn witness_ok(&self, c: &[Ival], scale: Ival, seq: impl Iterator<Item = usize>) -> bool {
        let mut x = c.to_vec();
        let mut seq = seq;
        for k in 0..=self.max_steps {
            if self.box_in_target(&x, k, scale) {
                return true;
            }
            let Some(a) = seq.next() else { return false };
            let Some(gu) = self.gamma_u.get(a) else {
                return false;
            };
            x = affine(&self.phi, &x, gu);
        }
        false
    }

    fn box_in_target(&self, center: &[Ival], k: usize, scale: Ival) -> bool {
        // necessary: the center is in the disc
        if !ival::certainly_lt(norm_sq_d(&self.coords, center), self.r_sq) {
            return false;
        }
        if self.n > CORNER_DIM {
            // the interval hull of the image: |x_r| <= |c_r| + sum_j |gens_rj| scale
            let Some(g) = self.gens.get(k) else {
                return false;
            };
            let sq = self.coords.iter().zip(g).fold(ival::ZERO, |s, (&row, gr)| {
                let spread = gr.iter().fold(ival::ZERO, |a, &x| a + ival::abs(x));
                s + ival::sqr(spread.mul_add(scale, ival::abs(center[row])))
            });
            return ival::certainly_lt(sq, self.r_sq);
        }
        let Some(offs) = self.offsets.get(k) else {
            return false;
        };
        offs.iter().all(|o| {
            let sq = self
                .coords
                .iter()
                .zip(o)
                .fold(ival::ZERO, |s, (&row, &off)| {
                    s + ival::sqr(off.mul_add(scale, center[row]))
                });
            ival::certainly_lt(sq, self.r_sq)
        })
    }

    /// Whether no control reaches the target from the box on [0, T].
    fn outside(&self, c: &[Ival], scale: Ival) -> bool {
        let Some(o) = &self.outside else { return false };
        let hw: Vec<Ival> = self.half.iter().map(|&h| h * scale).collect();
        self.outside_slab(o, c, &hw, 0, o.points - 1)
    }

    fn outside_slab(&self, o: &Outside, c: &[Ival], hw: &[Ival], i0: usize, i1: usize) -> bool {
        let (Some(t0), Some(t1)) = (
            u64::try_from(i0).ok().and_then(ival::point_u64),
            u64::try_from(i1).ok().and_then(ival::point_u64),
        ) else {
            return false;
        };
        let t = ival::hull(t0 * o.delta, t1 * o.delta);
        // direction guess: the direction best aligned with the free response at mid-slab
        let mid = (i0 + i1) / 2;
        let guess = o
            .exp_mid
            .get(mid.min(o.exp_mid.len().saturating_sub(1)))
            .map(|e| affine(e, c, &vec![ival::ZERO; self.n]));
        let nd = o.dirs.len();
        let best = match (guess, self.coords.as_slice()) {
            (Some(g), [k0, k1]) => {
                crate::search::direction::nearest(ival::mid(g[*k0]), ival::mid(g[*k1]), nd)
            }
            (Some(g), [k0]) => usize::from(ival::mid(g[*k0]) < 0.0),
            _ => 0,
        };
        // near the guess first; on the finest slabs every direction
        let leaf = i1 - i0 < 2;
        let tries: Vec<usize> = if leaf {
            (0..nd)
                .map(|k| {
                    (best
                        + if k % 2 == 0 {
                            k / 2
                        } else {
                            nd - k.div_ceil(2)
                        })
                        % nd
                })
                .collect()
        } else {
            [0usize, 1, nd - 1, 2, nd - 2]
                .iter()
                .map(|off| (best + off) % nd)
                .collect()
        };
        for j in tries {
            let w = eval_poly(&o.coeffs[j], t);
            // min over the box of w . x0 >= inf of sum_k (w_k c_k - |w_k| hw_k)
            let free = w
                .iter()
                .zip(c)
                .zip(hw)
                .fold(ival::ZERO, |s, ((&wk, &ck), &hk)| {
                    s + wk * ck - ival::abs(wk) * hk
                });
            let Some(integral) = o.table[j].get(i1).copied().and_then(ival::point) else {
                continue;
            };
            if ival::certainly_le(o.r_norm[j], free - integral) {
                return true;
            }
        }
        if i1 - i0 >= 2 {
            let m = (i0 + i1) / 2;
            return self.outside_slab(o, c, hw, i0, m) && self.outside_slab(o, c, hw, m, i1);
        }
        false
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
                    .map(|k| {
                        let i = u64::try_from(idx[k])
                            .ok()
                            .and_then(ival::point_u64)
                            .unwrap_or(ival::ENTIRE);
                        self.h[k].mul_add(i, self.lo[k])
                    })
                    .collect();
                if let Some(av) = &self.avoid {
                    self.classify_avoid(av, &c, ival::ZERO)
                } else if self.outside.is_some() && self.outside(&c, ival::ZERO) {
                    Verdict::Outside
                } else if self.inside(&c, ival::ZERO, &TwoPhase::new()) {
                    Verdict::Inside
                } else {
                    Verdict::Undecided
                }
            })
            .collect()
    }

    /// Avoid mode: `Inside` = every control reaches the open target at a time < T (V < 0
    /// required), `Outside` = some control keeps out of it on [0, T] (V = 0 required).
    fn classify_avoid(&self, av: &Avoid, c: &[Ival], scale: Ival) -> Verdict {
        // no control reaches the target at all: in particular one avoids it
        if self.outside(c, scale) {
            Verdict::Outside
        } else if self.every_control_reaches(av, c, scale) {
            Verdict::Inside
        } else if self.some_control_avoids(av, c, scale) {
            Verdict::Outside
        } else {
            Verdict::Undecided
        }
    }

    /// Whether at some step time k dt < T the set reachable from the box under all controls
    /// in U lies in the open target: for every direction d, d.x(t) <= sup over the box of
    /// (e^{A^T t} d).x0 + int_0^t rho_U(B^T e^{A^T s} d) ds, and these half-planes bound a
    /// polygon inside the disc (consecutive directions d_j, d_{j+1} at angle theta_j: a unit
    /// vector e between them is a d_j + b d_{j+1} with a, b >= 0, a + b <= 1/cos(theta_j/2),
    /// so e.x <= max(c_j, c_{j+1}) / cos(theta_j / 2) for c_j the normalized bounds).
    fn every_control_reaches(&self, av: &Avoid, c: &[Ival], scale: Ival) -> bool {
        let Some(o) = &self.outside else { return false };
        let hw: Vec<Ival> = self.half.iter().map(|&h| h * scale).collect();
        // screen: the center under the first action must be in the target at that step
        let mut z = c.to_vec();
        let Some(g0) = self.gamma_u.first() else {
            return false;
        };
        for k in 0..self.steps {
            if k > 0 {
                z = affine(&self.phi, &z, g0);
            }
            if !ival::certainly_lt(norm_sq_d(&self.coords, &z), self.r_sq) {
                continue;
            }
            let i = k * TABLE_PER_STEP;
            let Some(t) = u64::try_from(i).ok().and_then(ival::point_u64) else {
                return false;
            };
            let t = t * o.delta;
            let upper: Vec<Ival> = o
                .coeffs
                .iter()
                .zip(&av.upper)
                .map(|(cf, up)| {
                    let w = eval_poly(cf, t);
                    let free = w
                        .iter()
                        .zip(c)
                        .zip(&hw)
                        .fold(ival::ZERO, |s, ((&wk, &ck), &hk)| {
                            s + wk * ck + ival::abs(wk) * hk
                        });
                    free + up
                        .get(i)
                        .copied()
                        .and_then(ival::point)
                        .unwrap_or(ival::ENTIRE)
                })
                .collect();
            let inside = match (&av.inv_half_cos, o.dirs.len()) {
                // |D| = 1: the directions are +e and -e, the target (-r, r)
                (_, 2) if self.coords.len() == 1 => upper
                    .iter()
                    .zip(&o.r_norm)
                    .all(|(&u, &rn)| ival::certainly_lt(u, rn)),
                (Some(hc), nd) => (0..nd).all(|j| {
                    let j1 = (j + 1) % nd;
                    ival::certainly_lt(upper[j] / o.r_norm[j] * hc[j], ival::ONE)
                        && ival::certainly_lt(upper[j1] / o.r_norm[j1] * hc[j], ival::ONE)
                }),
                _ => false,
            };
            if inside {
                return true;
            }
        }
        false
    }

    /// Whether a candidate control sequence (each constant action, the value-maximizing
    /// greedy sequence) keeps every point of the box out of the open target on [0, T]:
    /// on every sub-interval of every step, a direction d with d.x(t) >= r ||d|| for the
    /// whole box.
    fn some_control_avoids(&self, av: &Avoid, c: &[Ival], scale: Ival) -> bool {
        let hw: Vec<Ival> = self.half.iter().map(|&h| h * scale).collect();
        let start: Vec<f64> = c.iter().map(|&x| ival::mid(x)).collect();
        let greedy = av.search.sequence(&start, self.steps);
        let candidates =
            (0..self.gamma_u.len())
                .map(|a| vec![a; self.steps])
                .chain(std::iter::once(
                    greedy.into_iter().map(usize::from).collect::<Vec<_>>(),
                ));
        for seq in candidates {
            let mut z = c.to_vec();
            let mut ok = seq.len() >= self.steps;
            for (k, &a) in seq.iter().enumerate().take(self.steps) {
                let Some(u) = self.search_action(a) else {
                    ok = false;
                    break;
                };
                let Some(t0) = u64::try_from(k).ok().and_then(ival::point_u64) else {
                    ok = false;
                    break;
                };
                if !self.clear_on(&z, &u, &hw, t0 * self.dt, ival::ZERO, self.dt, 0) {
                    ok = false;
                    break;
                }
                z = affine(&self.phi, &z, &self.gamma_u[a]);
            }
            if ok {
                return true;
            }
        }
        false
    }

    fn search_action(&self, a: usize) -> Option<Vec<Ival>> {
        self.gamma_u.get(a)?;
        self.actions_enc.get(a).cloned()
    }

    /// Whether for every tau in [tau0, tau1] the box with center trajectory
    /// z(tau) = e^{A tau} z + Gamma(tau) u (from the step start `z` at absolute time
    /// `t_step`) stays out of the open target; bisects tau up to 4 times.
    #[allow(clippy::too_many_arguments)]
    fn clear_on(
        &self,
        z: &[Ival],
        u: &[Ival],
        hw: &[Ival],
        t_step: Ival,
        tau0: Ival,
        tau1: Ival,
        depth: u32,
    ) -> bool {
        let tau = ival::hull(tau0, tau1);
        let e = self.flow.exp_at(tau);
        let g = self.flow.gamma_at(tau);
        let gu = affine(&g, u, &vec![ival::ZERO; self.n]);
        let zt = affine(&e, z, &gu);
        // direction: the center's D-part (a point vector)
        let mut d = vec![ival::ZERO; self.n];
        for &k in &self.coords {
            d[k] = ival::point(ival::mid(zt[k])).unwrap_or(ival::ZERO);
        }
        let dn = ival::sqrt(norm_sq_d(&self.coords, &d));
        if ival::certainly_lt(ival::ZERO, dn) {
            // e^{A^T t} d over the absolute times of the sub-interval
            let ea = self.flow.exp_at(t_step + tau);
            let spread = (0..self.n).fold(ival::ZERO, |s, j| {
                let wj = (0..self.n).fold(ival::ZERO, |acc, i| ea[i][j].mul_add(d[i], acc));
                s + ival::abs(wj) * hw[j]
            });
            let along = (0..self.n).fold(ival::ZERO, |s, i| d[i].mul_add(zt[i], s));
            if ival::certainly_le(self.radius * dn, along - spread) {
                return true;
            }
        }
        if depth >= 4 {
            return false;
        }
        let two = ival::point(2.0).unwrap_or(ival::ONE);
        let mid = (tau0 + tau1) / two;
        self.clear_on(z, u, hw, t_step, tau0, mid, depth + 1)
            && self.clear_on(z, u, hw, t_step, mid, tau1, depth + 1)
    }

    /// Classifies one box: level-0 cell with lowest node `idx`, piece `local` at `level`.
    fn classify(&self, idx: &[usize], level: u32, local: &[u64], two_phase: &TwoPhase) -> Verdict {
        let scale = ival::ONE / ival::point_u64(1u64 << level).unwrap_or(ival::ONE);
        // center = lo + h (idx + (local + 1/2) / 2^level)
        let c: Vec<Ival> = (0..self.n)
            .map(|k| {
                let i = u64::try_from(idx[k])
                    .ok()
                    .and_then(ival::point_u64)
                    .unwrap_or(ival::ENTIRE);
                let l = ival::point_u64(local[k]).unwrap_or(ival::ENTIRE);
                let half = ival::point(0.5).unwrap_or(ival::ENTIRE);
                self.h[k].mul_add(i + (l + half) * scale, self.lo[k])
            })
            .collect();
        if let Some(av) = &self.avoid {
            return self.classify_avoid(av, &c, scale);
        }
        // most cells of a finite-horizon grid are far from the tube: try the cheap outside
        // proof first there (the order changes only the work, not what is proved)
        if self.outside.is_some() && self.outside(&c, scale) {
            Verdict::Outside
        } else if self.inside(&c, scale, two_phase) {
            Verdict::Inside
        } else {
            Verdict::Undecided
        }
    }
}

/// The upper Riemann sums of the control's support term for one direction d, whose
/// e^{A^T s} d has the polynomial coefficients `cf`: entry i (i = 0..=per) is an upper bound
/// on int_0^{i delta} max(0, rho_U(+-B^T e^{A^T s} d)) ds (`negate`: the minus sign, the
/// bound *outside* subtracts; else the plus sign, the bound avoid's containment adds), with
/// `sub` = delta / TABLE_SUB enclosed and rho_U(g) = sum_j max(g_j lo_j, g_j hi_j).
#[allow(clippy::too_many_arguments)]
fn support_table(
    flow: &Flow,
    cf: &[Vec<Ival>],
    ulo: &[Ival],
    uhi: &[Ival],
    per: usize,
    sub: Ival,
    negate: bool,
) -> Vec<f64> {
    let mut acc = ival::ZERO;
    let mut out = Vec::with_capacity(per + 1);
    out.push(0.0);
    for i in 0..per {
        for s in 0..TABLE_SUB {
            let k = (i * TABLE_SUB + s) as u64;
            let s_lo = ival::point_u64(k).unwrap_or(ival::ENTIRE) * sub;
            let s_hi = ival::point_u64(k + 1).unwrap_or(ival::ENTIRE) * sub;
            let g = flow.b_transpose(&eval_poly(cf, ival::hull(s_lo, s_hi)));
            let rho = g.iter().enumerate().fold(ival::ZERO, |acc, (j, &gj)| {
                let gj = if negate { ival::ZERO - gj } else { gj };
                acc + ival::max(gj * ulo[j], gj * uhi[j])
            });
            let top = ival::point(ival::max(rho, ival::ZERO).sup()).unwrap_or(ival::ENTIRE);
            acc = top.mul_add(sub, acc);
        }
        out.push(acc.sup());
    }
    out
}

/// The avoid-mode tables: the upper support integrals per direction and the half-angle
/// cosines of consecutive directions.
fn build_avoid(
    flow: &Flow,
    p: &ProblemModel,
    m: &IntervalModel,
    o: &Outside,
    search: &Greedy,
) -> Avoid {
    let ulo: Vec<Ival> = p.u_lo.iter().map(enclose).collect();
    let uhi: Vec<Ival> = p.u_hi.iter().map(enclose).collect();
    let per = o.points - 1;
    let sub = o.delta / ival::point_u64(TABLE_SUB as u64).unwrap_or(ival::ONE);
    let upper = o
        .coeffs
        .iter()
        .map(|cf| support_table(flow, cf, &ulo, &uhi, per, sub, false))
        .collect();
    let inv_half_cos = if p.cost.coords.len() == 2 {
        let (k0, k1) = (p.cost.coords[0], p.cost.coords[1]);
        let nd = o.dirs.len();
        let two = ival::point(2.0).unwrap_or(ival::ONE);
        let pairs: Option<Vec<Ival>> = (0..nd)
            .map(|j| {
                let (a, b) = (&o.dirs[j], &o.dirs[(j + 1) % nd]);
                let cross = a[k0] * b[k1] - a[k1] * b[k0];
                let dot = a[k0] * b[k0] + a[k1] * b[k1];
                // 0 < theta_j < pi (counterclockwise turn) and cos(theta_j / 2)
                ival::certainly_lt(ival::ZERO, cross).then(|| {
                    let na = ival::sqrt(norm_sq_d(&p.cost.coords, a));
                    let nb = ival::sqrt(norm_sq_d(&p.cost.coords, b));
                    let cos = dot / (na * nb);
                    ival::ONE / ival::sqrt((ival::ONE + cos) / two)
                })
            })
            .collect();
        pairs
    } else {
        None
    };
    let mut search = search.clone();
    search.maximize = true;
    let _ = m;
    Avoid {
        upper,
        inv_half_cos,
        search,
    }
}

fn build_outside(
    flow: &Flow,
    p: &ProblemModel,
    m: &IntervalModel,
    t: &BigRational,
    steps: u64,
) -> Outside {
    let n = p.dim;
    let per = usize::try_from(steps).unwrap_or(1).max(1) * TABLE_PER_STEP;
    let delta_q = t / q_int(per);
    let delta = enclose(&delta_q);
    let sub = enclose(&(&delta_q / q_int(TABLE_SUB)));
    let two_pi = ival::point(2.0).unwrap_or(ival::ONE) * ival::PI;
    let dcount = if p.cost.coords.len() == 1 {
        2
    } else {
        DIRECTIONS
    };
    let mut dirs = Vec::with_capacity(dcount);
    for j in 0..dcount {
        let mut d = vec![ival::ZERO; n];
        if p.cost.coords.len() == 1 {
            d[p.cost.coords[0]] = if j == 0 {
                ival::ONE
            } else {
                ival::ZERO - ival::ONE
            };
        } else {
            let theta = two_pi * ival::point_u64(j as u64).unwrap_or(ival::ZERO)
                / ival::point_u64(dcount as u64).unwrap_or(ival::ONE);
            let (s, c) = ival::sin_cos(theta);
            // any direction is sound: use exact f64 points near (cos, sin)
            d[p.cost.coords[0]] = ival::point(ival::mid(c)).unwrap_or(ival::ZERO);
            d[p.cost.coords[1]] = ival::point(ival::mid(s)).unwrap_or(ival::ZERO);
        }
        dirs.push(d);
    }
    let r_norm = dirs
        .iter()
        .map(|d| m.radius * ival::sqrt(norm_sq_d(&p.cost.coords, d)))
        .collect();
    let coeffs: Vec<Vec<Vec<Ival>>> = dirs.iter().map(|d| flow.adjoint_coeffs(d)).collect();
    let ulo: Vec<Ival> = p.u_lo.iter().map(enclose).collect();
    let uhi: Vec<Ival> = p.u_hi.iter().map(enclose).collect();
    let table = coeffs
        .iter()
        .map(|cf| support_table(flow, cf, &ulo, &uhi, per, sub, true))
        .collect();
    let exp_mid = (0..per)
        .map(|i| {
            let tm = (ival::point_u64(i as u64).unwrap_or(ival::ZERO)
                + ival::point(0.5).unwrap_or(ival::ZERO))
                * delta;
            flow.exp_at(tm)
        })
        .collect();
    Outside {
        dirs,
        r_norm,
        coeffs,
        table,
        delta,
        points: per + 1,
        exp_mid,
    }
}

/// The value bounds of the multilinear interpolant on a piece: [min, max] over the piece's
/// corners (a multilinear function on a box attains its extremes at corners), each corner
/// value enclosed in interval arithmetic from the exact vertex values.
fn piece_bounds(
    values: &[Ival],
    strides: &[usize],
    base: usize,
    n: usize,
    level: u32,
    local: &[u64],
) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    if level == 0 {
        // the piece is the cell: its corners are the vertices (2^n look-ups, not 4^n)
        for vert in 0..(1usize << n) {
            let idx = (0..n)
                .filter(|k| vert >> k & 1 == 1)
                .fold(base, |i, k| i + strides[k]);
            let v = values.get(idx).copied().unwrap_or(ival::ENTIRE);
            lo = lo.min(v.inf());
            hi = hi.max(v.sup());
        }
        return (lo, hi);
    }
    let denom = ival::point_u64(1u64 << level).unwrap_or(ival::ONE);
    for corner in 0..(1usize << n) {
        // local coordinate of this corner of the piece on each axis: (local + bit) / 2^level
        let t: Vec<Ival> = (0..n)
            .map(|k| {
                (ival::point_u64(local[k] + (corner as u64 >> k & 1)).unwrap_or(ival::ENTIRE))
                    / denom
            })
            .collect();
        let mut v = ival::ZERO;
        for vert in 0..(1usize << n) {
            let mut w = ival::ONE;
            let mut idx = base;
            for k in 0..n {
                if vert >> k & 1 == 1 {
                    w *= t[k];
                    idx += strides[k];
                } else {
                    w *= ival::ONE - t[k];
                }
            }
            v = w.mul_add(values.get(idx).copied().unwrap_or(ival::ENTIRE), v);
        }
        lo = lo.min(v.inf());
        hi = hi.max(v.sup());
    }
    (lo, hi)
}

/// Cells classified per chunk of [`Classifier::run_with`].
pub const CHUNK: usize = 1024;

/// The cells of a run, in C order: all of them when `complete`, else a prefix (the run
/// stopped once the mismatches decided the verdict).
pub struct Classified {
    pub cells: Vec<CellResult>,
    pub complete: bool,
}

/// Bounds (lo, hi) of the value on a piece: (cell multi-index, its base node, level, local).
pub type PieceBound<'a> = dyn Fn(&[usize], usize, u32, &[u64]) -> (f64, f64) + Sync + 'a;

/// What one cell's walk carries.
struct Walk<'a> {
    cost: CostKind,
    zeta: &'a BigRational,
    idx: &'a [usize],
    base: usize,
    bound: &'a PieceBound<'a>,
    two_phase: TwoPhase,
}

/// What a decided piece requires of the value: the one definition both the check and its
/// report row use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Requirement {
    /// inside: V < 0
    Negative,
    /// outside, travel cost: |V| <= zeta
    NearZero,
    /// outside, reach cost (a level-set value): V >= -zeta
    NotBelowMinusZeta,
    /// undecided: nothing
    Nothing,
}

impl Requirement {
    /// The requirement of a piece with `verdict` under `cost`.
    pub fn of(verdict: Verdict, cost: CostKind) -> Requirement {
        match (verdict, cost) {
            (Verdict::Inside, _) => Requirement::Negative,
            (Verdict::Outside, CostKind::Travel) => Requirement::NearZero,
            (Verdict::Outside, CostKind::Reach) => Requirement::NotBelowMinusZeta,
            (Verdict::Undecided, _) => Requirement::Nothing,
        }
    }

    /// Whether every value in [lo, hi] meets the requirement (compared exactly).
    pub fn holds(self, lo: f64, hi: f64, zeta: &BigRational) -> bool {
        match self {
            Requirement::Negative => hi.partial_cmp(&0.0) == Some(std::cmp::Ordering::Less),
            Requirement::NearZero => le_f64_rat(hi, zeta) && ge_f64_rat(lo, &(-zeta.clone())),
            Requirement::NotBelowMinusZeta => ge_f64_rat(lo, &(-zeta.clone())),
            Requirement::Nothing => true,
        }
    }

    /// The requirement in words, with the tolerance `zeta` printed.
    pub fn text(self, zeta: &impl std::fmt::Display) -> String {
        match self {
            Requirement::Negative => "V < 0".into(),
            Requirement::NearZero => format!("|V| <= {zeta}"),
            Requirement::NotBelowMinusZeta => format!("V >= -{zeta}"),
            Requirement::Nothing => "nothing".into(),
        }
    }
}

fn violates(verdict: Verdict, cost: CostKind, lo: f64, hi: f64, zeta: &BigRational) -> bool {
    !Requirement::of(verdict, cost).holds(lo, hi, zeta)
}

impl Classifier {
    /// Classifies every cell (bisecting undecided ones) and checks the value's sign on every
    /// decided piece. Deterministic: cells are independent and collected in order.
    pub fn run(
        &self,
        m: &IntervalModel,
        values: &[Ival],
        cost: CostKind,
        zeta: &BigRational,
        stop_after: Option<u64>,
    ) -> Classified {
        let bound = |_: &[usize], base: usize, level: u32, local: &[u64]| {
            piece_bounds(values, &m.strides, base, self.n, level, local)
        };
        self.run_with(m, cost, zeta, &bound, stop_after)
    }

    /// [`Classifier::run`] for any value: `bound(cell, base node, level, local)` returns
    /// (lo, hi) with lo <= V <= hi on the piece. Cells are classified in C order, in chunks
    /// of [`CHUNK`] cells; with `stop_after = Some(k)` the run stops after the first chunk
    /// that brings the mismatched cells above k (the verdict is then decided), so a wrong
    /// value costs no more than a right one. Deterministic: the chunks do not depend on
    /// the number of threads.
    pub fn run_with(
        &self,
        m: &IntervalModel,
        cost: CostKind,
        zeta: &BigRational,
        bound: &PieceBound<'_>,
        stop_after: Option<u64>,
    ) -> Classified {
        let cell_shape: Vec<usize> = m.shape.iter().map(|&s| s.saturating_sub(1)).collect();
        let cells: usize = cell_shape.iter().product();
        let mut out: Vec<CellResult> = Vec::new();
        let mut mismatched = 0u64;
        let mut start = 0usize;
        while start < cells {
            let end = cells.min(start.saturating_add(CHUNK));
            let chunk = self.run_cells(&cell_shape, m, cost, zeta, bound, start..end);
            mismatched += chunk.iter().filter(|c| !c.mismatches.is_empty()).count() as u64;
            out.extend(chunk);
            start = end;
            if stop_after.is_some_and(|k| mismatched > k) && start < cells {
                return Classified {
                    cells: out,
                    complete: false,
                };
            }
        }
        Classified {
            cells: out,
            complete: true,
        }
    }

    fn run_cells(
        &self,
        cell_shape: &[usize],
        m: &IntervalModel,
        cost: CostKind,
        zeta: &BigRational,
        bound: &PieceBound<'_>,
        range: std::ops::Range<usize>,
    ) -> Vec<CellResult> {
        range
            .into_par_iter()
            .map(|flat| {
                let mut idx = vec![0usize; self.n];
                let mut r = flat;
                for k in (0..self.n).rev() {
                    idx[k] = r % cell_shape[k];
                    r /= cell_shape[k];
                }
                let base: usize = idx.iter().zip(&m.strides).map(|(i, s)| i * s).sum();
                let mut res = CellResult {
                    class: CellClass::Undecided,
                    area: [0; 3],
                    mismatches: Vec::new(),
                };
                let mut seen = [false; 3];
                let walk = Walk {
                    cost,
                    zeta,
                    idx: &idx,
                    base,
                    bound,
                    two_phase: TwoPhase::new(),
                };
                self.descend(&walk, 0, &vec![0; self.n], &mut res, &mut seen);
                res.class = match seen {
                    [true, false, false] => CellClass::Inside,
                    [false, true, false] => CellClass::Outside,
                    [false, false, true] => CellClass::Undecided,
                    _ => CellClass::Mixed,
                };
                res
            })
            .collect()
    }

    fn descend(
        &self,
        w: &Walk<'_>,
        level: u32,
        local: &[u64],
        res: &mut CellResult,
        seen: &mut [bool; 3],
    ) {
        let v = self.classify(w.idx, level, local, &w.two_phase);
        if v == Verdict::Undecided && level < self.depth {
            for child in 0..(1u64 << self.n) {
                let l: Vec<u64> = (0..self.n)
                    .map(|k| 2 * local[k] + (child >> k & 1))
                    .collect();
                self.descend(w, level + 1, &l, res, seen);
            }
            return;
        }
        let area = piece_area(self.n, self.depth, level);
        let slot = match v {
            Verdict::Inside => 0,
            Verdict::Outside => 1,
            Verdict::Undecided => 2,
        };
        res.area[slot] += area;
        seen[slot] = true;
        if v != Verdict::Undecided {
            let (lo, hi) = (w.bound)(w.idx, w.base, level, local);
            if violates(v, w.cost, lo, hi, w.zeta) {
                res.mismatches.push(PieceMismatch {
                    verdict: v,
                    level,
                    local: local.to_vec(),
                    value_lo: lo,
                    value_hi: hi,
                });
            }
        }
    }
}
