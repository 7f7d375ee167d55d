//! hjrl-check (TRUSTED): the wire formats and the certificate checker behind `hjrl-verify`.
//!
//! This crate is the trusted base (proofs-notes/TRUSTED_BASE.md). It builds alone
//! (`cargo build --release -p hjrl-check`) and never links the producers' crates (candle,
//! clarabel, plotters): `tests/dependencies.rs` fails when its dependency tree grows beyond
//! the allow-list in TRUSTED_BASE.md.
//!
//! Code map:
//! - [`format`]: the wire formats `hjrl/problem/v1`, `hjrl/cert/v1`, `hjrl/report/v1`,
//!   strict `.npy`, and the exact validated problem model.
//! - [`verify`]: the checks; outward-rounded interval arithmetic (inari) from exact
//!   rationals (num-rational).
//! - [`cli`]: `hjrl-verify`'s arguments, outputs (JSON, JUnit, cell map) and exit codes; the
//!   producer binary's `hjrl check` runs the same code with untrusted extras (LP duals,
//!   pictures).
//! - `search`: the outside proof's direction guess (f64; only its interval check counts).
//!   The witness and piece searches live in the producer (`hjrl prove`).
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

#![forbid(unsafe_code)]

pub mod cli;
pub mod format;
mod search;
pub mod verify;
