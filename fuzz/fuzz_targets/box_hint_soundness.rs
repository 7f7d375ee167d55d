//! Box hints (`hjrl/box-hint/v1`) against sampled values: bytes choose a SIREN 2-h-h-1 and
//! the mode, a start partition (1 to 4 cells per axis), a tree per cell (splits to depth 3,
//! leaves marked for the second bound or not) and then mutations of the encoded file (bytes
//! flipped, the file cut or lengthened, tokens inserted or dropped, dual words of any bits).
//! The file goes through `box_hint::parse` and the residual and Lipschitz checks
//! (`bellman_residual::compute_network`, `lipschitz::compute_network`). Properties: never a
//! panic; when a hint is accepted, the proved supremum is at least |W - TW| and
//! ||grad W||_1 (the trainer's f64 code) at every point of a 17 x 17 grid of the ROI: a hint,
//! whatever its bytes, may only make a bound weaker or be rejected, never leave a point of the
//! ROI uncovered (the checker's trees are complete) or make a dual vector unsound.
#![no_main]

use hjrl::format::box_hint::{self, BoxHint, LEAF, SECOND, SPLIT};
use hjrl::learn::eval::Net;
use hjrl::learn::train::{sampled_gradient_terms, sampled_residual, Task};
use hjrl::verify::checks::{bellman_residual, lipschitz};
use hjrl::verify::interval_model::IntervalModel;
use hjrl::verify::network::forward::NetEval;
use hjrl::verify::network::gradient::Gradient;
use libfuzzer_sys::fuzz_target;

mod common;
use common::{problems, siren, Bytes};

/// One cell's tree in preorder from the bytes (depth at most 3).
fn tree(b: &mut Bytes<'_>, level: u32, out: &mut Vec<u8>) {
    match b.u8() % 4 {
        0 if level < 3 => {
            out.push(SPLIT);
            for _ in 0..4 {
                tree(b, level + 1, out);
            }
        }
        1 => out.push(SECOND),
        _ => out.push(LEAF),
    }
}

fn hint(b: &mut Bytes<'_>, duals_per_leaf: usize) -> Vec<u8> {
    let cells = [1 + u64::from(b.u8() % 4), 1 + u64::from(b.u8() % 4)];
    let mut tokens = Vec::new();
    for _ in 0..cells[0] * cells[1] {
        tree(b, 0, &mut tokens);
    }
    let seconds = tokens.iter().filter(|&&t| t == SECOND).count();
    let duals = (0..seconds * duals_per_leaf)
        .map(|_| match b.u8() % 4 {
            0 => 0.0,
            1 => b.unit(),
            2 => f64::from_bits(u64::from_le_bytes(std::array::from_fn(|_| b.u8()))),
            _ => 1e3 * b.unit(),
        })
        .collect();
    let mut bytes = box_hint::encode(&BoxHint {
        cells: cells.to_vec(),
        tokens,
        duals,
    });
    for _ in 0..b.u8() % 3 {
        if bytes.is_empty() {
            break;
        }
        let at = usize::from(b.u8()) * 7 % bytes.len();
        match b.u8() % 4 {
            0 => bytes[at] ^= b.u8(),
            1 => bytes.truncate(at),
            2 => bytes.insert(at, b.u8() % 3),
            _ => {
                bytes.remove(at);
            }
        }
    }
    bytes
}

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes(data, 0);
    let (net, avoid) = siren(&mut b);
    let p = &problems()[usize::from(avoid)];
    let im = IntervalModel::new(p);
    let g = Gradient::new(NetEval::new(&net, 2));
    let task = Task::new(p).expect("travel, infinite");
    let f = Net::new(&net);
    let points: Vec<[f64; 2]> = (0..17)
        .flat_map(|i| {
            (0..17).map(move |j| {
                [
                    -2.5 + 5.0 * f64::from(i) / 16.0,
                    -2.5 + 5.0 * f64::from(j) / 16.0,
                ]
            })
        })
        .collect();
    if let Ok(h) = box_hint::parse(&hint(&mut b, 0)) {
        if let Ok(r) = bellman_residual::compute_network(p, &im, &net, &h) {
            for x in &points {
                let res = sampled_residual(&task, &f, x);
                let tol = 1e-9 * (1.0 + f.value(x).abs());
                assert!(
                    res <= r.out.sup + tol,
                    "|R({x:?})| = {res} > proved {}",
                    r.out.sup
                );
            }
        }
    }
    if let Ok(h) = box_hint::parse(&hint(&mut b, g.lp_count() * g.lp_rows())) {
        if let Ok(r) = lipschitz::compute_network(p, &im, &net, &h) {
            for x in &points {
                let (lip, _) = sampled_gradient_terms(&task, &f, x);
                let tol = 1e-9 * (1.0 + lip);
                assert!(
                    lip <= r.out.sup + tol,
                    "||grad W({x:?})||_1 = {lip} > proved {}",
                    r.out.sup
                );
                assert!(lip <= r.proved() + tol);
            }
        }
    }
});
