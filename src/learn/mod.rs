//! UNTRUSTED: the TD trainer of learned value networks (the paper's Algorithm 1) and their
//! f64 evaluation, behind `hjrl train`, `hjrl compare` and `hjrl plot-losses`.
//!
//! Nothing here is relied on by the checker: a trained network is a claim like a solved grid.
//! [`config`] (the training settings), [`siren`] (the network in candle, seeded
//! initialisation, the safetensors layout of the certificate), [`train`] (the TD loop, the
//! HJB monitor, checkpoints), [`eval`] (a plain f64 forward pass for comparisons).

pub mod commands;
pub mod config;
pub mod eval;
pub mod siren;
pub mod train;
