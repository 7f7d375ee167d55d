//! Strict `.npy` reader and writer (NumPy format versions 1.0, 2.0, 3.0).
//!
//! The reader accepts exactly: dtype `<f8`, `<f4`, `<u2` or `|u1`; `fortran_order: False`;
//! a shape tuple whose element count times the item size equals the payload length. It
//! refuses everything else with a message, checks the element count against the caller's
//! limit *before* allocating, and never panics. Decoding a `<f4` widens each value to f64,
//! which is exact.

use std::fmt;

const MAGIC: &[u8] = b"\x93NUMPY";
/// Largest header accepted (NumPy itself writes a few hundred bytes).
const MAX_HEADER: usize = 64 * 1024;

/// The element types this reader accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    F64,
    F32,
    U16,
    U8,
    /// `|i1`: written for cell maps, never accepted by [`parse`].
    I8,
}

impl Dtype {
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Dtype::F64 => 8,
            Dtype::F32 => 4,
            Dtype::U16 => 2,
            Dtype::U8 | Dtype::I8 => 1,
        }
    }
    /// The NumPy `descr` string.
    pub fn descr(self) -> &'static str {
        match self {
            Dtype::F64 => "<f8",
            Dtype::F32 => "<f4",
            Dtype::U16 => "<u2",
            Dtype::U8 => "|u1",
            Dtype::I8 => "|i1",
        }
    }
}

impl fmt::Display for Dtype {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.descr())
    }
}

/// Why a byte string is not an acceptable `.npy` file.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum NpyError {
    #[error("not a .npy file (bad magic string)")]
    Magic,
    #[error("unsupported .npy format version {0}.{1}")]
    Version(u8, u8),
    #[error("file truncated inside the header")]
    TruncatedHeader,
    #[error("malformed header: {0}")]
    Header(String),
    #[error("dtype '{0}' is refused: only '<f8' and '<f4' (values) or '<u2', '|u1' (indices), little-endian")]
    Dtype(String),
    #[error("fortran_order is True: only C-order arrays are accepted")]
    FortranOrder,
    #[error("shape {0:?} has {1} elements, over the limit of {2}")]
    TooLarge(Vec<u64>, String, u64),
    #[error("payload is {found} bytes, shape {shape:?} of {dtype} needs {expected}")]
    Length {
        shape: Vec<usize>,
        dtype: Dtype,
        expected: usize,
        found: usize,
    },
}

/// A parsed `.npy` file borrowing its payload.
#[derive(Debug, Clone)]
pub struct Npy<'a> {
    pub dtype: Dtype,
    pub shape: Vec<usize>,
    /// Little-endian payload, exactly `len() * dtype.size()` bytes.
    pub data: &'a [u8],
}

impl Npy<'_> {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.data.len() / self.dtype.size()
    }
    /// True when the array has no elements.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
    /// The values as f64 (exact for `<f8`, `<f4` and the integer dtypes).
    pub fn to_f64(&self) -> Vec<f64> {
        match self.dtype {
            Dtype::F64 => self
                .data
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect(),
            Dtype::F32 => self
                .data
                .chunks_exact(4)
                .map(|c| f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]])))
                .collect(),
            Dtype::U16 => self
                .data
                .chunks_exact(2)
                .map(|c| f64::from(u16::from_le_bytes([c[0], c[1]])))
                .collect(),
            Dtype::U8 => self.data.iter().map(|&b| f64::from(b)).collect(),
            Dtype::I8 => self
                .data
                .iter()
                .map(|&b| f64::from(i8::from_le_bytes([b])))
                .collect(),
        }
    }
    /// The values as u16 (`<u2` and `|u1` only; `None` for float dtypes).
    pub fn to_u16(&self) -> Option<Vec<u16>> {
        match self.dtype {
            Dtype::U16 => Some(
                self.data
                    .chunks_exact(2)
                    .map(|c| u16::from_le_bytes([c[0], c[1]]))
                    .collect(),
            ),
            Dtype::U8 => Some(self.data.iter().map(|&b| u16::from(b)).collect()),
            _ => None,
        }
    }
}

/// Parses `bytes` as a `.npy` file with at most `max_elements` elements.
pub fn parse(bytes: &[u8], max_elements: u64) -> Result<Npy<'_>, NpyError> {
    if bytes.len() < 8 || &bytes[..6] != MAGIC {
        return Err(NpyError::Magic);
    }
    let (major, minor) = (bytes[6], bytes[7]);
    let (header_len, start) = match major {
        1 => {
            let b = bytes.get(8..10).ok_or(NpyError::TruncatedHeader)?;
            (usize::from(u16::from_le_bytes([b[0], b[1]])), 10usize)
        }
        2 | 3 => {
            let b = bytes.get(8..12).ok_or(NpyError::TruncatedHeader)?;
            let n = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            (usize::try_from(n).unwrap_or(usize::MAX), 12usize)
        }
        _ => return Err(NpyError::Version(major, minor)),
    };
    if header_len > MAX_HEADER {
        return Err(NpyError::Header(format!(
            "header of {header_len} bytes is too long"
        )));
    }
    let end = start + header_len;
    let header = bytes.get(start..end).ok_or(NpyError::TruncatedHeader)?;
    let header = std::str::from_utf8(header)
        .map_err(|_| NpyError::Header("header is not valid text".into()))?;
    let dict = parse_dict(header)?;
    let dtype = match dict.descr.as_str() {
        "<f8" => Dtype::F64,
        "<f4" => Dtype::F32,
        "<u2" => Dtype::U16,
        "|u1" | "<u1" => Dtype::U8,
        other => return Err(NpyError::Dtype(other.to_string())),
    };
    if dict.fortran_order {
        return Err(NpyError::FortranOrder);
    }
    let mut count: u64 = 1;
    for &s in &dict.shape {
        count = count.checked_mul(s).ok_or_else(|| {
            NpyError::TooLarge(dict.shape.clone(), "more than 2^64".into(), max_elements)
        })?;
    }
    if count > max_elements {
        return Err(NpyError::TooLarge(
            dict.shape.clone(),
            count.to_string(),
            max_elements,
        ));
    }
    // count <= max_elements fits in usize on every supported target
    let count = usize::try_from(count).unwrap_or(usize::MAX);
    let shape: Vec<usize> = dict
        .shape
        .iter()
        .map(|&s| usize::try_from(s).unwrap_or(usize::MAX))
        .collect();
    let data = &bytes[end..];
    let expected = count.saturating_mul(dtype.size());
    if data.len() != expected {
        return Err(NpyError::Length {
            shape,
            dtype,
            expected,
            found: data.len(),
        });
    }
    Ok(Npy { dtype, shape, data })
}

struct Dict {
    descr: String,
    fortran_order: bool,
    shape: Vec<u64>,
}

/// Parses the Python dict literal `{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }`
/// (keys in any order, each exactly once, nothing else).
fn parse_dict(h: &str) -> Result<Dict, NpyError> {
    let bad = |m: &str| NpyError::Header(m.to_string());
    let body = h.trim_end_matches(['\n', ' ', '\0']).trim_start();
    let body = body
        .strip_prefix('{')
        .and_then(|b| b.trim_end().strip_suffix('}'))
        .ok_or_else(|| bad("not a dict literal"))?;
    let mut p = Cursor { s: body, i: 0 };
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    loop {
        p.ws();
        if p.done() {
            break;
        }
        let key = p.string().ok_or_else(|| bad("expected a quoted key"))?;
        p.ws();
        if !p.eat(':') {
            return Err(bad("expected ':' after a key"));
        }
        p.ws();
        match key.as_str() {
            "descr" if descr.is_none() => {
                descr = Some(p.string().ok_or_else(|| bad("descr is not a string"))?)
            }
            "fortran_order" if fortran.is_none() => {
                fortran = Some(if p.eat_word("True") {
                    true
                } else if p.eat_word("False") {
                    false
                } else {
                    return Err(bad("fortran_order is not True or False"));
                })
            }
            "shape" if shape.is_none() => {
                shape = Some(
                    p.tuple()
                        .ok_or_else(|| bad("shape is not a tuple of integers"))?,
                )
            }
            other => return Err(bad(&format!("unexpected or repeated key '{other}'"))),
        }
        p.ws();
        if !p.eat(',') {
            p.ws();
            if !p.done() {
                return Err(bad("expected ',' between entries"));
            }
        }
    }
    Ok(Dict {
        descr: descr.ok_or_else(|| bad("missing 'descr'"))?,
        fortran_order: fortran.ok_or_else(|| bad("missing 'fortran_order'"))?,
        shape: shape.ok_or_else(|| bad("missing 'shape'"))?,
    })
}

struct Cursor<'a> {
    s: &'a str,
    i: usize,
}

impl Cursor<'_> {
    fn rest(&self) -> &str {
        &self.s[self.i..]
    }
    fn done(&self) -> bool {
        self.i >= self.s.len()
    }
    fn ws(&mut self) {
        while self.rest().starts_with([' ', '\t', '\n']) {
            self.i += 1;
        }
    }
    fn eat(&mut self, c: char) -> bool {
        if self.rest().starts_with(c) {
            self.i += c.len_utf8();
            true
        } else {
            false
        }
    }
    fn eat_word(&mut self, w: &str) -> bool {
        if self.rest().starts_with(w) {
            self.i += w.len();
            true
        } else {
            false
        }
    }
    fn string(&mut self) -> Option<String> {
        let q = if self.eat('\'') {
            '\''
        } else if self.eat('"') {
            '"'
        } else {
            return None;
        };
        let end = self.rest().find(q)?;
        let out = self.rest()[..end].to_string();
        self.i += end + 1;
        Some(out)
    }
    fn tuple(&mut self) -> Option<Vec<u64>> {
        if !self.eat('(') {
            return None;
        }
        let mut out = Vec::new();
        loop {
            self.ws();
            if self.eat(')') {
                return Some(out);
            }
            let digits: String = self
                .rest()
                .chars()
                .take_while(|c| c.is_ascii_digit())
                .collect();
            if digits.is_empty() || digits.len() > 19 {
                return None;
            }
            self.i += digits.len();
            out.push(digits.parse().ok()?);
            self.ws();
            if !self.eat(',') {
                self.ws();
                if !self.eat(')') {
                    return None;
                }
                return Some(out);
            }
        }
    }
}

/// Encodes an array as `.npy` version 1.0 bytes (C order, little-endian).
pub fn encode(dtype: Dtype, shape: &[usize], payload: &[u8]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|s| s.to_string()).collect();
    let shape_txt = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut header = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {}, }}",
        dtype.descr(),
        shape_txt
    );
    // pad so that magic + 2 + 2 + header is a multiple of 64, ending in '\n'
    let total = MAGIC.len() + 2 + 2 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(
        &u16::try_from(header.len())
            .unwrap_or(u16::MAX)
            .to_le_bytes(),
    );
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(payload);
    out
}

/// Encodes f64 values as a `<f8` `.npy`.
pub fn encode_f64(shape: &[usize], values: &[f64]) -> Vec<u8> {
    let payload: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    encode(Dtype::F64, shape, &payload)
}

/// Encodes f32 values as a `<f4` `.npy`.
pub fn encode_f32(shape: &[usize], values: &[f32]) -> Vec<u8> {
    let payload: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    encode(Dtype::F32, shape, &payload)
}

/// Encodes u16 values as a `<u2` `.npy`.
pub fn encode_u16(shape: &[usize], values: &[u16]) -> Vec<u8> {
    let payload: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    encode(Dtype::U16, shape, &payload)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_f64() {
        let v = [1.0, -2.5, 3.25, 0.0, 1e-300, 7.0];
        let bytes = encode_f64(&[2, 3], &v);
        assert_eq!(
            (10 + u16::from_le_bytes([bytes[8], bytes[9]]) as usize) % 64,
            0
        );
        let n = parse(&bytes, 100).unwrap();
        assert_eq!(n.shape, vec![2, 3]);
        assert_eq!(n.dtype, Dtype::F64);
        assert_eq!(n.to_f64(), v.to_vec());
    }

    #[test]
    fn f32_widens_exactly() {
        let v = [0.1f32, -3.5];
        let n = encode_f32(&[2], &v);
        let p = parse(&n, 10).unwrap();
        assert_eq!(p.to_f64(), vec![f64::from(0.1f32), -3.5]);
    }

    /// A version-1.0 file with the given header text and payload.
    fn raw(header: &str, payload: &[u8]) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&[1, 0]);
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(payload);
        out
    }

    #[test]
    fn refusals() {
        let good = encode_f64(&[2, 2], &[1.0, 2.0, 3.0, 4.0]);
        assert!(matches!(
            parse(&good[..good.len() - 1], 10),
            Err(NpyError::Length { .. })
        ));
        assert!(matches!(parse(&good, 3), Err(NpyError::TooLarge(..))));
        let f = raw(
            "{'descr': '<f8', 'fortran_order': True, 'shape': (1,), }\n",
            &[0; 8],
        );
        assert!(matches!(parse(&f, 10), Err(NpyError::FortranOrder)));
        let be = raw(
            "{'descr': '>f8', 'fortran_order': False, 'shape': (1,), }\n",
            &[0; 8],
        );
        assert!(matches!(parse(&be, 10), Err(NpyError::Dtype(_))));
        let i8 = raw(
            "{'descr': '<i8', 'fortran_order': False, 'shape': (1,), }\n",
            &[0; 8],
        );
        assert!(matches!(parse(&i8, 10), Err(NpyError::Dtype(_))));
        assert!(matches!(parse(b"hello world", 10), Err(NpyError::Magic)));
        let big = raw("{'descr': '<f8', 'fortran_order': False, 'shape': (9999999999, 9999999999, 99999), }\n", &[]);
        assert!(matches!(parse(&big, u64::MAX), Err(NpyError::TooLarge(..))));
        let dup = raw(
            "{'descr': '<f8', 'descr': '<f8', 'fortran_order': False, 'shape': (1,), }\n",
            &[0; 8],
        );
        assert!(matches!(parse(&dup, 10), Err(NpyError::Header(_))));
        let scalar = raw(
            "{'descr': '<f8', 'fortran_order': False, 'shape': (), }\n",
            &[0; 8],
        );
        assert_eq!(parse(&scalar, 10).unwrap().shape, Vec::<usize>::new());
    }
}
