//! The continuum residual's box bound against an independent f64 evaluation: bytes choose a
//! SIREN 2-h-h-1 (h <= 8, frequencies 1 to 40, weights in [-1, 1] times per-layer gains), a
//! box of the Stage II ROI (half widths 1e-4 to 0.2) and the mode; the residual W - TW and W
//! at 25 points of the box (the trainer's f64 code: `learn::train::sampled_residual`,
//! `learn::eval::Net`) must lie within the proved bounds (`verify::network::residual`).
#![no_main]

use hjrl::format::cert_v1::Activation;
use hjrl::format::limits::Limits;
use hjrl::format::model::ProblemModel;
use hjrl::format::network::{LayerModel, NetworkModel};
use hjrl::format::problem_v1::Mode;
use hjrl::learn::eval::Net;
use hjrl::learn::train::{sampled_residual, Task};
use hjrl::verify::exact::rat;
use hjrl::verify::model::IntervalModel;
use hjrl::verify::network::residual::Operator;
use libfuzzer_sys::fuzz_target;
use num_rational::BigRational;
use std::sync::OnceLock;

fn problems() -> &'static [ProblemModel; 2] {
    static P: OnceLock<[ProblemModel; 2]> = OnceLock::new();
    P.get_or_init(|| {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../certificates/problems/di2d-stage2.json");
        let mut p = hjrl::format::read_problem(std::path::Path::new(path), 1 << 20).expect("preset");
        let reach = ProblemModel::from_format(&p, &Limits::default()).expect("valid");
        p.mode = Mode::Avoid;
        let avoid = ProblemModel::from_format(&p, &Limits::default()).expect("valid");
        [reach, avoid]
    })
}

struct Bytes<'a>(&'a [u8], usize);
impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        let v = self.0.get(self.1).copied().unwrap_or(0);
        self.1 += 1;
        v
    }
    /// in [-1, 1]
    fn unit(&mut self) -> f64 {
        let v = u16::from_le_bytes([self.u8(), self.u8()]);
        f64::from(v) / 32767.5 - 1.0
    }
}

fn q(v: f64) -> BigRational {
    rat(v).expect("finite")
}

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes(data, 0);
    let h = 1 + usize::from(b.u8() % 8);
    let avoid = b.u8() % 2 == 1;
    let freq = [1.0, 10.0, 30.0, 40.0][usize::from(b.u8() % 4)];
    let gains = [1.0 / 30.0, 0.1, 1.0, 3.0];
    let sizes = [2, h, h, 1];
    let layers: Vec<LayerModel> = (0..3)
        .map(|i| {
            let (a, r) = (sizes[i], sizes[i + 1]);
            let g = gains[usize::from(b.u8() % 4)];
            LayerModel {
                rows: r,
                cols: a,
                weight: (0..a * r).map(|_| f64::from((g * b.unit()) as f32)).collect(),
                bias: (0..r).map(|_| f64::from((g * b.unit()) as f32)).collect(),
                activation: if i < 2 { Activation::Sine } else { Activation::Identity },
                frequency: q(if i < 2 { freq } else { 1.0 }),
                f32_stored: true,
            }
        })
        .collect();
    let net = NetworkModel {
        input_scale: vec![q(0.4), q(0.4)],
        input_offset: vec![q(0.0), q(0.0)],
        layers,
        output_scale: q(1.0),
        output_offset: q(0.0),
    };
    let c = [2.5 * b.unit(), 2.5 * b.unit()];
    let r = 1e-4 + 0.1 * (1.0 + b.unit());
    let p = &problems()[usize::from(avoid)];
    let im = IntervalModel::new(p);
    let op = Operator::new(p, &im, &net);
    let bound = op.bound_box(&c, &[r, r]);
    let task = Task::new(p).expect("travel, infinite");
    let f = Net::new(&net);
    for i in 0..5 {
        for j in 0..5 {
            let x = [c[0] + r * (f64::from(i) / 2.0 - 1.0), c[1] + r * (f64::from(j) / 2.0 - 1.0)];
            let res = sampled_residual(&task, &f, &x);
            let w = f.value(&x);
            let tol = 1e-9 * (1.0 + w.abs());
            assert!(res <= bound.upper + tol, "|R({x:?})| = {res} > {}", bound.upper);
            assert!(bound.value.inf() - tol <= w && w <= bound.value.sup() + tol, "W({x:?}) = {w} outside {:?}", bound.value);
            if i == 2 && j == 2 {
                assert!(bound.lower <= res + tol, "lower {} > |R(c)| {res}", bound.lower);
            }
        }
    }
});
