//! Training settings (`hjrl train --config TRAIN.json`); every field has the paper's default.

use serde::{Deserialize, Serialize};

/// The settings of one training run. Defaults: the paper's Stage II (appendix table
/// "Reproducibility details": SIREN (256, 256), w0 = 30, batch 8192, lr 3e-4, 2000
/// iterations), with the target-network rate tau the paper does not give.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Hidden layer widths.
    pub hidden: Vec<usize>,
    /// SIREN frequency w0, applied in every sine layer (DeepReach).
    pub w0: f64,
    pub batch: usize,
    pub lr: f64,
    /// Multiply lr by this factor every `lr_decay_every` iterations (1 = constant).
    pub lr_decay: f64,
    pub lr_decay_every: u64,
    pub iterations: u64,
    /// Soft target update theta' <- tau theta + (1 - tau) theta' after every step.
    pub tau: f64,
    /// If set, also copy theta into theta' every this many iterations (a hard update).
    pub hard_update_every: Option<u64>,
    pub seed: u64,
    /// Write a checkpoint every this many iterations (and at the end).
    pub checkpoint_every: u64,
    /// Adam's beta1, beta2, epsilon.
    pub adam: [f64; 3],
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            hidden: vec![256, 256],
            w0: 30.0,
            batch: 8192,
            lr: 3e-4,
            lr_decay: 1.0,
            lr_decay_every: 1000,
            iterations: 2000,
            tau: 0.05,
            hard_update_every: None,
            seed: 0,
            checkpoint_every: 100,
            adam: [0.9, 0.999, 1e-8],
        }
    }
}
