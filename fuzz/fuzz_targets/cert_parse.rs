//! Arbitrary bytes as a problem file and as a certificate: parsing and validation never
//! panic and never allocate beyond the limits; the outcome is a value or an `InputError`.
#![no_main]

use hjrl::format::cert_v1::Certificate;
use hjrl::format::limits::Limits;
use hjrl::format::problem_model::ProblemModel;
use hjrl::format::parse_json;
use hjrl::format::problem_v1::Problem;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let limits = Limits {
        max_nodes: 1 << 16,
        max_bytes: 1 << 20,
        ..Default::default()
    };
    if let Ok(p) = parse_json::<Problem>(data) {
        if let Ok(m) = ProblemModel::from_format(&p, &limits) {
            assert!(m.node_count as u64 <= limits.max_nodes);
            assert_eq!(m.shape().iter().product::<usize>(), m.node_count);
        }
    }
    if let Ok(c) = parse_json::<Certificate>(data) {
        let _ = ProblemModel::from_format(&c.problem, &limits);
    }
});
