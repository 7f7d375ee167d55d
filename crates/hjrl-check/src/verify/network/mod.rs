//! TRUSTED: proofs about network values (`value.kind: "network"`) over the continuum.
//!
//! [`taylor`] holds degree-2 Taylor models over a box (f64 coefficients with a priori
//! rounding bounds from [`fp`] for the wide layers, interval coefficients elsewhere);
//! [`forward`] pushes models through the network; [`residual`] bounds W - T W on boxes;
//! [`partition`] takes the supremum of a box bound over the partition of the ROI that a hint
//! gives (the prover's branch and bound chose it). The sign check of networks evaluates the same
//! models of W on the classified pieces (`checks::sign`).
//!
//! This is the one part of the checker with f64 arithmetic in its hot loop (the checker's
//! float lint is lifted in `fp`, `taylor` and `residual` only): every f64 result is paired
//! with a proved bound on its error (proofs-notes/network_residual.md, "Rounding").

#[doc = include_str!("../../../../../proofs-notes/network_residual.md")]
pub mod note {}

pub mod forward;
pub mod fp;
pub mod gradient;
pub mod hjb;
pub mod lip_lp;
pub mod next_state;
pub mod partition;
pub mod residual;
pub mod taylor;
