//! UNTRUSTED search heuristics the checker still uses to *find* candidate sign proofs
//! (interim: issue 14 moves them to `hjrl prove`, and the checker then reads them as hints).
//!
//! Nothing here decides a verdict: every result (a control sequence, a direction) is only a
//! candidate that `verify` re-checks in interval arithmetic. A wrong or useless candidate
//! can only leave a cell undecided. Plain f64.

pub mod direction;
pub mod witness;
