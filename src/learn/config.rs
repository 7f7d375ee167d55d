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

impl TrainConfig {
    /// Checks the settings; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return Err(("hidden", "needs at least one layer, every width > 0".into()));
        }
        if self.hidden.iter().any(|&w| w > 65_536) || self.hidden.len() > 62 {
            return Err(("hidden", "at most 62 layers of at most 65536 units".into()));
        }
        if self.batch == 0 {
            return Err(("batch", "must be > 0".into()));
        }
        let finite_pos = |v: f64| v.is_finite() && v > 0.0;
        if !finite_pos(self.w0) {
            return Err(("w0", format!("{} must be > 0", self.w0)));
        }
        if !finite_pos(self.lr) {
            return Err(("lr", format!("{} must be > 0", self.lr)));
        }
        if !finite_pos(self.lr_decay) || self.lr_decay > 1.0 {
            return Err(("lr_decay", format!("{} must be in (0, 1]", self.lr_decay)));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return Err(("tau", format!("{} must be in (0, 1]", self.tau)));
        }
        let [b1, b2, eps] = self.adam;
        if !((0.0..1.0).contains(&b1) && (0.0..1.0).contains(&b2) && finite_pos(eps)) {
            return Err(("adam", "betas in [0, 1) and epsilon > 0".into()));
        }
        Ok(())
    }
}
