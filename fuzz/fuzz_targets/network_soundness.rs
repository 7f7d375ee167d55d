//! The continuum residual's box bound against an independent f64 evaluation: bytes choose a
//! SIREN 2-h-h-1 (h <= 8, frequencies 1 to 40, weights in [-1, 1] times per-layer gains), a
//! box of the Stage II ROI (half widths 1e-4 to 0.2) and the mode; the residual W - TW and W
//! at 25 points of the box (the trainer's f64 code: `learn::train::sampled_residual`,
//! `learn::eval::Net`) must lie within the proved bounds (`verify::network::residual`).
#![no_main]

use hjrl::learn::eval::Net;
use hjrl::learn::train::{sampled_residual, Task};
use hjrl::verify::interval_model::IntervalModel;
use hjrl::verify::network::residual::BoxResidual;
use libfuzzer_sys::fuzz_target;

mod common;
use common::{problems, siren, Bytes};

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes(data, 0);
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
