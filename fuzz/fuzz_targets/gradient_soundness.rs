//! The gradient and HJB box bounds against an independent f64 evaluation: bytes choose a
//! SIREN 2-h-h-1 and a box of the Stage II ROI as in `network_soundness`; at 25 points of the
//! box, ||grad W||_1 (the trainer's chain rule, `learn::eval::Net::value_grad`) must be below
//! the Taylor-model Jacobian bound, the interval Jacobian bound and the LP bound
//! (`verify::network::gradient`), and the HJB residual (`learn::train::sampled_gradient_terms`)
//! below the HJB box bound (`verify::network::hjb`); the center lower bounds must hold.
#![no_main]

use hjrl::learn::eval::Net;
use hjrl::learn::train::{sampled_gradient_terms, Task};
use hjrl::verify::interval_model::IntervalModel;
use hjrl::verify::network::forward::NetEval;
use hjrl::verify::network::gradient::Gradient;
use hjrl::verify::network::hjb::Hjb;
use hjrl::verify::network::partition::Bounder;
use libfuzzer_sys::fuzz_target;

mod common;
use common::{problems, siren, Bytes};

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes(data, 0);
    let (net, avoid) = siren(&mut b);
    let c = [2.5 * b.unit(), 2.5 * b.unit()];
    let r = 1e-4 + 0.1 * (1.0 + b.unit());
    let with_lp = b.u8() % 4 == 0;
    let p = &problems()[usize::from(avoid)];
    let im = IntervalModel::new(p);
    let g = Gradient::new(NetEval::new(&net, 2));
    let model = Bounder::bound_box(&g, &c, &[r, r]);
    let interval = g.norm(&g.backward(&c, &[r, r])).sup();
    let lp = if with_lp {
        hjrl::search::lp::gradient_lp_bound(&g, &g.lp_boxes(&c, &[r, r]))
    } else {
        f64::INFINITY
    };
    let hjb = Hjb::new(p, &im, &net).bound_box(&c, &[r, r]);
    let task = Task::new(p).expect("travel, infinite");
    let f = Net::new(&net);
    for i in 0..5 {
        for j in 0..5 {
            let x = [
                c[0] + r * (f64::from(i) / 2.0 - 1.0),
                c[1] + r * (f64::from(j) / 2.0 - 1.0),
            ];
            let (lip, res) = sampled_gradient_terms(&task, &f, &x);
            let tol = 1e-9 * (1.0 + lip);
            assert!(
                lip <= model.upper + tol,
                "||grad W({x:?})||_1 = {lip} > model bound {}",
                model.upper
            );
            assert!(
                lip <= interval + tol,
                "||grad W({x:?})||_1 = {lip} > interval bound {interval}"
            );
            assert!(
                lip <= lp + tol,
                "||grad W({x:?})||_1 = {lip} > LP bound {lp}"
            );
            let tol = 1e-9 * (1.0 + res + lip);
            assert!(
                res <= hjb.upper + tol,
                "HJB residual at {x:?} = {res} > {}",
                hjb.upper
            );
            if i == 2 && j == 2 {
                assert!(
                    model.lower <= lip + tol,
                    "lower {} > ||grad W(c)||_1 {lip}",
                    model.lower
                );
                assert!(hjb.lower <= res + tol, "HJB lower {} > {res}", hjb.lower);
            }
        }
    }
});
