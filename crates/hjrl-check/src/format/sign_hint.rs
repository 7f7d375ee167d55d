//! `hjrl/sign-hint/v1`: the proof hints of the `sign` check, a little-endian binary sidecar
//! named by `hints.sign` and hashed like the value (proofs-notes/sign_hints.md).
//!
//! Layout: the 8-byte magic `HJRLSGN1`; u32 dimension n; u32 zero; u64 level-0 cells C;
//! u64 tokens T; u64 witness words W; T token bytes; zero padding to a multiple of 4; W u32
//! words. Per cell in C order, its piece tree in preorder, one token per piece:
//! 0 undecided, 1 inside, 2 outside, 3 split (its 2^n children follow, child bit k = upper
//! half on axis k), 4 covered (unicycle systems: inside by a prefix of the reaching player's
//! actions after which every reachable state lies in pieces proved inside), 5 covered
//! outside (unicycle systems, finite horizon: outside by a prefix of the avoiding player's
//! actions that keeps out of the target, after which every reachable state lies in pieces
//! proved outside). A leaf that carries a witness (reach mode: inside; avoid mode: outside;
//! unicycle systems: inside, outside and both covered kinds) owns the next witness record: a
//! word r, then r runs `(action << 16) | steps` (steps >= 1); a covered leaf's record starts
//! with one more word, n, the steps within which it reaches the target.

/// The file's first bytes.
pub const MAGIC: &[u8; 8] = b"HJRLSGN1";
/// Header bytes before the tokens.
pub const HEADER: usize = 40;

/// Piece tokens.
pub const UNDECIDED: u8 = 0;
pub const INSIDE: u8 = 1;
pub const OUTSIDE: u8 = 2;
pub const SPLIT: u8 = 3;
pub const COVERED: u8 = 4;
pub const COVERED_OUTSIDE: u8 = 5;

/// A parsed sign hint: the token and witness streams, not yet checked against a problem.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct SignHint {
    pub dim: u32,
    pub cells: u64,
    pub tokens: Vec<u8>,
    pub words: Vec<u32>,
}

use super::{padded_to, u32_at, u64_at};

/// Token bytes plus their padding to a multiple of 4.
fn padded(tokens: usize) -> Option<usize> {
    padded_to(tokens, 4)
}

/// Parses the layout; the sizes in the header must account for every byte of the file (so
/// nothing is allocated beyond the file's own length, which the reader already bounded).
pub fn parse(b: &[u8]) -> Result<SignHint, String> {
    if b.len() < HEADER || &b[..8] != MAGIC {
        return Err("not an hjrl/sign-hint/v1 file (magic HJRLSGN1 and a 40-byte header)".into());
    }
    let field = |at| u64_at(b, at).and_then(|v| usize::try_from(v).ok());
    let (Some(dim), Some(cells), Some(t), Some(w)) =
        (u32_at(b, 8), u64_at(b, 16), field(24), field(32))
    else {
        return Err("the header does not fit the file".into());
    };
    if u32_at(b, 12) != Some(0) {
        return Err("header bytes 12..16 must be zero".into());
    }
    let words_at = padded(t).and_then(|p| p.checked_add(HEADER));
    let end = words_at.and_then(|a| w.checked_mul(4).and_then(|wb| a.checked_add(wb)));
    let (Some(words_at), Some(end)) = (words_at, end) else {
        return Err("the header's sizes overflow".into());
    };
    if end != b.len() {
        return Err(format!(
            "the header says {t} tokens and {w} witness words ({end} bytes), the file has {} bytes",
            b.len()
        ));
    }
    if b[HEADER + t..words_at].iter().any(|&x| x != 0) {
        return Err("the padding after the tokens must be zero".into());
    }
    let tokens = b[HEADER..HEADER + t].to_vec();
    if let Some(bad) = tokens.iter().position(|&x| x > COVERED_OUTSIDE) {
        return Err(format!("token {bad} is {}, not 0..=5", tokens[bad]));
    }
    let words = b[words_at..]
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok(SignHint {
        dim,
        cells,
        tokens,
        words,
    })
}

/// The file's bytes ([`parse`] reads them back unchanged).
pub fn encode(h: &SignHint) -> Vec<u8> {
    let t = h.tokens.len();
    let mut b = Vec::with_capacity(HEADER + t + 3 + 4 * h.words.len());
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&h.dim.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    b.extend_from_slice(&h.cells.to_le_bytes());
    b.extend_from_slice(&(t as u64).to_le_bytes());
    b.extend_from_slice(&(h.words.len() as u64).to_le_bytes());
    b.extend_from_slice(&h.tokens);
    b.resize(HEADER + padded(t).unwrap_or(t), 0);
    for w in &h.words {
        b.extend_from_slice(&w.to_le_bytes());
    }
    b
}

/// One witness run: `steps` steps of action `action`.
pub fn run_word(action: u16, steps: u16) -> u32 {
    (u32::from(action) << 16) | u32::from(steps)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn sample() -> SignHint {
        SignHint {
            dim: 2,
            cells: 2,
            tokens: vec![INSIDE, SPLIT, 0, 2, 1, 0],
            words: vec![1, run_word(1, 7), 2, run_word(0, 3), run_word(1, 1)],
        }
    }

    #[test]
    fn encode_then_parse_is_the_identity() {
        let h = sample();
        let b = encode(&h);
        assert_eq!(b.len(), HEADER + 8 + 20);
        assert_eq!(parse(&b).unwrap(), h);
        assert_eq!(
            parse(&encode(&SignHint::default())).unwrap(),
            SignHint::default()
        );
    }

    #[test]
    fn every_malformed_layout_is_refused() {
        let b = encode(&sample());
        assert!(parse(&b[..b.len() - 1]).is_err(), "short");
        let mut long = b.clone();
        long.extend_from_slice(&[0; 4]);
        assert!(parse(&long).is_err(), "trailing bytes");
        let mut bad = b.clone();
        bad[0] = b'X';
        assert!(parse(&bad).is_err(), "magic");
        let mut bad = b.clone();
        bad[HEADER] = 6;
        assert!(parse(&bad).unwrap_err().contains("not 0..=5"));
        let mut bad = b.clone();
        bad[HEADER + 6] = 1;
        assert!(parse(&bad).unwrap_err().contains("padding"));
        let mut bad = b.clone();
        bad[24..32].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(parse(&bad).is_err(), "overflowing sizes");
        let mut bad = b;
        bad[12] = 1;
        assert!(parse(&bad).is_err(), "reserved bytes");
    }
}
