//! UNTRUSTED: `hjrl prove CERT.json`, the prover. It runs the searches the checker used to run
//! itself (today: the `sign` classification's witness controls, support directions and
//! bisection) and writes what they found as hint files beside the certificate, named in its
//! `hints`; `hjrl-verify` then checks those proofs as given. The searches themselves still
//! live in the checker's crate (`Classifier::prove`), called here as untrusted code: a wrong
//! hint can only make a claim fail (proofs-notes/sign_hints.md).

use crate::format::cert_v1::{FileRef, Hints};
use crate::format::error::InputError;
use crate::format::limits::Limits;
use crate::format::{sha256_hex, sign_hint};
use crate::solve::write_cert::write_atomic;
use crate::verify::checks::{integrity, sign};
use crate::verify::model::IntervalModel;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `prove` wrote.
#[derive(Clone, Debug)]
pub struct Proved {
    /// the sign hint file, when the classification applies to the problem
    pub sign: Option<PathBuf>,
    pub sign_tokens: usize,
    pub sign_words: usize,
    pub seconds: f64,
}

/// Why proving stopped.
#[derive(Debug, thiserror::Error)]
pub enum ProveError {
    #[error("{0}")]
    Input(#[from] InputError),
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// The hint file's name beside a certificate `DIR/STEM.cert.json`: `STEM.sign.hint`.
pub fn sign_hint_name(cert: &Path) -> String {
    format!("{}.sign.hint", crate::solve::write_cert::stem(cert))
}

/// Searches the sign proofs of the certificate at `cert_path` (bisection depth `depth`),
/// writes them as `STEM.sign.hint` and names the file in the certificate's `hints.sign`
/// (both files atomically, the certificate last). A problem outside the classifier's scope
/// gets no hint (the checker then says why no cell was decided).
pub fn prove(cert_path: &Path, depth: u32, limits: &Limits) -> Result<Proved, ProveError> {
    let start = Instant::now();
    let loaded = integrity::load(cert_path, limits)?;
    let p = &loaded.problem;
    let m = IntervalModel::new(p);
    let classifier = match &loaded.network {
        Some(net) => sign::network_classifier(p, &m, net, depth),
        None => crate::verify::sign::Classifier::new(p, &m, &loaded.values, depth),
    };
    let mut out = Proved {
        sign: None,
        sign_tokens: 0,
        sign_words: 0,
        seconds: 0.0,
    };
    let mut cert = loaded.cert.clone();
    if let Ok(c) = classifier {
        let hint = c.prove(&m);
        let bytes = sign_hint::encode(&hint);
        let name = sign_hint_name(cert_path);
        let path = cert_path.parent().unwrap_or(Path::new(".")).join(&name);
        write_atomic(&path, &bytes).map_err(|source| ProveError::Write {
            path: path.clone(),
            source,
        })?;
        let hints = cert.hints.get_or_insert_with(Hints::default);
        hints.sign = Some(FileRef {
            path: name,
            sha256: sha256_hex(&bytes),
        });
        out.sign = Some(path);
        out.sign_tokens = hint.tokens.len();
        out.sign_words = hint.words.len();
    } else if let Some(h) = cert.hints.as_mut() {
        h.sign = None;
    }
    let mut text = serde_json::to_string_pretty(&cert).map_err(|e| ProveError::Write {
        path: cert_path.to_path_buf(),
        source: std::io::Error::other(e),
    })?;
    text.push('\n');
    write_atomic(cert_path, text.as_bytes()).map_err(|source| ProveError::Write {
        path: cert_path.to_path_buf(),
        source,
    })?;
    out.seconds = start.elapsed().as_secs_f64();
    Ok(out)
}
