//! UNTRUSTED: the TD trainer of learned value networks (the paper's Algorithm 1) and their
//! f64 evaluation, behind `hjrl train`, `hjrl compare` and `hjrl plot-losses`.
//!
//! Nothing here is relied on by the checker: a trained network is a claim like a solved grid.
//! [`config`] (the training settings), [`siren`] (the network in candle, seeded
//! initialisation, the safetensors layout of the certificate), [`backprop`] (the network's
//! forward and backward passes in the TD loop, by hand), [`matmul`] (their f32 GEMM), [`task`] (the problem in
//! f64), [`train`] (the TD loop), [`td_step`] (one step: targets, loss, Adam, the HJB monitor), [`optimizer`] (Adam), [`checkpoint`]
//! (the loop's state and its file), [`certify`] (the sampled claims and the certificate),
//! [`eval`] (a plain f64 forward pass for comparisons), [`trig`] (vectorized f32 sin and cos
//! for the activations).

pub mod backprop;
pub mod certify;
pub mod checkpoint;
pub mod commands;
pub mod config;
pub mod eval;
pub mod matmul;
pub mod optimizer;
pub mod siren;
pub mod task;
pub mod td_step;
pub mod train;
pub mod trig;
