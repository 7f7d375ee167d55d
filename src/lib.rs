//! hjrl: Hamilton-Jacobi reachability value functions, computed by untrusted producers and
//! proved by a small trusted checker.
//!
//! This is the untrusted producer crate. The trusted checker is the workspace member
//! `hjrl-check` (crates/hjrl-check), re-exported here as [`format`] and [`verify`] so that
//! producers write exactly the formats the checker reads.
//!
//! Code map:
//! - [`format`], [`verify`] (TRUSTED, from `hjrl-check`): the wire formats and the checks.
//! - [`solve`] (untrusted): the f64 semi-Lagrangian solver behind `hjrl solve`.
//! - [`learn`] (untrusted): the TD trainer of value networks (candle) behind `hjrl train`,
//!   and their f64 evaluation.
//! - [`search`] (untrusted): proof search (today the LP dual vectors of `hjrl check`);
//!   its results are re-checked, never trusted.
//! - [`prove`] (untrusted): `hjrl prove`, the searches whose results the checker reads as
//!   hints (`hints.sign`).
//! - [`import`] (untrusted): `hjrl import grid`, values of other tools as certificates.
//! - [`check`] (untrusted): `hjrl check`, the trusted checker run with those extras and
//!   the pictures (`--plot`, `--hjb-plot`).
//!
//! **Architecture Invariant:** the checker never reuses producer code; Cargo enforces it
//! (`hjrl-check` does not depend on this crate, and its dependency tree is allow-listed).

pub mod check;
pub mod experiment;
pub mod import;
pub mod learn;
pub mod prove;
pub mod search;
pub mod solve;

pub use hjrl_check::{format, verify};
