//! `hjrl/box-hint/v1`: the box partition of the ROI that a network check bounds leaf by leaf
//! (`hints.residual`, `hints.lipschitz`, `hints.hjb_residual`), a little-endian binary
//! sidecar hashed like the value (proofs-notes/box_hints.md).
//!
//! Layout: the 8-byte magic `HJRLBOX1`; u32 dimension n; u32 zero; u64 tokens T; u64 dual
//! words D; n u64 start cells per axis; T token bytes; zero padding to a multiple of 8; D
//! f64 words. Per start cell in C order, its box tree in preorder, one token per box:
//! 0 a leaf, 1 split (its 2^n children follow, child bit k = upper half on axis k),
//! 2 a leaf bounded a second way as well (the residual: the Lipschitz bound; the Lipschitz
//! constant: the LP relaxation, whose dual vectors, one per LP of the leaf, are the next
//! words of the dual stream).

/// The file's first bytes.
pub const MAGIC: &[u8; 8] = b"HJRLBOX1";
/// Header bytes before the cells per axis.
pub const HEADER: usize = 32;
/// Most dimensions a hint may state (the header is read before the problem is consulted).
pub const MAX_DIM: u32 = 16;

/// Box tokens.
pub const LEAF: u8 = 0;
pub const SPLIT: u8 = 1;
pub const SECOND: u8 = 2;

/// A parsed box hint: the start partition, the token and dual streams, not yet checked
/// against a problem.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct BoxHint {
    /// start cells per axis (its length is the dimension)
    pub cells: Vec<u64>,
    pub tokens: Vec<u8>,
    pub duals: Vec<f64>,
}

impl BoxHint {
    /// The number of leaves (tokens other than a split) and of those bounded a second way.
    pub fn leaf_counts(&self) -> (u64, u64) {
        self.tokens.iter().fold((0, 0), |(l, s), &t| {
            (l + u64::from(t != SPLIT), s + u64::from(t == SECOND))
        })
    }
}

use super::{padded_to, u32_at, u64_at};

/// Token bytes plus their padding to a multiple of 8.
fn padded(tokens: usize) -> Option<usize> {
    padded_to(tokens, 8)
}

/// Parses the layout; the sizes in the header must account for every byte of the file (so
/// nothing is allocated beyond the file's own length, which the reader already bounded).
pub fn parse(b: &[u8]) -> Result<BoxHint, String> {
    if b.len() < HEADER || &b[..8] != MAGIC {
        return Err("not an hjrl/box-hint/v1 file (magic HJRLBOX1 and a 32-byte header)".into());
    }
    let field = |at| u64_at(b, at).and_then(|v| usize::try_from(v).ok());
    let (Some(dim), Some(t), Some(d)) = (u32_at(b, 8), field(16), field(24)) else {
        return Err("the header does not fit the file".into());
    };
    if u32_at(b, 12) != Some(0) {
        return Err("header bytes 12..16 must be zero".into());
    }
    if dim == 0 || dim > MAX_DIM {
        return Err(format!("dimension {dim}, not 1..={MAX_DIM}"));
    }
    let n = dim as usize;
    let tokens_at = HEADER + 8 * n;
    let duals_at = padded(t).and_then(|p| p.checked_add(tokens_at));
    let end = duals_at.and_then(|a| d.checked_mul(8).and_then(|db| a.checked_add(db)));
    let (Some(duals_at), Some(end)) = (duals_at, end) else {
        return Err("the header's sizes overflow".into());
    };
    if end != b.len() {
        return Err(format!(
            "the header says {n} axes, {t} tokens and {d} dual words ({end} bytes), the file has {} bytes",
            b.len()
        ));
    }
    let cells: Vec<u64> = (0..n)
        .map(|k| u64_at(b, HEADER + 8 * k).unwrap_or(0))
        .collect();
    if let Some(k) = cells.iter().position(|&c| c == 0) {
        return Err(format!("axis {k} has 0 start cells"));
    }
    if b[tokens_at + t..duals_at].iter().any(|&x| x != 0) {
        return Err("the padding after the tokens must be zero".into());
    }
    let tokens = b[tokens_at..tokens_at + t].to_vec();
    if let Some(bad) = tokens.iter().position(|&x| x > SECOND) {
        return Err(format!("token {bad} is {}, not 0..=2", tokens[bad]));
    }
    let duals = b[duals_at..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
        .collect();
    Ok(BoxHint {
        cells,
        tokens,
        duals,
    })
}

/// The file's bytes ([`parse`] reads them back unchanged).
pub fn encode(h: &BoxHint) -> Vec<u8> {
    let t = h.tokens.len();
    let n = h.cells.len();
    let mut b = Vec::with_capacity(HEADER + 8 * n + t + 7 + 8 * h.duals.len());
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&(n as u32).to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    b.extend_from_slice(&(t as u64).to_le_bytes());
    b.extend_from_slice(&(h.duals.len() as u64).to_le_bytes());
    for c in &h.cells {
        b.extend_from_slice(&c.to_le_bytes());
    }
    b.extend_from_slice(&h.tokens);
    b.resize(HEADER + 8 * n + padded(t).unwrap_or(t), 0);
    for w in &h.duals {
        b.extend_from_slice(&w.to_le_bytes());
    }
    b
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn sample() -> BoxHint {
        BoxHint {
            cells: vec![2, 1],
            tokens: vec![LEAF, SPLIT, LEAF, SECOND, LEAF, LEAF],
            duals: vec![0.5, -1.25],
        }
    }

    #[test]
    fn encode_then_parse_is_the_identity() {
        let h = sample();
        let b = encode(&h);
        assert_eq!(b.len(), HEADER + 16 + 8 + 16);
        assert_eq!(parse(&b).unwrap(), h);
        assert_eq!(h.leaf_counts(), (5, 1));
    }

    #[test]
    fn every_malformed_layout_is_refused() {
        let b = encode(&sample());
        assert!(parse(&b[..b.len() - 1]).is_err(), "short");
        let mut long = b.clone();
        long.extend_from_slice(&[0; 8]);
        assert!(parse(&long).is_err(), "trailing bytes");
        let mut bad = b.clone();
        bad[0] = b'X';
        assert!(parse(&bad).is_err(), "magic");
        let mut bad = b.clone();
        bad[HEADER + 16] = 3;
        assert!(parse(&bad).unwrap_err().contains("not 0..=2"));
        let mut bad = b.clone();
        bad[HEADER + 16 + 6] = 1;
        assert!(parse(&bad).unwrap_err().contains("padding"));
        let mut bad = b.clone();
        bad[16..24].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(parse(&bad).is_err(), "overflowing sizes");
        let mut bad = b.clone();
        bad[12] = 1;
        assert!(parse(&bad).is_err(), "reserved bytes");
        let mut bad = b.clone();
        bad[HEADER..HEADER + 8].copy_from_slice(&0u64.to_le_bytes());
        assert!(parse(&bad).unwrap_err().contains("0 start cells"));
        let mut bad = b;
        bad[8..12].copy_from_slice(&17u32.to_le_bytes());
        assert!(parse(&bad).is_err(), "dimension");
    }
}
