//! Sign proofs for the unicycle systems, the Dubins car and Air3D (proofs-notes/sign.md,
//! "Unicycle systems and games").
//!
//! Both are planar unicycles (constant speed v, turn rate as input) seen from a fixed frame:
//! - Dubins: the position is q + Disp(t), Disp the car's displacement with heading
//!   th0 + int_0^s u.
//! - Air3D: the relative position r = R(-psi_e)(p_p - p_e) has the norm of p_p - p_e, which
//!   in the evader's frame at time 0 is q + P(t) - E(t): P the pursuer's displacement
//!   (heading th0 + int d), E the evader's (heading int u), q = (x0, y0).
//!
//! The target {||(x, y)|| < r} is rotation invariant, so every proof is about the set of
//! points q + sum_i sigma_i Disp_i(t) in the fixed frame. A displacement's support in the
//! direction of angle a is `int_0^t v cos(psi(s) - a) ds`, bounded for a hinted rate (a
//! piecewise-constant sequence of actions) by the rotated exact trajectory, and for a rate
//! that is any measurable function with values in its box [lo, hi] by
//! `int_0^t v max_{psi in H + [lo s, hi s]} cos(psi - a) ds` (an upper Riemann sum, tabulated
//! once per certificate over angle bins: [`Fan`]).
//! - **inside** at step k (k dt < T): for every one of [`CONE_DIRS`] directions d_j at angles
//!   2 pi j / J the support of the set is < r cos(pi / J); every unit vector e is within
//!   pi / J of some d_j, so e = a d_j + b d_(j+1) with a, b >= 0 and a + b <= 1 / cos(pi / J),
//!   and e . x < r for every e: ||x|| < r, the whole set is in the open target.
//! - **outside** (finite horizon): for every step's slab [t_k, t_(k+1)] one direction d with
//!   inf d . x >= r over the slab's states (Cauchy-Schwarz: ||x|| >= r, not in the open
//!   target), which covers [0, T].

use super::super::ival::{self, Ival};
use super::Unsupported;
use crate::format::problem_model::{HorizonModel, ProblemModel, SystemModel};
use crate::format::problem_v1::Mode;
use crate::verify::exact::enclose;
use crate::verify::interval_model::IntervalModel;
use rayon::prelude::*;

/// Angle bins of the fan tables (and the outside directions).
pub const BINS: usize = 1024;
/// Directions of the inside test: every (BINS / CONE_DIRS)-th bin's angle.
pub const CONE_DIRS: usize = 64;
/// Sub-intervals of one step in the fan tables' Riemann sums.
pub const SUBSTEPS: usize = 4;
/// Most steps a fan table covers (memory 2 (FAN_LEVELS + 1) BINS (K + 1) f64); proofs that need a boxed rate
/// beyond it fail (the piece stays undecided).
pub const FAN_STEPS: usize = 500;
/// Direction offsets (in bins, from the slab's center direction) an outside slab tries.
pub const SLAB_TRIES: [i64; 5] = [0, -8, 8, -24, 24];

/// Parts the frame's heading change is cut into by [`Unicycles::reach_boxes`].
pub const FRAME_SPLITS: usize = 16;

/// The players: the control u and the disturbance d.
pub const CONTROL: usize = 0;
pub const DISTURBANCE: usize = 1;

/// Upper bounds of `sup_{rate in [lo, hi], measurable} (cos a, sin a) . Disp(t)` for a unit
/// starting at heading 0, for every angle a in a bin: at step times (`at`, k = 0..=steps),
/// and over each step's slab [t_k, t_(k+1)] (`over`).
struct Fan {
    steps: usize,
    /// [k * BINS + b]
    at: Vec<f64>,
    over: Vec<f64>,
    /// range maxima: `windows[l]` = (at, at + over) with entry [k * BINS + b] the largest over
    /// the 2^l bins b, b + 1, ... (mod BINS); level 0 is the tables themselves
    windows: Vec<(Vec<f64>, Vec<f64>)>,
}

/// Most levels of a fan's range maxima (windows up to 2^(FAN_LEVELS - 1) bins).
pub const FAN_LEVELS: usize = 6;

/// The range maxima of `base` ((steps + 1) rows of BINS) for windows of 2^l bins,
/// l = 0..levels.
fn windows(base: &[f64], levels: usize) -> Vec<Vec<f64>> {
    let mut out = vec![base.to_vec()];
    for l in 1..levels {
        let prev = &out[l - 1];
        let half = 1usize << (l - 1);
        let next: Vec<f64> = (0..prev.len())
            .map(|i| {
                let (row, b) = (i / BINS * BINS, i % BINS);
                prev[i].max(prev[row + (b + half) % BINS])
            })
            .collect();
        out.push(next);
    }
    out
}

/// The f64 upper end of `x`, or +inf when `x` is empty.
fn sup(x: Ival) -> f64 {
    if x.is_empty() {
        f64::INFINITY
    } else {
        x.sup()
    }
}

/// An angle with its enclosed cos and sin.
type Angle = (f64, Ival, Ival);

/// sup cos over the exact set [a - b', a' - b] (a, a' f64 ends of a heading set, b <= b' the
/// ends of a bin, known by enclosures `blo`, `bhi` and their cos and sin): 1 when the set may
/// hold a multiple of 2 pi, else the larger end value (cos has no other interior maximum),
/// each by cos(x - y) = cos x cos y + sin x sin y over the enclosures.
fn sup_cos_gap(a: Angle, a2: Angle, blo: (Ival, Ival, Ival), bhi: (Ival, Ival, Ival)) -> f64 {
    let (Some(pa), Some(pa2)) = (ival::point(a.0), ival::point(a2.0)) else {
        return 1.0;
    };
    let gap =
        ival::hull(pa - bhi.0, pa2 - blo.0) / (ival::PI * ival::point(2.0).unwrap_or(ival::ENTIRE));
    if gap.is_empty()
        || ival::floor(gap).sup() >= gap.inf()
        || ival::floor(gap).inf() < ival::floor(gap).sup()
    {
        return 1.0;
    }
    let left = a.1.mul_add(bhi.1, a.2 * bhi.2);
    let right = a2.1.mul_add(blo.1, a2.2 * blo.2);
    sup(ival::max(left, right)).min(1.0)
}

impl Fan {
    /// The tables of a unit of speed `v` whose rate is any measurable function with values
    /// in [lo, hi], for `steps` steps of length `dt` (SUBSTEPS sub-intervals each).
    fn build(v: Ival, lo: Ival, hi: Ival, dt: Ival, steps: usize, w: Ival) -> Fan {
        let subs = ival::point_u64(SUBSTEPS as u64).unwrap_or(ival::ONE);
        let delta = dt / subs;
        let dv = delta * v;
        // per sub-interval j: the heading set [lo s, hi s] over s in [j, j + 1] delta, its
        // ends as f64 with their cos and sin
        let trig = |x: f64| {
            let (s, c) = ival::sin_cos(ival::point(x).unwrap_or(ival::ENTIRE));
            (x, c, s)
        };
        let heads: Vec<(Angle, Angle)> = (0..steps * SUBSTEPS)
            .into_par_iter()
            .map(|j| {
                let s = ival::hull(
                    ival::point_u64(j as u64).unwrap_or(ival::ENTIRE) * delta,
                    ival::point_u64(j as u64 + 1).unwrap_or(ival::ENTIRE) * delta,
                );
                (trig((lo * s).inf()), trig((hi * s).sup()))
            })
            .collect();
        let ends: Vec<(Ival, Ival, Ival)> = (0..=BINS)
            .map(|b| {
                let x = ival::point_u64(b as u64).unwrap_or(ival::ENTIRE) * w;
                let (s, c) = ival::sin_cos(x);
                (x, c, s)
            })
            .collect();
        let columns: Vec<(Vec<f64>, Vec<f64>)> = (0..BINS)
            .into_par_iter()
            .map(|b| {
                let mut at = Vec::with_capacity(steps + 1);
                let mut over = Vec::with_capacity(steps);
                let mut acc = ival::ZERO;
                at.push(0.0);
                for k in 0..steps {
                    let mut slab = ival::ZERO;
                    for &(a, a2) in &heads[k * SUBSTEPS..(k + 1) * SUBSTEPS] {
                        let g = sup_cos_gap(a, a2, ends[b], ends[b + 1]);
                        let g = ival::point(g).unwrap_or(ival::ONE);
                        acc = dv.mul_add(g, acc);
                        slab = dv.mul_add(ival::max(g, ival::ZERO), slab);
                    }
                    at.push(sup(acc));
                    over.push(sup(slab));
                }
                (at, over)
            })
            .collect();
        let mut fan = Fan {
            steps,
            at: vec![0.0; (steps + 1) * BINS],
            over: vec![0.0; (steps + 1) * BINS],
            windows: Vec::new(),
        };
        for (b, (at, over)) in columns.into_iter().enumerate() {
            for (k, x) in at.into_iter().enumerate() {
                fan.at[k * BINS + b] = x;
            }
            for (k, x) in over.into_iter().enumerate() {
                fan.over[k * BINS + b] = x;
            }
        }
        // at + over, rounded up (the last row's `over` is 0: no slab starts at step K)
        let reach: Vec<f64> = fan
            .at
            .iter()
            .zip(&fan.over)
            .map(|(&a, &o)| match (ival::point(a), ival::point(o)) {
                (Some(a), Some(o)) => sup(a + o),
                _ => f64::INFINITY,
            })
            .collect();
        fan.windows = windows(&fan.at, FAN_LEVELS)
            .into_iter()
            .zip(windows(&reach, FAN_LEVELS))
            .collect();
        fan
    }

    /// An upper bound of the support at step k (or, with `slab`, at every time of the slab
    /// [t_k, t_(k+1)]) for every angle in `angles` (radians, any interval); `None` beyond the
    /// table.
    fn bound(&self, k: usize, angles: Ival, slab: bool, w: Ival) -> Option<Ival> {
        if k > self.steps || (slab && k >= self.steps) {
            return None;
        }
        let row = k * BINS;
        let (first, len) = bin_range(angles, w);
        // cover the len bins from `first` by windows of the largest level that fits
        let level = (usize::BITS - 1 - len.leading_zeros()) as usize;
        let level = level.min(self.windows.len().checked_sub(1)?);
        let (at, reach) = self.windows.get(level)?;
        let table = if slab { reach } else { at };
        let size = 1usize << level;
        let mut best = f64::NEG_INFINITY;
        let mut start = 0;
        while start + size < len {
            best = best.max(*table.get(row + (first + start) % BINS)?);
            start += size;
        }
        best = best.max(*table.get(row + (first + len - size) % BINS)?);
        ival::point(best)
    }
}

/// The bins that together cover every angle of `angles` (mod 2 pi): floor(a / w) from the
/// lower to the upper end (the first bin and the count), all of them when that spans the
/// circle or cannot be computed.
fn bin_range(angles: Ival, w: Ival) -> (usize, usize) {
    let t = angles / w;
    let end = |x: f64| num_traits::ToPrimitive::to_i64(&x).filter(|v| v.abs() < 1 << 52);
    let range = (!t.is_empty())
        .then(|| (end(ival::floor(t).inf()), end(ival::floor(t).sup())))
        .and_then(|(a, b)| Some((a?, b?)))
        .filter(|(a, b)| b - a + 1 < BINS as i64);
    match range {
        Some((a, b)) => (
            usize::try_from(a.rem_euclid(BINS as i64)).unwrap_or(0),
            usize::try_from(b - a + 1).unwrap_or(BINS),
        ),
        None => (0, BINS),
    }
}

/// The bins of [`bin_range`], in order.
fn bins_of(angles: Ival, w: Ival) -> impl Iterator<Item = usize> {
    let (first, len) = bin_range(angles, w);
    (0..len).map(move |i| (first + i) % BINS)
}

/// One unicycle of the relative position.
struct Unit {
    speed: Ival,
    /// the position is q + Disp (true) or q - Disp
    plus: bool,
    /// the initial heading is the state's heading (else 0: the evader's own frame)
    from_state: bool,
    /// whose input turns it: [`CONTROL`] or [`DISTURBANCE`]
    player: usize,
    /// per action of its player: the turn rate, the displacement of one step from heading
    /// 0, and a box holding the displacement of every part [0, tau] of a step
    rates: Vec<Ival>,
    /// the ends of its rate box (a boxed rate's heading change over [0, t] is in
    /// [lo t, hi t])
    rate_box: (Ival, Ival),
    step: Vec<[Ival; 2]>,
    part: Vec<[Ival; 2]>,
    /// the tables of its rate as a bounded input (`None` where no proof needs them)
    fan: Option<Fan>,
    /// the heading offsets of hinted sequences on their lattice (`None`: evaluated per step)
    lattice: Option<Lattice>,
}

/// Most entries of a heading lattice's table.
pub const LATTICE_ENTRIES: u64 = 1 << 17;

/// Heading offsets on a lattice: with the rates r_a = p_a / q (p_a integers), every offset
/// dt sum_j r_(a_j) is m dt / q for the integer m = sum_j p_(a_j), |m| <= `half`; `table` holds
/// the enclosed (cos, sin) of m dt / q for m = -half..=half.
struct Lattice {
    steps: Vec<i64>,
    half: i64,
    table: Vec<(Ival, Ival)>,
}

impl Lattice {
    /// The lattice of `rates` for sequences of at most `len` steps of length `dt`, when its
    /// table has at most [`LATTICE_ENTRIES`] entries.
    fn new(
        rates: &[num_rational::BigRational],
        dt: &num_rational::BigRational,
        len: usize,
    ) -> Option<Lattice> {
        use num_integer::Integer;
        use num_traits::ToPrimitive;
        let q = rates
            .iter()
            .fold(num_bigint::BigInt::from(1), |l, r| l.lcm(r.denom()));
        let steps: Vec<i64> = rates
            .iter()
            .map(|r| {
                (r * num_rational::BigRational::from_integer(q.clone()))
                    .to_integer()
                    .to_i64()
            })
            .collect::<Option<_>>()?;
        let widest = steps.iter().map(|p| p.unsigned_abs()).max()?;
        let half = widest.checked_mul(u64::try_from(len).ok()?)?;
        if half.checked_mul(2)?.checked_add(1)? > LATTICE_ENTRIES {
            return None;
        }
        let base = dt / num_rational::BigRational::from_integer(q);
        let half = i64::try_from(half).ok()?;
        let table = (-half..=half)
            .into_par_iter()
            .map(|m| {
                let c = enclose(&(&base * num_rational::BigRational::from_integer(m.into())));
                let (s, c) = ival::sin_cos(c);
                (c, s)
            })
            .collect();
        Some(Lattice { steps, half, table })
    }
}

/// The displacement of one step of length dt at unit heading rate `a` from heading 0, and a
/// box holding that of every tau in [0, dt] (mean value: int_0^tau g in tau conv g[0, tau]).
fn step_displacement(v: Ival, a: Ival, dt: Ival) -> ([Ival; 2], [Ival; 2]) {
    let taus = ival::hull(ival::ZERO, dt);
    let (s, c) = ival::sin_cos(a * taus);
    let part = [v * taus * c, v * taus * s];
    let full = if a.contains(0.0) {
        let (s, c) = ival::sin_cos(a * taus);
        [v * dt * c, v * dt * s]
    } else {
        let (s, c) = ival::sin_cos(a * dt);
        [v * s / a, v * (ival::ONE - c) / a]
    };
    (full, part)
}

/// A hinted unit's state at step k: its heading offset c_k = dt sum_(j<k) a_j (with cos and
/// sin) and its displacement from heading 0.
#[derive(Clone, Copy)]
struct Track {
    c: Ival,
    /// the offset's lattice index (with [`Lattice`]; `None` once off it)
    m: Option<i64>,
    cos: Ival,
    sin: Ival,
    p: [Ival; 2],
}

impl Track {
    const START: Track = Track {
        c: ival::ZERO,
        m: Some(0),
        cos: ival::ONE,
        sin: ival::ZERO,
        p: [ival::ZERO, ival::ZERO],
    };

    /// R(c) v for a vector v.
    fn rotate(&self, v: [Ival; 2]) -> [Ival; 2] {
        [
            self.cos * v[0] - self.sin * v[1],
            self.sin * v[0] + self.cos * v[1],
        ]
    }

    fn advance(&self, u: &Unit, a: usize, dt: Ival) -> Track {
        let d = self.rotate(u.step[a]);
        let c = u.rates[a].mul_add(dt, self.c);
        let on_lattice = u.lattice.as_ref().and_then(|l| {
            let m = self.m?.checked_add(*l.steps.get(a)?)?;
            let i = usize::try_from(m.checked_add(l.half)?).ok()?;
            Some((Some(m), *l.table.get(i)?))
        });
        let (m, (cos, sin)) = on_lattice.unwrap_or_else(|| {
            let (sin, cos) = ival::sin_cos(c);
            (None, (cos, sin))
        });
        Track {
            c,
            m,
            cos,
            sin,
            p: [self.p[0] + d[0], self.p[1] + d[1]],
        }
    }
}

/// A piece in the proofs' terms: its position box, its heading interval H = h + eta.
pub struct Piece {
    q: [Ival; 2],
    hw: [Ival; 2],
    heading: Ival,
    h_cos: Ival,
    h_sin: Ival,
    eta_cos: Ival,
    eta_sin: Ival,
}

impl Piece {
    /// The piece with center `c` (x, y, heading) and half widths `hw`.
    pub fn new(c: &[Ival], hw: &[Ival]) -> Piece {
        let eta = ival::hull(ival::ZERO - hw[2], hw[2]);
        let (h_sin, h_cos) = ival::sin_cos(c[2]);
        let (eta_sin, eta_cos) = ival::sin_cos(eta);
        Piece {
            q: [c[0], c[1]],
            hw: [hw[0], hw[1]],
            heading: c[2] + eta,
            h_cos,
            h_sin,
            eta_cos,
            eta_sin,
        }
    }

    /// sup of d . (q - 0) over the position box, for d = (d0, d1).
    fn position_support(&self, d: [Ival; 2]) -> Ival {
        d[0].mul_add(self.q[0], d[1] * self.q[1])
            + ival::abs(d[0]) * self.hw[0]
            + ival::abs(d[1]) * self.hw[1]
    }
}

/// Everything the unicycle proofs need, built once per certificate.
pub struct Unicycles {
    units: Vec<Unit>,
    /// (cos, sin) of every bin's lower angle b w
    dirs: Vec<[Ival; 2]>,
    w: Ival,
    /// r cos(pi / CONE_DIRS)
    cone_radius: Ival,
    radius: Ival,
    dt: Ival,
    /// K for a finite horizon (0: infinite)
    steps: usize,
    /// the longest inside witness (K - 1, or the infinite horizon's cap)
    max_steps: usize,
    /// actions of each player (an absent player has one null action)
    actions: [usize; 2],
    /// the player whose witness an inside and an outside proof carry
    hinted: [usize; 2],
}

/// Why a problem is out of this module's scope, if it is (cheap: nothing is built).
pub fn scope(p: &ProblemModel) -> Result<(), Unsupported> {
    let clamped_position = p.axes.iter().take(2).all(|a| !a.periodic());
    if p.cost.coords != [0, 1] || !clamped_position || p.dim != 3 {
        return Err(Unsupported::Nonlinear);
    }
    Ok(())
}

/// The players hinted by inside and by outside proofs: the one that wants to reach the
/// target (reach: the control, avoid: the disturbance) and the one that wants to avoid it.
pub fn hinted_players(mode: Mode) -> [usize; 2] {
    match mode {
        Mode::Reach => [CONTROL, DISTURBANCE],
        Mode::Avoid => [DISTURBANCE, CONTROL],
    }
}

impl Unicycles {
    /// The proofs' data for `p`, or why it is out of scope.
    pub fn new(
        p: &ProblemModel,
        m: &IntervalModel,
        max_steps: usize,
    ) -> Result<Unicycles, Unsupported> {
        scope(p)?;
        let steps = match p.horizon {
            HorizonModel::Finite { steps, .. } => usize::try_from(steps).unwrap_or(usize::MAX),
            HorizonModel::Infinite => 0,
        };
        let dt = m.dt;
        let rates = |set: &[Vec<Ival>]| -> Vec<Ival> {
            set.iter()
                .map(|a| a.first().copied().unwrap_or(ival::ZERO))
                .collect()
        };
        let boxed = |lo: &[num_rational::BigRational], hi: &[num_rational::BigRational]| {
            (
                lo.first().map_or(ival::ZERO, enclose),
                hi.first().map_or(ival::ZERO, enclose),
            )
        };
        // (speed, plus, from_state, player)
        let spec: Vec<(Ival, bool, bool, usize)> = match &p.system {
            SystemModel::Dubins3d { speed } => vec![(enclose(speed), true, true, CONTROL)],
            SystemModel::Air3d {
                evader_speed,
                pursuer_speed,
            } => vec![
                (enclose(pursuer_speed), true, true, DISTURBANCE),
                (enclose(evader_speed), false, false, CONTROL),
            ],
            SystemModel::Linear { .. } => return Err(Unsupported::Nonlinear),
        };
        let hinted = hinted_players(p.mode);
        let w = ival::PI * ival::point(2.0).unwrap_or(ival::ENTIRE)
            / ival::point_u64(BINS as u64).unwrap_or(ival::ONE);
        let fan_steps = if steps > 0 { steps } else { max_steps }.min(FAN_STEPS);
        let units = spec
            .into_iter()
            .map(|(speed, plus, from_state, player)| {
                let (set, (lo, hi), exact) = if player == CONTROL {
                    (rates(&m.actions), boxed(&p.u_lo, &p.u_hi), &p.actions)
                } else {
                    (
                        rates(&m.disturbances),
                        boxed(&p.d_lo, &p.d_hi),
                        &p.disturbances,
                    )
                };
                let exact: Vec<num_rational::BigRational> =
                    exact.iter().filter_map(|a| a.first().cloned()).collect();
                let lattice = (exact.len() == set.len())
                    .then(|| Lattice::new(&exact, &p.dt, steps.max(max_steps)))
                    .flatten();
                let (step, part) = set.iter().map(|&a| step_displacement(speed, a, dt)).unzip();
                // a boxed rate: in inside proofs when this unit is not the reaching player's,
                // in outside proofs (finite horizon) when it is not the avoiding player's
                let needs_fan = player != hinted[0] || (steps > 0 && player != hinted[1]);
                Unit {
                    speed,
                    plus,
                    from_state,
                    player,
                    rates: set,
                    rate_box: (lo, hi),
                    step,
                    part,
                    fan: needs_fan.then(|| Fan::build(speed, lo, hi, dt, fan_steps, w)),
                    lattice,
                }
            })
            .collect();
        let dirs = (0..BINS)
            .map(|b| {
                let a = ival::point_u64(b as u64).unwrap_or(ival::ENTIRE) * w;
                let (s, c) = ival::sin_cos(a);
                [c, s]
            })
            .collect();
        let cone = ival::PI / ival::point_u64(CONE_DIRS as u64).unwrap_or(ival::ONE);
        Ok(Unicycles {
            units,
            dirs,
            w,
            cone_radius: m.radius * ival::cos(cone),
            radius: m.radius,
            dt,
            steps,
            max_steps,
            actions: [
                m.actions.len(),
                if p.is_game() { m.disturbances.len() } else { 1 },
            ],
            hinted,
        })
    }

    /// The player an inside (0) or outside (1) witness belongs to, and its action count.
    pub fn witness_player(&self, outside: bool) -> (usize, usize) {
        let p = self.hinted[usize::from(outside)];
        (p, self.actions[p])
    }

    /// K (0 for an infinite horizon) and the longest inside witness.
    pub fn limits(&self) -> (usize, usize) {
        (self.steps, self.max_steps)
    }

    /// Every hinted unit's track after `seq` (indices into `player`'s actions); `None` when
    /// an index is out of range.
    fn tracks_after(
        &self,
        player: usize,
        seq: impl Iterator<Item = usize>,
    ) -> Option<(Vec<Track>, usize)> {
        let mut tracks = vec![Track::START; self.units.len()];
        let mut k = 0usize;
        for a in seq {
            if a >= self.actions[player] {
                return None;
            }
            self.advance(&mut tracks, player, a);
            k += 1;
        }
        Some((tracks, k))
    }

    fn advance(&self, tracks: &mut [Track], player: usize, a: usize) {
        for (t, u) in tracks.iter_mut().zip(&self.units) {
            if u.player == player {
                *t = t.advance(u, a, self.dt);
            }
        }
    }

    /// An upper bound of the support of sigma Disp_i in the direction of bin `b` at step k
    /// (or over its slab, where a hinted unit takes `action` on it).
    fn unit_support(
        &self,
        u: &Unit,
        pc: &Piece,
        b: usize,
        k: usize,
        hinted: Option<(&Track, usize)>,
        slab: bool,
    ) -> Option<Ival> {
        // the support of -Disp in direction d is that of Disp in direction -d
        let b = if u.plus { b } else { (b + BINS / 2) % BINS };
        let d = *self.dirs.get(b)?;
        match hinted {
            Some((t, a)) => {
                // d . R(h + eta) V = cos eta (e . V) + sin eta (e x V), e = R(-h) d
                let (e, (ec, es)) = if u.from_state {
                    (
                        [
                            d[0].mul_add(pc.h_cos, d[1] * pc.h_sin),
                            d[1].mul_add(pc.h_cos, ival::ZERO - d[0] * pc.h_sin),
                        ],
                        (pc.eta_cos, pc.eta_sin),
                    )
                } else {
                    (d, (ival::ONE, ival::ZERO))
                };
                let mut v = t.p;
                if slab {
                    let part = t.rotate(*u.part.get(a)?);
                    v = [v[0] + part[0], v[1] + part[1]];
                }
                let dot = e[0].mul_add(v[0], e[1] * v[1]);
                let cross = e[1].mul_add(v[0], ival::ZERO - e[0] * v[1]);
                Some(ec.mul_add(dot, es * cross))
            }
            None => {
                let a = ival::point_u64(b as u64)? * self.w;
                let angles = if u.from_state { a - pc.heading } else { a };
                u.fan.as_ref()?.bound(k, angles, slab, self.w)
            }
        }
    }

    /// Inside at step k: for every cone direction the support of the piece's set is
    /// < r cos(pi / J) (`tracks`: the hinted player's units after k steps). The directions
    /// are tried from `first` on (the order changes the work, not the answer); `Err(j)`: the
    /// first direction that fails.
    fn inside_at(
        &self,
        pc: &Piece,
        player: usize,
        tracks: &[Track],
        k: usize,
        first: usize,
    ) -> Result<(), usize> {
        if k > self.max_steps {
            return Err(first);
        }
        for i in 0..CONE_DIRS {
            let j = (first + i) % CONE_DIRS;
            if !self.cone_holds(pc, player, tracks, k, j) {
                return Err(j);
            }
        }
        Ok(())
    }

    /// One cone direction of [`Unicycles::inside_at`].
    fn cone_holds(&self, pc: &Piece, player: usize, tracks: &[Track], k: usize, j: usize) -> bool {
        self.support_at(pc, player, tracks, k, j * (BINS / CONE_DIRS))
            .is_some_and(|total| ival::certainly_lt(total, self.cone_radius))
    }

    /// An upper bound (its `sup`) of the support of the piece's set S(t_k) in the fixed
    /// frame in the direction of bin `b` (`tracks`: the hinted player's units after k steps,
    /// the other player any measurable input); `None` beyond the fan tables.
    fn support_at(
        &self,
        pc: &Piece,
        player: usize,
        tracks: &[Track],
        k: usize,
        b: usize,
    ) -> Option<Ival> {
        let d = *self.dirs.get(b)?;
        let mut total = pc.position_support(d);
        for (u, t) in self.units.iter().zip(tracks) {
            let hinted = (u.player == player).then_some((t, 0));
            total += self.unit_support(u, pc, b, k, hinted, false)?;
        }
        Some(total)
    }

    /// Boxes (x, y, heading; the heading unwrapped) that together hold every state the piece
    /// can be in at step k = |seq| >= 1 when the reaching player plays `seq` and the other
    /// any measurable input (proofs-notes/sign.md, "Covered pieces"). In the fixed frame the
    /// position p lies between the supports of S(t_k) in the four axis directions. The
    /// state's frame is the fixed frame turned by phi, the heading change of the units not
    /// seen from the state (Air3D's evader: r = R(-psi_e) (p_p - p_e)): the hinted sum, or
    /// [lo t_k, hi t_k] for a boxed rate, cut into [`FRAME_SPLITS`] equal parts, one box each:
    /// position R(-phi) p, heading the piece's plus the offsets of the units seen from the
    /// state minus phi. `None` when a step or an action is out of range.
    pub fn reach_boxes(
        &self,
        pc: &Piece,
        seq: impl Iterator<Item = usize>,
    ) -> Option<Vec<[Ival; 3]>> {
        let player = self.hinted[0];
        let (tracks, k) = self.tracks_after(player, seq)?;
        if k == 0 || k > self.max_steps {
            return None;
        }
        self.boxes_after(pc, player, &tracks, k)
    }

    /// The boxes of [`Unicycles::reach_boxes`] at step k >= 1, `player`'s units at `tracks`.
    fn boxes_after(
        &self,
        pc: &Piece,
        player: usize,
        tracks: &[Track],
        k: usize,
    ) -> Option<Vec<[Ival; 3]>> {
        let quarter = BINS / 4;
        let mut sup = [ival::ZERO; 4];
        for (i, s) in sup.iter_mut().enumerate() {
            *s = self.support_at(pc, player, tracks, k, i * quarter)?;
        }
        // x in [-sup(-x), sup x], y in [-sup(-y), sup y]
        let x = ival::hull(ival::ZERO - sup[2], sup[0]);
        let y = ival::hull(ival::ZERO - sup[3], sup[1]);
        let t = ival::point_u64(u64::try_from(k).ok()?)? * self.dt;
        let (mut frame, mut heading, mut boxed_frame) = (ival::ZERO, pc.heading, false);
        for (u, tr) in self.units.iter().zip(tracks) {
            let offset = if u.player == player {
                tr.c
            } else {
                ival::hull(u.rate_box.0 * t, u.rate_box.1 * t)
            };
            if u.from_state {
                heading += offset;
            } else {
                frame += offset;
                boxed_frame |= u.player != player;
            }
        }
        let splits = if boxed_frame { FRAME_SPLITS as u64 } else { 1 };
        let width =
            (ival::point(frame.sup())? - ival::point(frame.inf())?) / ival::point_u64(splits)?;
        let at = |j: u64| {
            ival::point_u64(j)
                .unwrap_or(ival::ENTIRE)
                .mul_add(width, ival::point(frame.inf()).unwrap_or(ival::ENTIRE))
        };
        let boxes = (0..splits)
            .map(|i| {
                // the parts' hulls hold inf + j (sup - inf) / splits for j = i, i + 1: together
                // they cover the frame's interval
                let phi = if splits == 1 {
                    frame
                } else {
                    ival::hull(at(i), at(i + 1))
                };
                let (s, c) = ival::sin_cos(phi);
                // R(-phi) (x, y)
                [
                    c.mul_add(x, s * y),
                    c.mul_add(y, ival::ZERO - s * x),
                    heading - phi,
                ]
            })
            .collect();
        Some(boxes)
    }

    /// Inside: the reaching player's witness `seq` ends with the whole piece in the open
    /// target, against every measurable input of the other player.
    pub fn inside(&self, pc: &Piece, seq: impl Iterator<Item = usize>) -> bool {
        let player = self.hinted[0];
        match self.tracks_after(player, seq) {
            Some((tracks, k)) => self.inside_at(pc, player, &tracks, k, 0).is_ok(),
            None => false,
        }
    }

    /// The first step of `seq` at which [`Unicycles::inside`] holds for its prefix.
    pub fn first_inside(&self, pc: &Piece, seq: &[usize]) -> Option<usize> {
        let player = self.hinted[0];
        let mut tracks = vec![Track::START; self.units.len()];
        let mut first = 0;
        for k in 0..=seq.len().min(self.max_steps) {
            match self.inside_at(pc, player, &tracks, k, first) {
                Ok(()) => return Some(k),
                Err(j) => first = j,
            }
            let a = *seq.get(k)?;
            if a >= self.actions[player] {
                return None;
            }
            self.advance(&mut tracks, player, a);
        }
        None
    }

    /// The bin of the direction from the target's center toward an estimate of the set at
    /// step k: the hinted units rotated by the piece's heading, a boxed unit's straight run.
    fn center_bin(&self, pc: &Piece, player: usize, tracks: &[Track], k: usize) -> usize {
        let t = ival::point_u64(k as u64).unwrap_or(ival::ZERO) * self.dt;
        let mut x = pc.q;
        for (u, tr) in self.units.iter().zip(tracks) {
            let (hc, hs) = if u.from_state {
                (pc.h_cos, pc.h_sin)
            } else {
                (ival::ONE, ival::ZERO)
            };
            let v = if u.player == player {
                [hc * tr.p[0] - hs * tr.p[1], hs * tr.p[0] + hc * tr.p[1]]
            } else {
                [u.speed * t * hc, u.speed * t * hs]
            };
            for i in 0..2 {
                x[i] = if u.plus { x[i] + v[i] } else { x[i] - v[i] };
            }
        }
        let angle = ival::atan2(x[1], x[0]);
        bins_of(ival::point(angle.inf()).unwrap_or(ival::ZERO), self.w)
            .next()
            .unwrap_or(0)
    }

    /// A lower bound of d . x over the slab of step k for every state of the piece, with d
    /// the direction of bin `b`.
    fn slab_lower(
        &self,
        pc: &Piece,
        player: usize,
        tracks: &[Track],
        k: usize,
        a: usize,
        b: usize,
    ) -> Option<Ival> {
        let opposite = (b + BINS / 2) % BINS;
        let dn = *self.dirs.get(opposite)?;
        // inf d . q = -sup (-d) . q
        let mut low = ival::ZERO - pc.position_support(dn);
        for (u, t) in self.units.iter().zip(tracks) {
            let hinted = (u.player == player).then_some((t, a));
            // inf (sigma d) . Disp = -sup (-sigma d) . Disp: with plus, the support toward -d
            low -= self.unit_support(u, pc, opposite, k, hinted, true)?;
        }
        Some(low)
    }

    /// Outside: the avoiding player's witness `seq` (K steps) keeps every state of the piece
    /// out of the open target on all of [0, T], against every measurable input of the other.
    pub fn outside(&self, pc: &Piece, seq: &[usize]) -> bool {
        seq.len() == self.steps && self.keeps_out(pc, seq).is_some()
    }

    /// The avoiding player's `seq` (1 <= |seq| <= K) keeps every state of the piece out of
    /// the open target on [0, |seq| dt] against every measurable input of the other player
    /// (one direction per slab, as [`Unicycles::outside`]); its units' tracks after `seq`.
    fn keeps_out(&self, pc: &Piece, seq: &[usize]) -> Option<Vec<Track>> {
        let player = self.hinted[1];
        if self.steps == 0 || seq.is_empty() || seq.len() > self.steps {
            return None;
        }
        let mut tracks = vec![Track::START; self.units.len()];
        let mut last: Option<usize> = None;
        for (k, &a) in seq.iter().enumerate() {
            if a >= self.actions[player] {
                return None;
            }
            let works = |b: usize| {
                self.slab_lower(pc, player, &tracks, k, a, b)
                    .is_some_and(|low| ival::certainly_le(self.radius, low))
            };
            // the previous slab's direction first, then around the center's direction
            let found = last.filter(|&b| works(b)).or_else(|| {
                let b0 = self.center_bin(pc, player, &tracks, k) as i64;
                SLAB_TRIES
                    .iter()
                    .map(|off| usize::try_from((b0 + off).rem_euclid(BINS as i64)).unwrap_or(0))
                    .find(|&b| works(b))
            });
            last = Some(found?);
            self.advance(&mut tracks, player, a);
        }
        Some(tracks)
    }

    /// The boxes of [`Unicycles::reach_boxes`] for the avoiding player's prefix `seq`, when
    /// it keeps the piece out of the open target on [0, |seq| dt]
    /// ([`Unicycles::keeps_out`]); `None` when it does not.
    pub fn escape_boxes(&self, pc: &Piece, seq: &[usize]) -> Option<Vec<[Ival; 3]>> {
        let tracks = self.keeps_out(pc, seq)?;
        self.boxes_after(pc, self.hinted[1], &tracks, seq.len())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::float_arithmetic)]
mod tests {
    use super::*;

    #[test]
    fn bins_cover_their_angles() {
        let w = ival::PI * ival::point(2.0).unwrap() / ival::point_u64(BINS as u64).unwrap();
        let one: Vec<usize> = bins_of(ival::point(0.001).unwrap(), w).collect();
        assert_eq!(one, vec![0]);
        let wrap: Vec<usize> = bins_of(ival::from_bounds(-0.001, 0.001).unwrap(), w).collect();
        assert_eq!(wrap, vec![BINS - 1, 0]);
        assert_eq!(
            bins_of(ival::from_bounds(-10.0, 10.0).unwrap(), w).count(),
            BINS
        );
        assert_eq!(bins_of(ival::ENTIRE, w).count(), BINS);
    }

    #[test]
    fn a_fan_bounds_sampled_trajectories() {
        let w = ival::PI * ival::point(2.0).unwrap() / ival::point_u64(BINS as u64).unwrap();
        let one = ival::ONE;
        let dt = ival::point(0.05).unwrap();
        let fan = Fan::build(one, ival::ZERO - one, one, dt, 20, w);
        // constant rates 1, 0, -1 and a switching rate, unit speed, 20 steps of 0.05
        for rate in [[1.0, 1.0], [0.0, 0.0], [-1.0, -1.0], [1.0, -1.0]] {
            let (mut x, mut y, mut th) = (0.0f64, 0.0f64, 0.0f64);
            let h = 0.05 / 200.0;
            for k in 0..20 {
                for i in 0..200 {
                    let r = if i < 100 { rate[0] } else { rate[1] };
                    x += h * th.cos();
                    y += h * th.sin();
                    th += h * r;
                }
                for b in (0..BINS).step_by(37) {
                    let a = (b as f64 + 0.5) * 2.0 * std::f64::consts::PI / BINS as f64;
                    let s = x * a.cos() + y * a.sin();
                    let bound = fan.bound(k + 1, ival::point(a).unwrap(), false, w).unwrap();
                    assert!(
                        s <= bound.sup() + 1e-6,
                        "k {k} bin {b}: {s} > {}",
                        bound.sup()
                    );
                }
            }
        }
    }
}
