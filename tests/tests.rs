//! The integration-test binary: every module runs the real `hjrl` / `hjrl-verify` binaries.

/// Shared helpers: binaries, temp dirs, problem builders, the numpy reference.
mod util;

/// `hjrl solve`: certificates, agreement with the independent numpy reference, the accelerated
/// methods, determinism, the Stage II regression, bad problems.
mod solve_cli;

/// `hjrl-verify` end to end: tiny certificates built in the test, exit codes, messages.
mod verify_checks;

/// proptest: an f64 evaluation of (TV)_i lies in the checker's enclosure at every node.
mod verify_differential;

/// `hjrl-verify` on certificates written by `hjrl solve` in the test: Stage II verifies, each
/// tampered variant fails the right check at the right place.
mod soundness;

/// The architecture invariants, executable: no solver imports in trusted code, module docs,
/// no should_panic, the TRUSTED_BASE hash lock.
mod tidy;

/// `sign`: cell classification against the continuous dynamics (known answers, planted
/// mismatches, dense sampling).
mod sign;

/// proptest: monotonicity and contraction of the solver's operator, interpolation exactness
/// (both sides), enclosure soundness of the checker's interval primitives, decimal parsing,
/// the a-posteriori bound.
mod properties;

/// `hints.sign`: written by `hjrl solve`/`hjrl prove`, checked as given, mutations rejected
/// or sound.
mod sign_hints;

/// The bad-input catalogue (certificates/bad/) and the golden certificate through the real
/// binaries; --max-nodes / --max-bytes; determinism across --threads and runs.
mod golden;

/// Network certificates: the PyTorch export path (`scripts/export_siren.py`, safetensors
/// written by Python), integrity of the weights file, the claims network values cannot have
/// checked yet.
mod network;

/// The audit's regression tests: every claim consumed, no vacuous pass, no finite-horizon
/// network, a complete --show-problem, failed outputs are errors, bounded cost.
mod audit;

/// Sharded checking: `--shard I/N --partial`, `combine`, deploy/local.sh; equal to the
/// unsharded run for N = 1, 2, 7 on Stage II, a finite horizon with sign, a 4D grid and a
/// network; partials that do not belong together are refused.
mod sharding;

/// Nonlinear systems, games, periodic axes: the checker's enclosure against a naive f64
/// operator; small Dubins and Air3D certificates solved, verified, and refuted claim by claim.
mod nonlinear;

/// The unicycle systems' `sign` proofs (Dubins, Air3D; reach and avoid, games, finite and
/// infinite horizons) against an RK4 simulation with adversarial inputs, written here.
mod unicycle_sign;

/// `hjrl import grid`: files written by np.save and scipy.io.savemat in hj_reachability's,
/// helperOC's and OptimizedDP's layouts import equal to the source; a foreign level set gets
/// a `sign` verdict; claims parsed or refused.
mod import;

/// `hjrl import onnx`: SIREN-like ONNX models (written by the onnx package) converted and
/// compared with onnxruntime; proved and verified; unsupported ops refused by node.
mod import_onnx;
