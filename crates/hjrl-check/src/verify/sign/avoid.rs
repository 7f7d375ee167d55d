//! Avoid mode (finite horizon, |D| <= 2): `inside` = every control reaches the open target
//! before T (a containment polygon of the reachable set), `outside` = one control keeps out of
//! it on [0, T] (an evasive witness, checked between steps by time bisection).

use super::outside::support_table;
use super::*;

/// What avoid mode adds (finite horizon, |D| <= 2).
pub(super) struct Avoid {
    /// upper[dir][i] >= int_0^{i delta} max(0, rho_U(B^T e^{A^T s} d)) ds
    pub(super) upper: Vec<Vec<f64>>,
    /// per consecutive direction pair (j, j + 1 mod N): an enclosure of 1 / cos(theta_j / 2),
    /// theta_j the angle between them (|D| = 2); `None` when the directions do not turn
    /// strictly counterclockwise by less than pi (then containment is not attempted)
    pub(super) inv_half_cos: Option<Vec<Ival>>,
}

impl Classifier {
    /// Whether at some step time k dt < T the set reachable from the box under all controls
    /// in U lies in the open target: for every direction d, d.x(t) <= sup over the box of
    /// (e^{A^T t} d).x0 + int_0^t rho_U(B^T e^{A^T s} d) ds, and these half-planes bound a
    /// polygon inside the disc (consecutive directions d_j, d_{j+1} at angle theta_j: a unit
    /// vector e between them is a d_j + b d_{j+1} with a, b >= 0, a + b <= 1/cos(theta_j/2),
    /// so e.x <= max(c_j, c_{j+1}) / cos(theta_j / 2) for c_j the normalized bounds).
    pub(super) fn every_control_reaches(&self, av: &Avoid, c: &[Ival], scale: Ival) -> bool {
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

    /// Whether `seq` keeps every point of the box out of the open target on [0, T]: on every
    /// sub-interval of every step, a direction d with d.x(t) >= r ||d|| for the whole box.
    pub(super) fn avoids_with(&self, c: &[Ival], scale: Ival, seq: &[usize]) -> bool {
        let hw: Vec<Ival> = self.half.iter().map(|&h| h * scale).collect();
        if seq.len() < self.steps {
            return false;
        }
        let mut z = c.to_vec();
        for (k, &a) in seq.iter().enumerate().take(self.steps) {
            let Some(u) = self.search_action(a) else {
                return false;
            };
            let Some(t0) = u64::try_from(k).ok().and_then(ival::point_u64) else {
                return false;
            };
            if !self.clear_on(&z, &u, &hw, t0 * self.dt, ival::ZERO, self.dt, 0) {
                return false;
            }
            z = affine(&self.phi, &z, &self.gamma_u[a]);
        }
        true
    }

    pub(super) fn search_action(&self, a: usize) -> Option<Vec<Ival>> {
        self.gamma_u.get(a)?;
        self.actions_enc.get(a).cloned()
    }

    /// Whether for every tau in [tau0, tau1] the box with center trajectory
    /// z(tau) = e^{A tau} z + Gamma(tau) u (from the step start `z` at absolute time
    /// `t_step`) stays out of the open target; bisects tau up to 4 times.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn clear_on(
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
}

/// The avoid-mode tables: the upper support integrals per direction and the half-angle
/// cosines of consecutive directions.
pub(super) fn build_avoid(flow: &Flow, p: &ProblemModel, o: &Outside) -> Avoid {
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
    Avoid {
        upper,
        inv_half_cos,
    }
}
