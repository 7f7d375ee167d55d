//! UNTRUSTED: witness candidates for the unicycle systems (Dubins car, Air3D), guided by the
//! grid's value. Each candidate is tested by the checker's own obligations
//! (`Unicycles::first_inside`, `Unicycles::outside`), so a wrong guess costs time only; an
//! f64 pre-screen of the piece's center ([`Guide::plausible`]) drops the candidates that
//! cannot hold before that (interval) test.
//!
//! The reaching player (reach: the control, avoid: the disturbance) lowers the value, the
//! avoiding player raises it. A greedy sequence follows the piece's center through the
//! scheme's Euler step: at each step the hinted player takes the action whose worst case over
//! the other player's actions is best, and the state moves on with the other's best reply.

use crate::format::problem_model::{ProblemModel, SystemModel};
use crate::solve::dynamics::{Air3d, Dubins3d, Dynamics};
use crate::verify::interval_model::IntervalModel;
use crate::verify::ival;
use crate::verify::sign::{Unicycles, CONTROL};
use num_traits::ToPrimitive;

/// The f64 data of a greedy search.
pub struct Guide {
    f: Box<dyn Dynamics>,
    dt: f64,
    /// the rates of each player's actions (an absent player: one null action)
    rates: [Vec<f64>; 2],
    lo: Vec<f64>,
    h: Vec<f64>,
    nodes: Vec<usize>,
    strides: Vec<usize>,
    periodic: Vec<bool>,
    values: Vec<f64>,
    /// the target's radius (center 0 in (x, y))
    radius: f64,
}

impl Guide {
    /// The guide of a unicycle problem by the value at every node (`None` for other systems).
    pub fn new(p: &ProblemModel, m: &IntervalModel, values: &[f64]) -> Option<Guide> {
        let f64_of = |q: &num_rational::BigRational| q.to_f64().unwrap_or(0.0);
        let f: Box<dyn Dynamics> = match &p.system {
            SystemModel::Dubins3d { speed } => Box::new(Dubins3d {
                speed: f64_of(speed),
            }),
            SystemModel::Air3d {
                evader_speed,
                pursuer_speed,
            } => Box::new(Air3d {
                evader_speed: f64_of(evader_speed),
                pursuer_speed: f64_of(pursuer_speed),
            }),
            SystemModel::Linear { .. } => return None,
        };
        let rates = |set: &[Vec<num_rational::BigRational>]| -> Vec<f64> {
            set.iter().map(|a| a.first().map_or(0.0, f64_of)).collect()
        };
        let d = if p.is_game() {
            rates(&p.disturbances)
        } else {
            vec![0.0]
        };
        Some(Guide {
            f,
            dt: f64_of(&p.dt),
            rates: [rates(&p.actions), d],
            lo: m.lo.iter().map(|&x| ival::mid(x)).collect(),
            h: m.h.iter().map(|&x| ival::mid(x)).collect(),
            nodes: m.shape.clone(),
            strides: m.strides.clone(),
            periodic: m.periodic.clone(),
            values: values.to_vec(),
            radius: f64_of(&p.cost.radius),
        })
    }

    /// The trilinear interpolant at `y` (clamped axes clamped, periodic ones wrapped).
    pub fn value_at(&self, y: &[f64; 3]) -> f64 {
        let mut base = [0usize; 3];
        let mut next = [0usize; 3];
        let mut t = [0.0f64; 3];
        for k in 0..3 {
            let n = self.nodes[k];
            let s = (y[k] - self.lo[k]) / self.h[k];
            let (c, frac, c1) = if self.periodic[k] {
                let s = s.rem_euclid(n as f64);
                let c = (s.floor() as usize).min(n - 1);
                (c, s - c as f64, (c + 1) % n)
            } else {
                let s = s.clamp(0.0, (n - 1) as f64);
                let c = (s.floor() as usize).min(n.saturating_sub(2));
                (c, s - c as f64, c + 1)
            };
            base[k] = c * self.strides[k];
            next[k] = c1 * self.strides[k];
            t[k] = frac;
        }
        let mut acc = 0.0;
        for corner in 0..8 {
            let mut w = 1.0;
            let mut idx = 0;
            for k in 0..3 {
                if corner >> k & 1 == 1 {
                    w *= t[k];
                    idx += next[k];
                } else {
                    w *= 1.0 - t[k];
                    idx += base[k];
                }
            }
            if w != 0.0 {
                acc += w * self.values.get(idx).copied().unwrap_or(0.0);
            }
        }
        acc
    }

    /// One classical Runge-Kutta step of length dt under constant rates (u, d): the flow to
    /// about dt^5 per step (the scheme's Euler step drifts by O(dt) over a horizon).
    fn rk4(&self, x: &[f64; 3], u: f64, d: f64) -> [f64; 3] {
        let f = |y: &[f64; 3]| {
            let mut o = [0.0; 3];
            self.f.f(y, &[u, d], &mut o);
            o
        };
        let at = |k: &[f64; 3], s: f64| -> [f64; 3] { std::array::from_fn(|i| x[i] + s * k[i]) };
        let k1 = f(x);
        let k2 = f(&at(&k1, self.dt / 2.0));
        let k3 = f(&at(&k2, self.dt / 2.0));
        let k4 = f(&at(&k3, self.dt));
        std::array::from_fn(|i| x[i] + self.dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
    }

    /// A necessary condition for `seq` (of `player`) to prove the piece with center `start`,
    /// tested on the center under each constant action of the other player (valid inputs, so
    /// these trajectories lie in the set the checker bounds): inside, some step time at which
    /// every such trajectory is in the target; outside, every one out of it at every step
    /// time. In f64 with a margin of 1e-3 r: a wrong answer can only drop a candidate, and the
    /// checker tests those kept.
    pub fn plausible(&self, start: &[f64; 3], player: usize, seq: &[usize], outside: bool) -> bool {
        let r = self.radius;
        let mut states = self.starts(start, player);
        let inside_now = |s: &[[f64; 3]], bound: f64| s.iter().all(|x| x[0].hypot(x[1]) < bound);
        let any_in = |s: &[[f64; 3]], bound: f64| s.iter().any(|x| x[0].hypot(x[1]) < bound);
        for k in 0..=seq.len() {
            if outside && any_in(&states, r * (1.0 - 1e-3)) {
                return false;
            }
            if !outside && inside_now(&states, r * (1.0 + 1e-3)) {
                return true;
            }
            let Some(&a) = seq.get(k) else { break };
            if self.advance(&mut states, player, a).is_none() {
                return false;
            }
        }
        outside
    }

    /// One state per constant action of the other player than `player`, all at `start`.
    fn starts(&self, start: &[f64; 3], player: usize) -> Vec<[f64; 3]> {
        vec![*start; self.rates[1 - player].len()]
    }

    /// One RK4 step of every state of [`Guide::starts`] under action `a` of `player` and its
    /// own constant action of the other player (`None`: no action `a`).
    fn advance(&self, states: &mut [[f64; 3]], player: usize, a: usize) -> Option<()> {
        let ra = *self.rates[player].get(a)?;
        for (x, &rb) in states.iter_mut().zip(&self.rates[1 - player]) {
            let (u, d) = if player == CONTROL {
                (ra, rb)
            } else {
                (rb, ra)
            };
            *x = self.rk4(x, u, d);
        }
        Some(())
    }

    /// Where `seq` of `player` takes `start` under each constant action of the other player
    /// (RK4 steps of the flow, so up to rounding points of the set the checker's reach boxes
    /// enclose); `None` when `seq` names an action `player` does not have.
    pub fn ends(&self, start: &[f64; 3], player: usize, seq: &[usize]) -> Option<Vec<[f64; 3]>> {
        let mut states = self.starts(start, player);
        for &a in seq {
            self.advance(&mut states, player, a)?;
        }
        Some(states)
    }

    /// The level-0 cell holding `y` (flat, C order over the cells: `nodes - 1` on a clamped
    /// axis, `nodes` on a periodic one) and `y`'s place in it, in [0, 1] per axis; a heading
    /// is taken modulo 2 pi into [lo, lo + 2 pi), as the checker's look-ups do. `None` off
    /// the grid.
    pub fn locate(&self, y: &[f64; 3]) -> Option<(usize, [f64; 3])> {
        let (mut flat, mut frac) = (0usize, [0.0; 3]);
        for k in 0..3 {
            let n = self.nodes[k];
            let cells = if self.periodic[k] {
                n
            } else {
                n.checked_sub(1)?
            };
            let off = y[k] - self.lo[k];
            let off = if self.periodic[k] {
                off.rem_euclid(std::f64::consts::TAU)
            } else {
                off
            };
            let s = off / self.h[k];
            if !(0.0..=cells as f64).contains(&s) {
                return None;
            }
            let c = (s.floor() as usize).min(cells.checked_sub(1)?);
            frac[k] = s - c as f64;
            flat = flat * cells + c;
        }
        Some((flat, frac))
    }

    fn step(&self, x: &[f64; 3], u: f64, d: f64) -> [f64; 3] {
        let mut out = [0.0; 3];
        self.f.step(x, &[u, d], self.dt, &mut out);
        out
    }

    /// The greedy sequence of `player` (lowering the value when `lower`, else raising it)
    /// from `start`, `steps` long.
    pub fn sequence(
        &self,
        start: &[f64; 3],
        player: usize,
        lower: bool,
        steps: usize,
    ) -> Vec<usize> {
        let other = 1 - player;
        let better = |a: f64, b: f64| if lower { a < b } else { a > b };
        let mut x = *start;
        let mut out = Vec::with_capacity(steps);
        for _ in 0..steps {
            let mut best: Option<(f64, usize, [f64; 3])> = None;
            for (a, &ra) in self.rates[player].iter().enumerate() {
                // the other player's best reply to a
                let mut reply: Option<(f64, [f64; 3])> = None;
                for &rb in &self.rates[other] {
                    let (u, d) = if player == CONTROL {
                        (ra, rb)
                    } else {
                        (rb, ra)
                    };
                    let y = self.step(&x, u, d);
                    let v = self.value_at(&y);
                    if reply.is_none_or(|(w, _)| better(w, v)) {
                        reply = Some((v, y));
                    }
                }
                if let Some((v, y)) = reply {
                    if best.is_none_or(|(w, _, _)| better(v, w)) {
                        best = Some((v, a, y));
                    }
                }
            }
            let Some((_, a, y)) = best else { break };
            out.push(a);
            x = y;
        }
        out
    }

    /// The number of actions of `player`.
    pub fn actions(&self, player: usize) -> usize {
        self.rates[player].len()
    }

    /// Open-loop candidates of `player`, `steps` long: each constant action, going straight
    /// (a rate-0 action, else the lowest and highest rates alternating), and a hard turn of
    /// 2^i steps each way before going straight.
    pub fn candidates(&self, player: usize, steps: usize) -> Vec<Vec<usize>> {
        let rates = &self.rates[player];
        let by = |f: fn(f64, f64) -> bool| {
            (0..rates.len()).fold(0, |best, a| if f(rates[a], rates[best]) { a } else { best })
        };
        let (low, high) = (by(|a, b| a < b), by(|a, b| a > b));
        let straight: Vec<usize> = match rates.iter().position(|&r| r == 0.0) {
            Some(z) => vec![z; steps],
            None => (0..steps)
                .map(|k| if k % 2 == 0 { low } else { high })
                .collect(),
        };
        let mut out: Vec<Vec<usize>> = (0..rates.len()).map(|a| vec![a; steps]).collect();
        out.push(straight.clone());
        for i in 1..8 {
            let m = (1usize << i).min(steps);
            for turn in [low, high] {
                let mut seq = vec![turn; m];
                seq.extend_from_slice(&straight[..steps - m]);
                out.push(seq);
            }
            if m == steps {
                break;
            }
        }
        out
    }
}

/// The witness of a piece, if one of the candidates proves it: the inside witness (cut at its
/// first proving step) or the outside one.
pub fn find(
    uni: &Unicycles,
    guide: &Guide,
    piece: &crate::verify::sign::UnicyclePiece,
    center: &[f64; 3],
    outside: bool,
) -> Option<Vec<usize>> {
    let (player, _) = uni.witness_player(outside);
    let (steps, max_steps) = uni.limits();
    if outside {
        if steps == 0 {
            return None;
        }
        let greedy = guide.sequence(center, player, false, steps);
        return std::iter::once(greedy)
            .chain(guide.candidates(player, steps))
            .filter(|seq| guide.plausible(center, player, seq, true))
            .find(|seq| uni.outside(piece, seq));
    }
    let len = max_steps.min(MAX_INSIDE_STEPS);
    let greedy = guide.sequence(center, player, true, len);
    std::iter::once(greedy)
        .chain(guide.candidates(player, len))
        .filter(|seq| guide.plausible(center, player, seq, false))
        .find_map(|seq| {
            let k = uni.first_inside(piece, &seq)?;
            Some(seq[..k].to_vec())
        })
}

/// Longest inside witness tried.
pub const MAX_INSIDE_STEPS: usize = 600;

#[cfg(test)]
mod tests {
    use super::*;

    /// A Dubins guide with turn rates {-1, 0, 1}, dt 0.1, target radius 0.5 (no value grid:
    /// the pre-screen does not read it).
    fn dubins() -> Guide {
        Guide {
            f: Box::new(Dubins3d { speed: 1.0 }),
            dt: 0.1,
            rates: [vec![-1.0, 0.0, 1.0], vec![0.0]],
            lo: vec![0.0; 3],
            h: vec![1.0; 3],
            nodes: vec![2; 3],
            strides: vec![4, 2, 1],
            periodic: vec![false, false, true],
            values: Vec::new(),
            radius: 0.5,
        }
    }

    #[test]
    fn locate_finds_the_cell_and_wraps_only_the_heading() {
        let g = Guide {
            lo: vec![-1.0, -1.0, 0.0],
            h: vec![0.5, 0.5, std::f64::consts::TAU / 4.0],
            nodes: vec![5, 5, 4],
            ..dubins()
        };
        // cells 4 x 4 x 4 (the periodic heading: 4 nodes, 4 cells)
        let (flat, frac) = g.locate(&[-0.75, 0.5, 0.1]).unwrap();
        assert_eq!(flat, 3 * 4, "x cell 0, y cell 3, heading cell 0");
        assert!((frac[0] - 0.5).abs() < 1e-12 && frac[1].abs() < 1e-12);
        // the last node of a clamped axis is in its last cell
        assert_eq!(g.locate(&[1.0, -1.0, 0.0]).unwrap().0, 3 * 16);
        // a heading a turn below lo is the same heading
        let turned = g
            .locate(&[-0.75, 0.5, 0.1 - std::f64::consts::TAU])
            .unwrap();
        assert_eq!(turned.0, flat);
        assert!((turned.1[2] - frac[2]).abs() < 1e-9);
        // off a clamped axis: no cell
        assert!(g.locate(&[1.01, 0.0, 0.0]).is_none());
        assert!(g.locate(&[0.0, -1.01, 0.0]).is_none());
    }

    #[test]
    fn ends_follow_each_constant_reply() {
        // an Air3D-like game is not needed: with one null reply there is one end
        let g = dubins();
        let ends = g.ends(&[0.0, 0.0, 0.0], CONTROL, &[1, 1]).unwrap();
        assert_eq!(ends.len(), 1);
        assert!((ends[0][0] - 0.2).abs() < 1e-12 && ends[0][1].abs() < 1e-12);
        // the disturbance's view: one end per control action
        assert_eq!(g.ends(&[0.0; 3], 1, &[0]).unwrap().len(), 3);
        assert!(g.ends(&[0.0; 3], CONTROL, &[3]).is_none());
    }

    #[test]
    fn the_pre_screen_keeps_what_can_prove_and_drops_what_cannot() {
        let g = dubins();
        let straight = vec![1usize; 30];
        let toward = [2.0, 0.0, std::f64::consts::PI];
        let away = [2.0, 0.0, 0.0];
        // heading at the target: it enters after about 1.5 s (inside kept, outside dropped)
        assert!(g.plausible(&toward, CONTROL, &straight, false));
        assert!(!g.plausible(&toward, CONTROL, &straight, true));
        // heading away: it never enters (inside dropped, outside kept)
        assert!(!g.plausible(&away, CONTROL, &straight, false));
        assert!(g.plausible(&away, CONTROL, &straight, true));
        // too short to arrive: inside dropped
        assert!(!g.plausible(&toward, CONTROL, &straight[..10], false));
        // an action index out of range is never plausible
        assert!(!g.plausible(&toward, CONTROL, &[7], false));
    }

    #[test]
    fn rk4_follows_the_exact_circle() {
        // turning at rate 1 with speed 1 from the origin, heading 0: (sin t, 1 - cos t, t)
        let g = dubins();
        let mut x = [0.0, 0.0, 0.0];
        for _ in 0..20 {
            x = g.rk4(&x, 1.0, 0.0);
        }
        let t: f64 = 2.0;
        assert!((x[0] - t.sin()).abs() < 1e-6 && (x[1] - (1.0 - t.cos())).abs() < 1e-6);
        assert!((x[2] - t).abs() < 1e-12);
    }
}
