//! UNTRUSTED: the `sign` prover. For every cell it searches a piece tree and a proof per
//! leaf (witness controls, support bounds) and writes them as an `hjrl/sign-hint/v1`. Every
//! candidate is tested with the checker's own proof obligations (`Classifier::reach_holds`,
//! `outside_holds`, ...), so a hint it writes passes `hjrl-verify`; what it fails to prove
//! stays undecided. Its heuristics are free to change: they change what is decided, never
//! whether a decided piece is right.

use super::greedy::Greedy;
use super::unicycle::{self, Guide};
use crate::format::problem_model::ProblemModel;
use crate::format::sign_hint::{SignHint, INSIDE, OUTSIDE, SPLIT, UNDECIDED};
use crate::verify::interval_model::IntervalModel;
use crate::verify::ival::{self, Ival};
use crate::verify::sign::{effective_depth, runs_of, Classifier, Unsupported, CORNER_DIM};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Switch steps the two-phase bang-bang search tries (evenly spaced).
const TWO_PHASE_SWITCHES: usize = 32;
/// Longest inside witness tried for a network value (then the piece stays undecided): a
/// network's values guide the greedy witness poorly where |V| is tiny.
pub const NETWORK_WITNESS_STEPS: usize = 160;
/// Constant-action candidates run at most this many steps.
const CONSTANT_STEPS: usize = 400;

/// The two-phase candidate of one level-0 cell, searched at most once.
type TwoPhase = std::cell::OnceCell<Option<Vec<u16>>>;

/// A verdict on one box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Inside,
    Outside,
    Undecided,
}

/// What the search found for one box: its verdict, the witness its proof uses (reach
/// inside: the control; avoid outside: the evasive control, empty for a support-bound
/// proof), and for an undecided box whether bisecting it may pay.
struct Found {
    verdict: Verdict,
    witness: Option<Vec<usize>>,
    near: bool,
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

/// The prover of one certificate: the checker's classifier (its proof obligations) and the
/// greedy guidance from the value's node values.
pub struct SignProver {
    c: Classifier,
    greedy: Greedy,
    /// avoid mode: the value-maximizing greedy
    evasive: Greedy,
    /// the unicycle systems' guide (then `greedy` and `evasive` are unused)
    guide: Option<Guide>,
    /// the longest reach witness tried
    max_steps: usize,
    depth: u32,
    n: usize,
    /// progress lines on stderr ([`SignProver::with_progress`])
    progress: bool,
}

impl SignProver {
    /// The prover for `p` guided by `values` (the value at every grid node, C order),
    /// bisecting undecided boxes up to `depth` (capped by `effective_depth`), reach witnesses
    /// at most `max_steps` long (`None`: what the problem allows).
    pub fn new(
        p: &ProblemModel,
        m: &IntervalModel,
        values: &[f64],
        depth: u32,
        max_steps: Option<usize>,
    ) -> Result<SignProver, Unsupported> {
        let c = Classifier::new(p, m)?;
        let (phi, gamma_u) = c.step_mids();
        let greedy = Greedy {
            n: p.dim,
            phi,
            gamma_u,
            lo: m.lo.iter().map(|&x| ival::mid(x)).collect(),
            h: m.h.iter().map(|&x| ival::mid(x)).collect(),
            nodes: m.shape.clone(),
            strides: m.strides.clone(),
            values: values.to_vec(),
            coords: p.cost.coords.clone(),
            radius: ival::mid(m.radius),
            maximize: false,
        };
        let evasive = Greedy {
            maximize: true,
            ..greedy.clone()
        };
        let limit = c.step_limits().0;
        let guide = c.unicycle().and_then(|_| Guide::new(p, m, values));
        Ok(SignProver {
            guide,
            max_steps: max_steps.map_or(limit, |k| k.min(limit)),
            depth: effective_depth(p.dim, depth),
            n: p.dim,
            c,
            greedy,
            evasive,
            progress: false,
        })
    }

    /// The prover printing a line on stderr per twentieth of the open-loop cells and per
    /// cover pass (`hjrl prove --progress`).
    pub fn with_progress(mut self, on: bool) -> SignProver {
        self.progress = on;
        self
    }

    /// Every cell's piece tree and proofs, as a hint (deterministic: cells in C order).
    pub fn prove(&self, m: &IntervalModel) -> SignHint {
        self.prove_cells(m, 0..usize::MAX)
    }

    /// [`SignProver::prove`] for the cells `cells` (flat, C order; `hjrl prove --shard`):
    /// a hint of their trees only, whose `cells` is their number. Each cell's tree is the
    /// one the whole run writes, so the slices' hints concatenated in order are its hint.
    pub fn prove_cells(&self, m: &IntervalModel, cells: std::ops::Range<usize>) -> SignHint {
        let shape = m.cell_shape();
        let total = m.cell_count();
        let cells = cells.start.min(total)..cells.end.min(total);
        let count = cells.len();
        let (done, start) = (AtomicUsize::new(0), Instant::now());
        let step = count.div_ceil(20).max(1);
        let per_cell: Vec<(Vec<u8>, Vec<u32>)> = cells
            .into_par_iter()
            .map(|flat| {
                let mut idx = vec![0usize; self.n];
                let mut r = flat;
                for k in (0..self.n).rev() {
                    idx[k] = r % shape[k];
                    r /= shape[k];
                }
                let mut out = (Vec::new(), Vec::new());
                let two_phase = TwoPhase::new();
                self.prove_piece(&idx, &two_phase, 0, &vec![0; self.n], &mut out);
                let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                if self.progress && (d % step == 0 || d == count) {
                    let secs = start.elapsed().as_secs_f64();
                    eprintln!("sign open loop: {d} of {count} cells, {secs:.1} s");
                }
                out
            })
            .collect();
        let mut h = SignHint {
            dim: u32::try_from(self.n).unwrap_or(u32::MAX),
            cells: count as u64,
            ..SignHint::default()
        };
        for (t, w) in per_cell {
            h.tokens.extend(t);
            h.words.extend(w);
        }
        h
    }

    /// `hint` (every cell's) with the undecided pieces of a unicycle system covered where
    /// the feedback passes can ([`super::cover::cover`]): the hint, the passes, the pieces
    /// covered. Unchanged for the other systems.
    pub fn cover(&self, m: &IntervalModel, hint: SignHint) -> (SignHint, usize, usize) {
        match &self.guide {
            Some(g) => super::cover::cover(&self.c, g, m, hint, self.progress),
            None => (hint, 0, 0),
        }
    }

    fn prove_piece(
        &self,
        idx: &[usize],
        two_phase: &TwoPhase,
        level: u32,
        local: &[u64],
        out: &mut (Vec<u8>, Vec<u32>),
    ) {
        let (c, scale) = self.c.piece_box(idx, level, local);
        let found = self.search_box(&c, scale, two_phase);
        let record = found.witness.as_deref().map(witness_words);
        let verdict = match record {
            Some(None) => Verdict::Undecided,
            _ => found.verdict,
        };
        if verdict == Verdict::Undecided && found.near && level < self.depth {
            out.0.push(SPLIT);
            for child in 0..(1u64 << self.n) {
                let l: Vec<u64> = (0..self.n)
                    .map(|k| 2 * local[k] + (child >> k & 1))
                    .collect();
                self.prove_piece(idx, two_phase, level + 1, &l, out);
            }
            return;
        }
        out.0.push(match verdict {
            Verdict::Inside => INSIDE,
            Verdict::Outside => OUTSIDE,
            Verdict::Undecided => UNDECIDED,
        });
        if let (Some(Some(r)), false) = (record, verdict == Verdict::Undecided) {
            out.1.extend(r);
        }
    }

    /// The verdict of every grid node as a point (a box of width 0), C order.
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
                        m.h[k].mul_add(i, m.lo[k])
                    })
                    .collect();
                self.search_box(&c, ival::ZERO, &TwoPhase::new()).verdict
            })
            .collect()
    }

    /// A proof for the box with center `c` and half widths `scale` times the level-0 ones.
    fn search_box(&self, c: &[Ival], scale: Ival, two_phase: &TwoPhase) -> Found {
        if let (Some(uni), Some(g)) = (self.c.unicycle(), &self.guide) {
            return search_unicycle(&self.c, uni, g, c, scale);
        }
        if self.c.is_avoid() {
            return self.search_avoid(c, scale);
        }
        // most cells of a finite-horizon grid are far from the tube: the cheap outside proof
        // first (the order changes only the work, not what is proved)
        if self.c.outside_holds(c, scale) {
            return Found::new(Verdict::Outside, None);
        }
        match self.find_inside(c, scale, two_phase) {
            Ok(seq) => Found::new(Verdict::Inside, Some(seq)),
            Err(near) => Found {
                // bisect every undecided box where it is cheap (2^n children) or where
                // outside proofs may decide the children
                near: near || self.n <= 3 || self.c.proves_outside(),
                ..Found::new(Verdict::Undecided, None)
            },
        }
    }

    /// Avoid mode: outside by support bounds (an empty record), inside when every control
    /// reaches, outside by an evasive candidate (each constant action, the greedy maximizer).
    fn search_avoid(&self, c: &[Ival], scale: Ival) -> Found {
        if self.c.outside_holds(c, scale) {
            return Found::new(Verdict::Outside, Some(Vec::new()));
        }
        if self.c.all_reach_holds(c, scale) {
            return Found::new(Verdict::Inside, None);
        }
        let steps = self.c.step_limits().1;
        let start: Vec<f64> = c.iter().map(|&x| ival::mid(x)).collect();
        let greedy: Vec<usize> = self
            .evasive
            .sequence(&start, steps)
            .into_iter()
            .map(usize::from)
            .collect();
        let actions = self.greedy.gamma_u.len();
        let found = (0..actions)
            .map(|a| vec![a; steps])
            .chain(std::iter::once(greedy))
            .find(|seq| self.c.avoid_holds(c, scale, seq));
        match found {
            Some(seq) => Found::new(Verdict::Outside, Some(seq[..steps].to_vec())),
            None => Found::new(Verdict::Undecided, None),
        }
    }

    /// A reach witness for the box, cut at its hitting step; without one, `Err(near)`:
    /// whether some candidate brought the box's center into the target (in f64).
    fn find_inside(
        &self,
        c: &[Ival],
        scale: Ival,
        two_phase: &TwoPhase,
    ) -> Result<Vec<usize>, bool> {
        let near = std::cell::Cell::new(false);
        let start: Vec<f64> = c.iter().map(|&x| ival::mid(x)).collect();
        let half: Vec<f64> = self
            .c
            .half_widths()
            .iter()
            .map(|&h| h * ival::mid(scale))
            .collect();
        // an f64 simulation first skips sequences that do not bring the center in and finds
        // where the corners enter; the checker's test decides
        let cut = |seq: Vec<usize>| {
            let k0 = self.greedy.entry_step(&start, &half, &seq, false)?;
            near.set(true);
            let checked = |k: usize| {
                let runs = runs_of(seq.get(..k)?)?;
                self.c
                    .reach_holds(c, scale, &runs)
                    .then(|| seq[..k].to_vec())
            };
            if self.n <= CORNER_DIM {
                // where the f64 corners enter, and a few steps on (rounding)
                let k1 = self.greedy.entry_step(&start, &half, &seq, true)?.max(k0);
                if let Some(w) = (k1..=k1 + 8).find_map(checked) {
                    return Some(w);
                }
            }
            checked(self.c.first_hit(c, scale, seq.iter().copied())?)
        };
        // the greedy sequence of the value first (it usually works), then constant actions;
        // above 3 dimensions (where one greedy run costs K A 2^n look-ups) only where the
        // value says the center is in its tube
        if self.n <= 3 || self.greedy.value_at(&start) < 0.0 {
            let seq = self.greedy.sequence(&start, self.max_steps);
            if let Some(w) = cut(seq.into_iter().map(usize::from).collect()) {
                return Ok(w);
            }
        }
        let constant_steps = self.max_steps.min(CONSTANT_STEPS);
        for a in 0..self.greedy.gamma_u.len() {
            if let Some(w) = cut(vec![a; constant_steps]) {
                return Ok(w);
            }
        }
        // short witness budgets: the deepest two-phase bang-bang sequence of the level-0
        // cell's center (searched once per cell, at its first piece that needs it)
        if self.max_steps <= CONSTANT_STEPS {
            let seq = two_phase.get_or_init(|| {
                self.greedy
                    .two_phase(&start, self.max_steps, TWO_PHASE_SWITCHES)
            });
            if let Some(w) = seq
                .as_ref()
                .and_then(|seq| cut(seq.iter().map(|&a| usize::from(a)).collect()))
            {
                return Ok(w);
            }
        }
        Err(near.get())
    }
}

/// A unicycle system's piece: the likelier verdict first (by the value at its center).
fn search_unicycle(
    cl: &Classifier,
    uni: &crate::verify::sign::Unicycles,
    g: &Guide,
    c: &[Ival],
    scale: Ival,
) -> Found {
    let center = [ival::mid(c[0]), ival::mid(c[1]), ival::mid(c[2])];
    let piece = cl.unicycle_piece(c, scale);
    // the value at the piece's corners says which proof may hold (a guess: the scheme's
    // sign is not the truth, so a straddling piece tries both)
    let half: Vec<f64> = cl
        .half_widths()
        .iter()
        .map(|&h| h * ival::mid(scale))
        .collect();
    let (mut neg, mut pos) = (false, false);
    for corner in 0..8 {
        let y: [f64; 3] = std::array::from_fn(|k| {
            center[k]
                + if corner >> k & 1 == 1 {
                    half[k]
                } else {
                    -half[k]
                }
        });
        let v = g.value_at(&y);
        neg |= v < 0.0;
        pos |= v >= 0.0;
    }
    let outside_proofs = uni.limits().0 > 0;
    let order: &[bool] = match (neg, pos) {
        (true, false) => &[false],
        // no outside proof without a finite horizon, and nothing in the value says inside
        (false, true) if !outside_proofs => {
            return Found {
                near: false,
                ..Found::new(Verdict::Undecided, None)
            }
        }
        (false, true) => &[true],
        _ if g.value_at(&center) < 0.0 => &[false, true],
        _ => &[true, false],
    };
    for &outside in order {
        if let Some(seq) = unicycle::find(uni, g, &piece, &center, outside) {
            let v = if outside {
                Verdict::Outside
            } else {
                Verdict::Inside
            };
            return Found::new(v, Some(seq));
        }
    }
    Found::new(Verdict::Undecided, None)
}

/// A witness record: its length word, then its runs (`None` when an action index does not
/// fit 16 bits).
fn witness_words(seq: &[usize]) -> Option<Vec<u32>> {
    let runs = runs_of(seq)?;
    let mut out = vec![u32::try_from(runs.len()).ok()?];
    out.extend(runs);
    Some(out)
}

/// The node values a network's prover is guided by (f64 midpoints of its enclosure at
/// every grid node: any guidance is sound, the witnesses are checked).
pub fn network_node_values(
    m: &IntervalModel,
    net: &crate::format::network::NetworkModel,
) -> Vec<f64> {
    let eval = crate::verify::network::forward::NetEval::new(net, m.dim);
    (0..m.node_count)
        .into_par_iter()
        .map(|flat| {
            let idx = m.multi_index(flat);
            let x: Vec<f64> = idx
                .iter()
                .enumerate()
                .map(|(k, &i)| m.x[k].get(i).map_or(0.0, |&v| ival::mid(v)))
                .collect();
            ival::mid(eval.at_point(&x))
        })
        .collect()
}
