//! Untrusted f64 solver.
