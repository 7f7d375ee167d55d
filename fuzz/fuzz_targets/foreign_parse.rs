//! Arbitrary bytes as a foreign value file of `hjrl import grid` (untrusted, but it must not
//! crash either): read as `.npy` (npyz) and as `.mat` (matfile, whose panics the importer
//! catches), then fitted to a small grid. Nothing panics or allocates beyond the bytes'
//! worth; what is accepted has as many entries as its shape says.
#![no_main]

use hjrl::import::{array, layout};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let npy = array::read_npy(data);
    let mat = array::read_mat(data, None);
    let named = array::read_mat(data, Some("data"));
    for a in [npy, mat, named].into_iter().flatten() {
        assert_eq!(a.shape.iter().product::<usize>(), a.data.len());
        let _ = layout::fit(a, &[3, 4], layout::TimeSlice::default());
    }
});
