//! The one heuristic left in the checker: the outside proof's first guess of a separating
//! direction (a fixed, bounded procedure per box; proofs-notes/sign_hints.md, "The remaining
//! search inside a check"). The searches for witnesses and pieces live in the producer
//! (`hjrl prove`).
//!
//! Nothing here decides a verdict: a direction is only a candidate that `verify` re-checks
//! in interval arithmetic. Plain f64.

pub mod direction;
