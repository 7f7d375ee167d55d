//! Arbitrary bytes as the weights file of a network certificate: validation against a fixed
//! two-layer description (`l0.weight` [h, 2], `l0.bias` [h], `l1.weight` [1, h], `l1.bias`
//! [1]) never panics, and what it accepts is consistent: the layers chain from 2 inputs to 1
//! output, every value is finite, and the shapes match the stored data.
#![no_main]

use hjrl::format::cert_v1::ValueRef;
use hjrl::format::network;
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fn value() -> &'static ValueRef {
    static V: OnceLock<ValueRef> = OnceLock::new();
    V.get_or_init(|| {
        serde_json::from_str(
            r#"{"kind": "network", "path": "w.safetensors", "sha256": "00",
                "input": {"scale": ["0.4", "0.4"], "offset": ["0", "0"]},
                "layers": [
                  {"weight": "l0.weight", "bias": "l0.bias", "activation": "sine", "frequency": "30"},
                  {"weight": "l1.weight", "bias": "l1.bias", "activation": "identity"}],
                "output": {"scale": "1", "offset": "0"}}"#,
        )
        .expect("the fixed description parses")
    })
}

fuzz_target!(|data: &[u8]| {
    let v = value();
    let spec = network::validate_spec(v, 2).expect("the fixed description is valid");
    if let Ok(net) = network::build(v, spec, data, 2) {
        let w = net.widths();
        assert_eq!(w.first(), Some(&2));
        assert_eq!(w.last(), Some(&1));
        for l in &net.layers {
            assert_eq!(l.weight.len(), l.rows * l.cols);
            assert_eq!(l.bias.len(), l.rows);
            assert!(l.weight.iter().chain(&l.bias).all(|x| x.is_finite()));
        }
    }
});
