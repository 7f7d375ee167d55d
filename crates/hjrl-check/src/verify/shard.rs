//! Sharded checking (proofs-notes/sharding.md): `--shard I/N` checks one slice of a
//! certificate's work and writes what it measured; `hjrl-verify combine` merges the slices
//! of all N shards and judges them exactly as one unsharded run would.
//!
//! The slices are fixed by the certificate and its hints, never by the machine: shard I of
//! N gets the items `[floor(I T / N), floor((I + 1) T / N))` of every sliced list of T items
//! (grid nodes, sign cells, the start cells of a box hint). Work that is not a list of
//! independent items (the finite-horizon recursion, the grid Lipschitz constant) is done
//! whole by shard 0.

use std::ops::Range;

/// One shard of N (`--shard I/N`), or the whole run (0 of 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

/// Most shards a run is split into.
pub const MAX_SHARDS: u64 = 1 << 20;

impl Default for Shard {
    fn default() -> Shard {
        Shard::WHOLE
    }
}

impl Shard {
    /// The unsharded run.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` with 0 <= I < N <= [`MAX_SHARDS`].
    pub fn parse(text: &str) -> Result<Shard, String> {
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| format!("`{text}` is not of the form I/N (e.g. 0/4)"))?;
        let num = |t: &str| {
            t.trim()
                .parse::<u64>()
                .map_err(|_| format!("`{t}` in `{text}` is not a whole number"))
        };
        let (index, count) = (num(i)?, num(n)?);
        if count == 0 || count > MAX_SHARDS {
            return Err(format!(
                "N = {count} shards: N must be between 1 and {MAX_SHARDS}"
            ));
        }
        if index >= count {
            return Err(format!(
                "shard index {index} of {count}: the index runs from 0 to N - 1"
            ));
        }
        Ok(Shard { index, count })
    }

    /// The slice `[floor(I T / N), floor((I + 1) T / N))` of `total` items: the slices of
    /// I = 0..N partition `0..total` in order.
    pub fn range(&self, total: usize) -> Range<usize> {
        let at = |i: u64| -> usize {
            let q = (total as u128) * u128::from(i) / u128::from(self.count.max(1));
            usize::try_from(q).unwrap_or(total)
        };
        at(self.index)..at(self.index.saturating_add(1))
    }

    /// Shard 0 does the work that is not sliced.
    pub fn first(&self) -> bool {
        self.index == 0
    }

    /// Whether this shard is the whole run (N = 1).
    pub fn whole(&self) -> bool {
        self.count == 1
    }
}

/// serde of an f64 by its bits (exact, and for infinities, which JSON has no number for).
pub mod bits {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u64(x.to_bits())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        u64::deserialize(d).map(f64::from_bits)
    }
}

/// serde of a list of f64 by their bits.
pub mod bits_vec {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(x: &[f64], s: S) -> Result<S::Ok, S::Error> {
        let b: Vec<u64> = x.iter().map(|v| v.to_bits()).collect();
        b.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Vec::<u64>::deserialize(d).map(|b| b.into_iter().map(f64::from_bits).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slices_partition_in_order() {
        for total in [0usize, 1, 2, 7, 10, 40_401] {
            for n in [1u64, 2, 3, 7, 16] {
                let mut next = 0;
                for i in 0..n {
                    let r = Shard { index: i, count: n }.range(total);
                    assert_eq!(r.start, next);
                    assert!(r.end >= r.start);
                    next = r.end;
                }
                assert_eq!(next, total);
            }
        }
    }

    #[test]
    fn parse_refuses_what_is_not_a_shard() {
        assert_eq!(Shard::parse("2/7"), Ok(Shard { index: 2, count: 7 }));
        for bad in ["7/7", "1/0", "x/2", "3", "-1/2", "0/2000000"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }
}
