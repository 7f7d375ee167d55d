//! `Dec`: a real parameter written as a decimal string ("0.05", "-2.5", "1e-6").
//!
//! A `Dec` is *syntactically* valid and nothing more: this file does no floating-point
//! arithmetic. [`Dec::to_rational`] gives the exact rational the text denotes; the checker
//! encloses that rational in an interval (`verify::exact`), the solver parses the text as
//! the nearest f64.
//!
//! Accepted grammar: `-? digits ( . digits )? ( (e|E) (+|-)? digits )?`, at most
//! [`MAX_DEC_LEN`] characters, exponent in `[-MAX_EXPONENT, MAX_EXPONENT]`. Rejected:
//! bare JSON numbers, `NaN`, `inf`, a leading `+`, `.5`, `5.`, hex, fractions, and every
//! spelling of negative zero (`-0`, `-0.0e3`): a parameter is a real number, and `-0` is an
//! artefact of a float printer, not a value anyone means.

use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{Signed, Zero};
use serde::{de, Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// Longest accepted decimal string.
pub const MAX_DEC_LEN: usize = 128;
/// Largest accepted magnitude of the written exponent.
pub const MAX_EXPONENT: i64 = 400;

/// A validated decimal string. Equality is textual; use [`Dec::to_rational`] to compare values.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Dec(String);

/// Why a string is not a decimal.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecError {
    #[error("empty decimal string")]
    Empty,
    #[error("decimal string longer than {MAX_DEC_LEN} characters")]
    TooLong,
    #[error("`{0}` is not a finite decimal number (NaN and infinities are refused)")]
    NotFinite(String),
    #[error("`{0}` is negative zero; write 0")]
    NegativeZero(String),
    #[error("`{0}` has an exponent outside [-{MAX_EXPONENT}, {MAX_EXPONENT}]")]
    Exponent(String),
    #[error("`{0}` is not a decimal number of the form -12.345e-6")]
    Syntax(String),
}

impl Dec {
    /// Validates `s` against the grammar in the module docs.
    pub fn parse(s: &str) -> Result<Dec, DecError> {
        if s.is_empty() {
            return Err(DecError::Empty);
        }
        if s.len() > MAX_DEC_LEN {
            return Err(DecError::TooLong);
        }
        let lower = s.to_ascii_lowercase();
        let bare = lower.trim_start_matches(['-', '+']);
        if bare.starts_with("nan") || bare.starts_with("inf") {
            return Err(DecError::NotFinite(s.to_string()));
        }
        let parts = split(s).ok_or_else(|| DecError::Syntax(s.to_string()))?;
        if parts.exponent.abs() > MAX_EXPONENT {
            return Err(DecError::Exponent(s.to_string()));
        }
        if parts.negative && parts.digits.bytes().all(|b| b == b'0') {
            return Err(DecError::NegativeZero(s.to_string()));
        }
        Ok(Dec(s.to_string()))
    }

    /// A decimal from a literal known to be valid (checked in debug builds).
    pub fn literal(s: &'static str) -> Dec {
        debug_assert!(Dec::parse(s).is_ok(), "invalid decimal literal {s}");
        Dec(s.to_string())
    }

    /// The text as written.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The exact rational number the text denotes.
    pub fn to_rational(&self) -> BigRational {
        // `parse` accepted the text, so `split` succeeds; the fallback is unreachable.
        let Some(p) = split(&self.0) else {
            return BigRational::zero();
        };
        let mantissa: BigInt = p.digits.parse().unwrap_or_default();
        let mantissa = if p.negative { -mantissa } else { mantissa };
        let scale = p.exponent - p.frac_len as i64;
        let ten = BigInt::from(10u32);
        if scale >= 0 {
            BigRational::from_integer(mantissa * num_traits::pow(ten, scale as usize))
        } else {
            BigRational::new(mantissa, num_traits::pow(ten, (-scale) as usize))
        }
    }

    /// Writes a rational as a decimal string *exactly* when its denominator has only the
    /// prime factors 2 and 5, else `None`.
    pub fn from_rational_exact(q: &BigRational) -> Option<Dec> {
        let mut den = q.denom().clone();
        let (two, five) = (BigInt::from(2u32), BigInt::from(5u32));
        let (mut n2, mut n5) = (0usize, 0usize);
        while (&den % &two).is_zero() {
            den /= &two;
            n2 += 1;
        }
        while (&den % &five).is_zero() {
            den /= &five;
            n5 += 1;
        }
        if den != BigInt::from(1u32) {
            return None;
        }
        let k = n2.max(n5);
        // q = numer * 2^(k-n2) * 5^(k-n5) / 10^k
        let scaled = q.numer().abs() * num_traits::pow(two, k - n2) * num_traits::pow(five, k - n5);
        let digits = scaled.to_string();
        let sign = if q.is_negative() { "-" } else { "" };
        let text = if k == 0 {
            format!("{sign}{digits}")
        } else {
            format!("{sign}{digits}e-{k}")
        };
        Dec::parse(&text).ok()
    }
}

impl fmt::Display for Dec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::str::FromStr for Dec {
    type Err = DecError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Dec::parse(s)
    }
}

struct Parts<'a> {
    negative: bool,
    /// integer and fraction digits concatenated
    digits: String,
    frac_len: usize,
    exponent: i64,
    _text: &'a str,
}

fn all_digits(s: &str) -> bool {
    !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit())
}

fn split(s: &str) -> Option<Parts<'_>> {
    let (negative, rest) = match s.strip_prefix('-') {
        Some(r) => (true, r),
        None => (false, s),
    };
    let (mant, exp) = match rest.find(['e', 'E']) {
        Some(i) => (&rest[..i], Some(&rest[i + 1..])),
        None => (rest, None),
    };
    let exponent = match exp {
        None => 0,
        Some(e) => {
            let digits = e.strip_prefix(['+', '-']).unwrap_or(e);
            if !all_digits(digits) || digits.len() > 6 {
                return None;
            }
            let v: i64 = digits.parse().ok()?;
            if e.starts_with('-') {
                -v
            } else {
                v
            }
        }
    };
    let (int, frac) = match mant.split_once('.') {
        Some((i, f)) => {
            if !all_digits(f) {
                return None;
            }
            (i, f)
        }
        None => (mant, ""),
    };
    if !all_digits(int) {
        return None;
    }
    Some(Parts {
        negative,
        digits: format!("{int}{frac}"),
        frac_len: frac.len(),
        exponent,
        _text: s,
    })
}

impl Serialize for Dec {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0)
    }
}

impl<'de> Deserialize<'de> for Dec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl de::Visitor<'_> for V {
            type Value = Dec;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(
                    "a decimal string such as \"0.05\" (real parameters are written as strings \
                     so that they are read exactly; a bare JSON number is refused)",
                )
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Dec, E> {
                Dec::parse(v).map_err(E::custom)
            }
        }
        d.deserialize_str(V)
    }
}

#[cfg(feature = "schema")]
impl schemars::JsonSchema for Dec {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Decimal".into()
    }
    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "type": "string",
            "description": "A real number written as a decimal string, read exactly (e.g. \"0.05\", \"-2.5\", \"1e-6\"). Bare JSON numbers, NaN, infinities and negative zero are refused.",
            "pattern": "^-?[0-9]+(\\.[0-9]+)?([eE][+-]?[0-9]+)?$",
            "maxLength": MAX_DEC_LEN
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(n: i64, d: i64) -> BigRational {
        BigRational::new(n.into(), d.into())
    }

    #[test]
    fn exact_values() {
        assert_eq!(Dec::parse("0.05").unwrap().to_rational(), q(1, 20));
        assert_eq!(Dec::parse("1e-6").unwrap().to_rational(), q(1, 1_000_000));
        assert_eq!(Dec::parse("-2.5").unwrap().to_rational(), q(-5, 2));
        assert_eq!(Dec::parse("12E+2").unwrap().to_rational(), q(1200, 1));
        assert_eq!(Dec::parse("0").unwrap().to_rational(), q(0, 1));
    }

    #[test]
    fn refusals() {
        for s in [
            "",
            "nan",
            "NaN",
            "inf",
            "-inf",
            "Infinity",
            "-0",
            "-0.000",
            "-0e7",
            "+1",
            ".5",
            "5.",
            "1e",
            "1e+",
            "0x10",
            "1/20",
            " 1",
            "1 ",
            "1e99999999",
            "1e401",
            "--1",
            "1.2.3",
        ] {
            assert!(Dec::parse(s).is_err(), "accepted {s:?}");
        }
    }

    #[test]
    fn bare_json_number_is_refused() {
        let e = serde_json::from_str::<Dec>("0.05").unwrap_err().to_string();
        assert!(e.contains("decimal string"), "{e}");
        assert!(serde_json::from_str::<Dec>("\"0.05\"").is_ok());
    }

    #[test]
    fn from_rational_round_trip() {
        for s in ["0.05", "-2.5", "1e-6", "3", "0.125", "-7e-30"] {
            let r = Dec::parse(s).unwrap().to_rational();
            let back = Dec::from_rational_exact(&r).unwrap();
            assert_eq!(back.to_rational(), r, "{s}");
        }
        assert!(Dec::from_rational_exact(&q(1, 3)).is_none());
    }
}
