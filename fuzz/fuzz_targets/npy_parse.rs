//! Arbitrary bytes as a `.npy` value file: the strict reader never panics, never accepts
//! more elements than the limit, and what it accepts decodes to exactly that many values.
#![no_main]

use hjrl::format::npy;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(n) = npy::parse(data, 1 << 16) {
        assert!(n.len() <= 1 << 16);
        assert_eq!(n.shape.iter().product::<usize>(), n.len());
        assert_eq!(n.to_f64().len(), n.len());
    }
});
