//! The continuum residual's box bound against an independent f64 evaluation: bytes choose the
//! problem (Stage II, or with the first byte odd a unicycle problem: Dubins or the discounted
//! Air3D game, dt 0.1, periodic heading), a SIREN n-h-h-1 (h <= 8, frequencies 1 to 40,
//! weights in [-1, 1] times per-layer gains), a box of the ROI (half widths 1e-4 to 0.2 of
//! Stage II's, or 1e-4 to 0.1 of the axis's span) and for Stage II the mode; the residual W -
//! TW and W at 25 (27 in 3D) points of the box (the trainer's f64 code:
//! `learn::train::sampled_residual`, with the game's nested optimum and the wrapped step, and
//! `learn::eval::Net`) must lie within the proved bounds (`verify::network::residual`).
#![no_main]

use hjrl::learn::eval::Net;
use hjrl::learn::train::{sampled_residual, Task};
use hjrl::verify::interval_model::IntervalModel;
use hjrl::verify::network::residual::BoxResidual;
use libfuzzer_sys::fuzz_target;

mod common;
use common::{problems, siren, siren_n, unicycles, unit_map, Bytes};

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes(data, 0);
    if b.u8() % 2 == 1 {
        unicycle(&mut b);
        return;
    }
    let (net, avoid) = siren(&mut b);
    let c = [2.5 * b.unit(), 2.5 * b.unit()];
    let r = 1e-4 + 0.1 * (1.0 + b.unit());
    let p = &problems()[usize::from(avoid)];
    let im = IntervalModel::new(p);
    let op = BoxResidual::new(p, &im, &net);
    let bound = op.bound_box(&c, &[r, r]);
    let task = Task::new(p).expect("travel, infinite");
    let f = Net::new(&net);
    for i in 0..5 {
        for j in 0..5 {
            let x = [
                c[0] + r * (f64::from(i) / 2.0 - 1.0),
                c[1] + r * (f64::from(j) / 2.0 - 1.0),
            ];
            let res = sampled_residual(&task, &f, &x);
            let w = f.value(&x);
            let tol = 1e-9 * (1.0 + w.abs());
            assert!(
                res <= bound.upper + tol,
                "|R({x:?})| = {res} > {}",
                bound.upper
            );
            assert!(
                bound.value.inf() - tol <= w && w <= bound.value.sup() + tol,
                "W({x:?}) = {w} outside {:?}",
                bound.value
            );
            if i == 2 && j == 2 {
                assert!(
                    bound.lower <= res + tol,
                    "lower {} > |R(c)| {res}",
                    bound.lower
                );
            }
        }
    }
});

/// The unicycle case: a 3D box anywhere in the ROI (across the heading's seam too).
fn unicycle(b: &mut Bytes<'_>) {
    let p = &unicycles()[usize::from(b.u8() % 2)];
    let (scale, offset) = unit_map(p);
    let (net, _) = siren_n(b, &scale, &offset);
    let c: Vec<f64> = scale
        .iter()
        .zip(&offset)
        .map(|(s, o)| (b.unit() - o) / s)
        .collect();
    let t = 1e-4 + 0.05 * (1.0 + b.unit());
    let r: Vec<f64> = scale.iter().map(|s| t * 2.0 / s).collect();
    let im = IntervalModel::new(p);
    let bound = BoxResidual::new(p, &im, &net).bound_box(&c, &r);
    let task = Task::new(p).expect("travel, infinite");
    let f = Net::new(&net);
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                let d = [i, j, k].map(|v| f64::from(v) - 1.0);
                let x: Vec<f64> = (0..3).map(|q| c[q] + r[q] * d[q]).collect();
                let res = sampled_residual(&task, &f, &x);
                let tol = 1e-9 * (1.0 + res);
                assert!(res <= bound.upper + tol, "|R({x:?})| = {res} > {}", bound.upper);
            }
        }
    }
}
