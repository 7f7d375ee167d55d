//! The benches' fixture: an untrained SIREN.

use hjrl::format::cert_v1::Activation;
use hjrl::format::network::{LayerModel, NetworkModel};
use num_rational::BigRational;

fn q(v: f64) -> BigRational {
    hjrl::verify::exact::rat(v).unwrap_or_default()
}

/// A 2-h-h-1 SIREN, w0 = 30, Sitzmann initialization from a fixed seed.
pub fn siren(h: usize) -> NetworkModel {
    let mut s = 12345u64;
    let mut rnd = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
    };
    let sizes = [2, h, h, 1];
    let layers = (0..3)
        .map(|i| {
            let (a, b) = (sizes[i], sizes[i + 1]);
            let lim = if i == 0 {
                1.0 / a as f64
            } else {
                (6.0 / a as f64).sqrt() / 30.0
            };
            LayerModel {
                rows: b,
                cols: a,
                weight: (0..a * b).map(|_| (lim * rnd()) as f32 as f64).collect(),
                bias: (0..b).map(|_| (lim * rnd()) as f32 as f64).collect(),
                activation: if i < 2 {
                    Activation::Sine
                } else {
                    Activation::Identity
                },
                frequency: q(if i < 2 { 30.0 } else { 1.0 }),
                f32_stored: true,
            }
        })
        .collect();
    NetworkModel {
        input_scale: vec![q(0.4), q(0.4)],
        input_offset: vec![q(0.0), q(0.0)],
        layers,
        output_scale: q(1.0),
        output_offset: q(0.0),
    }
}
