//! Arbitrary bytes as a foreign value file of `hjrl import` (untrusted, but it must not
//! crash either): read as `.npy` (npyz), as `.mat` (matfile, whose panics the importer
//! catches) and as an ONNX model, the arrays then fitted to a small grid. Nothing panics or allocates beyond the bytes'
//! worth; what is accepted has as many entries as its shape says.
#![no_main]

use hjrl::import::{array, layout};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let npy = array::read_npy(data);
    let mat = array::read_mat(data, None, 1 << 20);
    let named = array::read_mat(data, Some("data"), 1 << 20);
    if let Ok(net) = hjrl::import::network::read_model_bytes(data) {
        for l in &net.layers {
            assert_eq!(l.weight.len(), l.rows * l.cols);
        }
    }
    for a in [npy, mat, named].into_iter().flatten() {
        assert_eq!(a.shape.iter().product::<usize>(), a.data.len());
        let _ = layout::fit(a, &[3, 4], layout::TimeSlice::default());
    }
});
