//! The exact one-step flow of the nonlinear systems with the input held constant over the
//! step (`discretization.step: "exact"`; the formulas and their derivation are in the
//! checker's `verify/held_flow.rs`). Untrusted f64: the checker encloses the same map.

use super::dynamics::{Air3d, Dubins3d, Dynamics};

/// A system whose step is its closed-form flow under a held input.
pub trait ClosedForm {
    /// Writes the state after `dt` under the constant input `u` into `out`.
    fn flow(&self, x: &[f64], u: &[f64], dt: f64, out: &mut [f64]);
}

/// (int_0^dt cos(w s) ds, int_0^dt sin(w s) ds) = (sin(w dt)/w, 2 sin^2(w dt/2)/w).
fn sine_integrals(w: f64, dt: f64) -> (f64, f64) {
    if w == 0.0 {
        return (dt, 0.0);
    }
    let half = (0.5 * w * dt).sin();
    ((w * dt).sin() / w, 2.0 * half * half / w)
}

impl ClosedForm for Dubins3d {
    fn flow(&self, x: &[f64], u: &[f64], dt: f64, out: &mut [f64]) {
        let (s, c) = x[2].sin_cos();
        let (si, ci) = sine_integrals(u[0], dt);
        out[0] = x[0] + self.speed * (si * c - ci * s);
        out[1] = x[1] + self.speed * (si * s + ci * c);
        out[2] = x[2] + dt * u[0];
    }
}

impl ClosedForm for Air3d {
    fn flow(&self, x: &[f64], u: &[f64], dt: f64, out: &mut [f64]) {
        let (ctl, dist) = (u[0], u[1]);
        let half = (0.5 * ctl * dt).sin();
        let (cm1, su) = (-2.0 * half * half, (ctl * dt).sin());
        let (su_int, cu_int) = sine_integrals(ctl, dt);
        let (sd, cd) = sine_integrals(dist, dt);
        let cu = cm1 + 1.0;
        let (pr, pi) = (cu * sd + su * cd, cu * cd - su * sd);
        let (s, c) = x[2].sin_cos();
        let (ve, vp) = (self.evader_speed, self.pursuer_speed);
        out[0] = x[0] + cm1 * x[0] + su * x[1] - ve * su_int + vp * (pr * c - pi * s);
        out[1] = x[1] + cm1 * x[1] - su * x[0] + ve * cu_int + vp * (pr * s + pi * c);
        out[2] = x[2] + dt * (dist - ctl);
    }
}

/// A system stepped by its closed-form flow instead of Euler.
pub struct Held<T>(pub T);

impl<T: Dynamics + ClosedForm> Dynamics for Held<T> {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn control_dim(&self) -> usize {
        self.0.control_dim()
    }
    fn f(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        self.0.f(x, u, out);
    }
    fn step(&self, x: &[f64], u: &[f64], dt: f64, out: &mut [f64]) {
        self.0.flow(x, u, dt, out);
    }
    fn step_reads(&self, k: usize) -> Option<Vec<usize>> {
        self.0.step_reads(k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Many small RK4 steps of f (an independent reference for the closed form).
    fn rk4(sys: &dyn Dynamics, x: &[f64], u: &[f64], dt: f64) -> Vec<f64> {
        let n = 4000;
        let h = dt / f64::from(n);
        let mut x = x.to_vec();
        let mut k = vec![vec![0.0; 3]; 4];
        for _ in 0..n {
            sys.f(&x, u, &mut k[0]);
            for stage in 1..4 {
                let c = if stage == 3 { h } else { h / 2.0 };
                let xs: Vec<f64> = (0..3).map(|i| x[i] + c * k[stage - 1][i]).collect();
                let (done, rest) = k.split_at_mut(stage);
                let _ = done;
                sys.f(&xs, u, &mut rest[0]);
            }
            for i in 0..3 {
                x[i] += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
            }
        }
        x
    }

    #[test]
    fn closed_forms_match_the_ode() {
        let dubins = Dubins3d { speed: 1.3 };
        let air = Air3d {
            evader_speed: 5.0,
            pursuer_speed: 4.0,
        };
        let x = [0.7, -1.1, 2.3];
        let mut out = [0.0; 3];
        for u in [-1.0, 0.0, 0.4] {
            Held(dubins.clone()).step(&x, &[u], 0.3, &mut out);
            let want = rk4(&dubins, &x, &[u], 0.3);
            assert!(
                out.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-12),
                "{out:?} {want:?}"
            );
            for d in [-1.0, 0.0, 1.0] {
                Held(air.clone()).step(&x, &[u, d], 0.3, &mut out);
                let want = rk4(&air, &x, &[u, d], 0.3);
                assert!(
                    out.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-11),
                    "{out:?} {want:?}"
                );
            }
        }
        // the Euler step differs at this dt (the test can fail)
        air.step(&x, &[0.4, 1.0], 0.3, &mut out);
        assert!((out[0] - rk4(&air, &x, &[0.4, 1.0], 0.3)[0]).abs() > 1e-3);
    }
}
