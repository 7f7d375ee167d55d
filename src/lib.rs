//! hjrl: Hamilton-Jacobi reachability value functions, computed by untrusted producers and
//! proved by a small trusted checker.
//!
//! Code map:
//! - [`format`] (TRUSTED): the wire formats `hjrl/problem/v1`, `hjrl/cert/v1`,
//!   `hjrl/report/v1`, strict `.npy`, and the exact validated problem model.
//! - [`verify`] (TRUSTED): the checker behind `hjrl-verify`; outward-rounded interval
//!   arithmetic (inari) from exact rationals (num-rational).
//! - [`solve`] (untrusted): the f64 semi-Lagrangian solver behind `hjrl solve`.
//! - [`learn`] (untrusted): the TD trainer of value networks (candle) behind `hjrl train`,
//!   and their f64 evaluation.
//! - [`search`] (untrusted): heuristics the checker uses to *find* candidate proofs
//!   (witness controls); their results are re-checked, never trusted.
//!
//! **Architecture Invariant:** nothing under `verify/` or `format/` names `crate::solve`.
//! The checker recomputes; it never reuses producer code.
//!
//! **Architecture Invariant:** no `f64` arithmetic decides a verdict. Floats enter `verify/`
//! as exact dyadic values from `.npy` files or as decimal strings enclosed exactly; they
//! leave only through outward-rounded printing.
//!
//! **Architecture Invariant:** a failed check is a value (`Status::Fail`), not an `Err`.
//! `Err(InputError)` means "could not check" (exit 2).
//!
//! **Architecture Invariant:** solver statistics and hints in a certificate are never read
//! to accept a claim.

pub mod experiment;
pub mod format;
pub mod learn;
pub mod search;
pub mod solve;
pub mod verify;
