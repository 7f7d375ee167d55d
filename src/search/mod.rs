//! UNTRUSTED search heuristics used by the checker to *find* proofs it then checks.
//!
//! Nothing here decides a verdict: every result (a control sequence, a direction) is only a
//! candidate that `verify` re-checks in interval arithmetic. A wrong or useless candidate
//! can only leave a cell undecided. This module is outside the trusted base
//! (proofs-notes/TRUSTED_BASE.md) and uses plain f64.

pub mod direction;
pub mod lp;
pub mod witness;
