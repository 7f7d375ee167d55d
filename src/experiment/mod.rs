//! UNTRUSTED: the paper's experiments as commands (`hjrl experiment ...`), with pictures.

pub mod air3d;
pub mod plot;
pub mod scaling;
pub mod stage1;
pub mod stage2;
pub mod sweeps;
