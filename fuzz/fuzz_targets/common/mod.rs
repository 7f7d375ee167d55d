//! Shared by the network fuzz targets: the Stage II problems, the unicycle problems (Dubins
//! and the discounted Air3D game) and a SIREN n-h-h-1 from bytes.

use hjrl::format::cert_v1::Activation;
use hjrl::format::limits::Limits;
use hjrl::format::problem_model::ProblemModel;
use hjrl::format::network::{LayerModel, NetworkModel};
use hjrl::format::problem_v1::Mode;
use hjrl::verify::exact::rat;
use num_rational::BigRational;
use std::sync::OnceLock;

/// The Stage II problem in reach and in avoid mode.
pub fn problems() -> &'static [ProblemModel; 2] {
    static P: OnceLock<[ProblemModel; 2]> = OnceLock::new();
    P.get_or_init(|| {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../certificates/problems/di2d-stage2.json"
        );
        let mut p =
            hjrl::format::read_problem(std::path::Path::new(path), 1 << 20).expect("preset");
        let reach = ProblemModel::from_format(&p, &Limits::default()).expect("valid");
        p.mode = Mode::Avoid;
        let avoid = ProblemModel::from_format(&p, &Limits::default()).expect("valid");
        [reach, avoid]
    })
}

/// Dubins (reach, travel cost) and the Air3D preset made a discounted travel-cost game
/// (avoid), both with dt 0.1 so that next states cross the periodic heading's seam.
#[allow(dead_code)] // not every target that includes this module uses it
pub fn unicycles() -> &'static [ProblemModel; 2] {
    static P: OnceLock<[ProblemModel; 2]> = OnceLock::new();
    P.get_or_init(|| {
        let load = |name: &str, game: bool| {
            let path = format!(
                "{}/../certificates/problems/{name}.json",
                env!("CARGO_MANIFEST_DIR")
            );
            let text = std::fs::read_to_string(path).expect("preset");
            let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
            v["dt"] = serde_json::json!("0.1");
            if game {
                v["lambda"] = serde_json::json!("1");
                v["horizon"] = serde_json::json!("infinite");
                v["cost"] = serde_json::json!({"kind": "travel", "alpha": "1", "radius": "5", "coords": [0, 1]});
            }
            let p = serde_json::from_value(v).expect("problem");
            ProblemModel::from_format(&p, &Limits::default()).expect("valid")
        };
        [load("dubins3d", false), load("air3d", true)]
    })
}

/// The input map z = scale x + offset that takes the ROI of `p` to [-1, 1]^n.
#[allow(dead_code)] // not every target that includes this module uses it
pub fn unit_map(p: &ProblemModel) -> (Vec<f64>, Vec<f64>) {
    use num_traits::ToPrimitive;
    p.axes
        .iter()
        .map(|a| {
            let (lo, hi) = (a.lo.to_f64().expect("lo"), a.hi.to_f64().expect("hi"));
            (2.0 / (hi - lo), -(hi + lo) / (hi - lo))
        })
        .unzip()
}

pub struct Bytes<'a>(pub &'a [u8], pub usize);
impl Bytes<'_> {
    pub fn u8(&mut self) -> u8 {
        let v = self.0.get(self.1).copied().unwrap_or(0);
        self.1 += 1;
        v
    }
    /// in [-1, 1]
    pub fn unit(&mut self) -> f64 {
        let v = u16::from_le_bytes([self.u8(), self.u8()]);
        f64::from(v) / 32767.5 - 1.0
    }
}

fn q(v: f64) -> BigRational {
    rat(v).expect("finite")
}

/// A SIREN 2-h-h-1 (h <= 8, frequency 1 to 40, weights in [-1, 1] times per-layer gains)
/// and the mode (true: avoid) from the bytes.
pub fn siren(b: &mut Bytes<'_>) -> (NetworkModel, bool) {
    siren_n(b, &[0.4, 0.4], &[0.0, 0.0])
}

/// [`siren`] with `scale.len()` inputs and the input map z = scale x + offset.
#[allow(dead_code)] // not every target that includes this module uses it
pub fn siren_n(b: &mut Bytes<'_>, scale: &[f64], offset: &[f64]) -> (NetworkModel, bool) {
    let h = 1 + usize::from(b.u8() % 8);
    let avoid = b.u8() % 2 == 1;
    let freq = [1.0, 10.0, 30.0, 40.0][usize::from(b.u8() % 4)];
    let gains = [1.0 / 30.0, 0.1, 1.0, 3.0];
    let sizes = [scale.len(), h, h, 1];
    let layers: Vec<LayerModel> = (0..3)
        .map(|i| {
            let (a, r) = (sizes[i], sizes[i + 1]);
            let g = gains[usize::from(b.u8() % 4)];
            LayerModel {
                rows: r,
                cols: a,
                weight: (0..a * r)
                    .map(|_| f64::from((g * b.unit()) as f32))
                    .collect(),
                bias: (0..r).map(|_| f64::from((g * b.unit()) as f32)).collect(),
                activation: if i < 2 {
                    Activation::Sine
                } else {
                    Activation::Identity
                },
                frequency: q(if i < 2 { freq } else { 1.0 }),
                f32_stored: true,
            }
        })
        .collect();
    let net = NetworkModel {
        input_scale: scale.iter().map(|&v| q(v)).collect(),
        input_offset: offset.iter().map(|&v| q(v)).collect(),
        layers,
        output_scale: q(1.0),
        output_offset: q(0.0),
    };
    (net, avoid)
}
