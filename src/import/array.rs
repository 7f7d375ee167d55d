//! Reads a foreign value array: `.npy` (numpy, hj_reachability through `np.save`,
//! OptimizedDP) with the `npyz` crate, and MATLAB `.mat` level 5 (v5, v7, compressed or
//! not; helperOC, ToolboxLS) with the `matfile` crate. The result is always C order
//! (the last index fastest), in the axis order the file's own indexing gives.

use crate::format::error::InputError;
use std::path::Path;

/// A real array read from a foreign file, converted to f64 in C order.
#[derive(Clone, Debug, PartialEq)]
pub struct ForeignArray {
    /// The array's shape in its own index order (`a[i0, i1, ...]` in numpy, `V(i1, i2, ...)`
    /// in MATLAB).
    pub shape: Vec<usize>,
    /// The entries in C order (f32 entries widened exactly).
    pub data: Vec<f64>,
    /// `float32` or `float64`.
    pub dtype: &'static str,
    /// The field the array came from, for error messages (`V` of a `.mat`, `array` of a
    /// `.npy`).
    pub field: String,
}

/// `PATH[:VAR]`: a `.mat` file may name its variable after a colon.
pub fn split_var(spec: &str) -> (&str, Option<&str>) {
    match spec.rsplit_once(':') {
        Some((path, var)) if path.to_ascii_lowercase().ends_with(".mat") && !var.contains('/') => {
            (path, Some(var))
        }
        _ => (spec, None),
    }
}

/// Reads `path` (`.npy` or `.mat` by its extension), refusing files above `max_bytes` before
/// reading them.
/// A `.mat`'s compressed variables may inflate to at most `max_inflated` bytes.
pub fn read(
    path: &Path,
    var: Option<&str>,
    max_bytes: u64,
    max_inflated: u64,
) -> Result<ForeignArray, InputError> {
    let meta = std::fs::metadata(path).map_err(|e| io_error(path, e))?;
    if meta.len() > max_bytes {
        return Err(InputError::new(
            "",
            crate::format::error::InputErrorKind::Limit(format!(
                "{} bytes, above --max-bytes {max_bytes}",
                meta.len()
            )),
        )
        .in_file(path));
    }
    let bytes = std::fs::read(path).map_err(|e| io_error(path, e))?;
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let read = match ext.as_str() {
        "npy" => match var {
            Some(v) => Err(InputError::invalid(
                "",
                format!("a .npy file holds one array: drop the `:{v}`"),
            )),
            None => read_npy(&bytes),
        },
        "mat" => read_mat(&bytes, var, max_inflated),
        _ => Err(InputError::invalid(
            "",
            "expected a .npy or .mat file (by its extension)",
        )),
    };
    read.map_err(|e| e.in_file(path))
}

fn io_error(path: &Path, e: std::io::Error) -> InputError {
    InputError::new("", crate::format::error::InputErrorKind::Io(e.to_string())).in_file(path)
}

/// What npyz's header parser (a pest grammar, slow on long runs of digits: a fuzzer input
/// kept it busy for minutes) is given: a header of at most 4096 bytes, in the characters of a
/// numpy dict literal, with one tuple and no digit run longer than 20 (2^64 has 20 digits).
fn plain_header(bytes: &[u8]) -> Result<(), InputError> {
    let bad = |m: &str| InputError::invalid("header", format!("not a numpy header: {m}"));
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad("no magic string"));
    }
    let (len, start) = match bytes[6] {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 if bytes.len() >= 12 => {
            let n = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
            (usize::try_from(n).unwrap_or(usize::MAX), 12)
        }
        _ => return Err(bad("an unknown version")),
    };
    if len > 4096 {
        return Err(bad("longer than 4096 bytes"));
    }
    let header = bytes
        .get(start..start + len)
        .ok_or_else(|| bad("cut short"))?;
    let allowed = |c: u8| c.is_ascii_alphanumeric() || b" '_:,(){}<>|=.\n".contains(&c);
    if !header.iter().all(|&c| allowed(c)) {
        return Err(bad("a character a numpy dict does not have"));
    }
    let count = |c: u8| header.iter().filter(|&&x| x == c).count();
    if count(b'(') > 1 || count(b')') > 1 || count(b'{') > 1 || count(b'}') > 1 {
        return Err(bad("more than one tuple or dict"));
    }
    let longest = header
        .split(|c| !c.is_ascii_digit())
        .map(<[u8]>::len)
        .max()
        .unwrap_or(0);
    if longest > 20 {
        return Err(bad("a number of more than 20 digits"));
    }
    Ok(())
}

/// A `.npy` array of `<f4`, `<f8`, `>f4` or `>f8`, in C or Fortran order.
pub fn read_npy(bytes: &[u8]) -> Result<ForeignArray, InputError> {
    plain_header(bytes)?;
    // npyz multiplies the header's shape unchecked (a panic under overflow checks)
    let file = quietly(|| npyz::NpyFile::new(bytes))
        .ok_or_else(|| InputError::invalid("header.shape", "the element count overflows"))?
        .map_err(|e| InputError::invalid("header", format!("not a readable .npy file: {e}")))?;
    let shape: Vec<usize> = file
        .shape()
        .iter()
        .map(|&s| usize::try_from(s))
        .collect::<Result<_, _>>()
        .map_err(|_| InputError::invalid("header.shape", "an axis too long for this machine"))?;
    let fortran = file.order() == npyz::Order::Fortran;
    let descr = file.dtype().descr();
    let descr = descr.trim_matches('\'');
    let (item, dtype) = match descr {
        "<f8" | ">f8" => (8, "float64"),
        "<f4" | ">f4" => (4, "float32"),
        other => {
            return Err(InputError::invalid(
                "header.descr",
                format!("dtype `{other}`: a value grid must be float32 or float64"),
            ))
        }
    };
    // the header's shape must fit in the bytes present before anything is allocated for it
    let fits = shape
        .iter()
        .try_fold(1usize, |a, &s| a.checked_mul(s))
        .and_then(|n| n.checked_mul(item))
        .is_some_and(|need| need <= bytes.len());
    if !fits {
        return Err(InputError::invalid(
            "header.shape",
            format!(
                "shape {shape:?} needs more data than the file's {} bytes",
                bytes.len()
            ),
        ));
    }
    let data = if item == 8 {
        file.into_vec::<f64>()
    } else {
        file.into_vec::<f32>()
            .map(|v| v.into_iter().map(f64::from).collect())
    };
    let data = data.map_err(|e| InputError::invalid("data", format!("cannot read: {e}")))?;
    let expected: usize = shape.iter().product();
    if data.len() != expected {
        return Err(InputError::invalid(
            "data",
            format!("{} entries for shape {shape:?}", data.len()),
        ));
    }
    let data = if fortran {
        column_to_row_major(&shape, &data)
    } else {
        data
    };
    Ok(ForeignArray {
        shape,
        data,
        dtype,
        field: "array".into(),
    })
}

/// The MAT-file level 5 header: 116 bytes of text, 8 of subsystem offset, the version
/// (0x0100 for v5/v7, 0x0200 for v7.3, which is HDF5) and the endian indicator.
fn mat_version(bytes: &[u8]) -> Result<(), InputError> {
    if bytes.len() < 128 || !bytes.starts_with(b"MATLAB") {
        return Err(InputError::invalid(
            "header",
            "not a MAT-file level 5 (v5/v7): MATLAB v4 files are not read; save with `save(file, 'V', '-v7')`",
        ));
    }
    let version = match &bytes[126..128] {
        b"IM" => u16::from_le_bytes([bytes[124], bytes[125]]),
        b"MI" => u16::from_be_bytes([bytes[124], bytes[125]]),
        _ => return Err(InputError::invalid("header", "no endian indicator")),
    };
    match version {
        0x0100 => Ok(()),
        0x0200 => Err(InputError::invalid(
            "header",
            "a MATLAB v7.3 (HDF5) file: not read (the well-kept HDF5 crates bind the C HDF5 library, which hjrl does not link); save with `save(file, 'V', '-v7')` or write a .npy",
        )),
        v => Err(InputError::invalid("header", format!("MAT-file version {v:#06x}"))),
    }
}

/// A real numeric variable of a level 5 `.mat` (the only one, or `var`).
pub fn read_mat(
    bytes: &[u8],
    var: Option<&str>,
    max_inflated: u64,
) -> Result<ForeignArray, InputError> {
    mat_version(bytes)?;
    check_inflated(bytes, max_inflated)?;
    let file = parse_mat_quietly(bytes)?;
    let names: Vec<&str> = file.arrays().iter().map(|a| a.name()).collect();
    let array = match var {
        Some(v) => file.find_by_name(v).ok_or_else(|| {
            InputError::invalid(
                v,
                format!("no numeric variable `{v}` in the file (it has: {names:?})"),
            )
        })?,
        None => match file.arrays().as_slice() {
            [one] => one,
            _ => {
                return Err(InputError::invalid(
                    "",
                    format!("name the variable (`FILE.mat:VAR`): the file has {names:?}"),
                ))
            }
        },
    };
    let field = array.name().to_string();
    let (data, dtype) = match array.data() {
        matfile::NumericData::Double { real, imag: None } => (real.clone(), "float64"),
        matfile::NumericData::Single { real, imag: None } => {
            (real.iter().map(|&x| f64::from(x)).collect(), "float32")
        }
        matfile::NumericData::Double { .. } | matfile::NumericData::Single { .. } => {
            return Err(InputError::invalid(&field, "a complex array"))
        }
        _ => {
            return Err(InputError::invalid(
                &field,
                "an integer array: a value grid must be single or double",
            ))
        }
    };
    let shape = array.size().clone();
    // matfile reads the dimensions as i32 and casts them: a negative one becomes huge
    let count = shape
        .iter()
        .filter(|&&d| d <= i32::MAX as usize)
        .try_fold(1usize, |a, &d| a.checked_mul(d));
    if count.is_none() || shape.iter().any(|&d| d > i32::MAX as usize) {
        return Err(InputError::invalid(
            &field,
            format!("size {shape:?}: an invalid dimension"),
        ));
    }
    if Some(data.len()) != count {
        return Err(InputError::invalid(
            &field,
            format!("{} entries for size {shape:?}", data.len()),
        ));
    }
    Ok(ForeignArray {
        data: column_to_row_major(&shape, &data),
        shape,
        dtype,
        field,
    })
}

/// `f()`, or `None` when it panics (the panic's message kept off the terminal): npyz and
/// matfile are not written against hostile input.
fn quietly<T>(f: impl FnOnce() -> T + std::panic::UnwindSafe) -> Option<T> {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let out = std::panic::catch_unwind(f).ok();
    std::panic::set_hook(hook);
    out
}

/// Refuses a `.mat` whose compressed elements inflate to more than `max_inflated` bytes,
/// before `matfile` inflates them without a bound: each top-level element is a tag (type,
/// byte count) and its data; type 15 is a zlib stream.
fn check_inflated(bytes: &[u8], max_inflated: u64) -> Result<(), InputError> {
    use std::io::Read;
    let big = &bytes[126..128] == b"MI";
    let word = |b: &[u8]| {
        let w = [b[0], b[1], b[2], b[3]];
        if big {
            u32::from_be_bytes(w)
        } else {
            u32::from_le_bytes(w)
        }
    };
    let mut at = 128usize;
    let mut total = 0u64;
    while at + 8 <= bytes.len() {
        let (kind, len) = (word(&bytes[at..]), word(&bytes[at + 4..]) as usize);
        let end = (at + 8).saturating_add(len).min(bytes.len());
        if kind == 15 {
            let mut z = flate2::read::ZlibDecoder::new(&bytes[at + 8..end]);
            let budget = max_inflated.saturating_sub(total) + 1;
            total += std::io::copy(&mut z.by_ref().take(budget), &mut std::io::sink()).unwrap_or(0);
            if total > max_inflated {
                return Err(InputError::new(
                    "",
                    crate::format::error::InputErrorKind::Limit(format!(
                        "the compressed variables inflate to more than {max_inflated} bytes"
                    )),
                ));
            }
        }
        // elements are padded to 8 bytes (compressed ones are not)
        at = if kind == 15 {
            end
        } else {
            (at + 8).saturating_add(len.div_ceil(8) * 8)
        };
    }
    Ok(())
}

fn parse_mat_quietly(bytes: &[u8]) -> Result<matfile::MatFile, InputError> {
    match quietly(|| matfile::MatFile::parse(bytes)) {
        Some(Ok(f)) => Ok(f),
        Some(Err(e)) => Err(InputError::invalid(
            "",
            format!("not a readable MAT-file: {e}"),
        )),
        None => Err(InputError::invalid(
            "",
            "not a readable MAT-file (its parser gave up on the bytes)",
        )),
    }
}

/// Column-major (first index fastest) data of `shape` rearranged to C order.
pub fn column_to_row_major(shape: &[usize], data: &[f64]) -> Vec<f64> {
    let n = shape.len();
    let mut col_strides = vec![1usize; n];
    for k in 1..n {
        col_strides[k] = col_strides[k - 1] * shape[k - 1];
    }
    let mut out = Vec::with_capacity(data.len());
    let mut idx = vec![0usize; n];
    for _ in 0..data.len() {
        let at: usize = idx.iter().zip(&col_strides).map(|(i, s)| i * s).sum();
        out.push(data[at]);
        // next C-order index: the last axis fastest
        for k in (0..n).rev() {
            idx[k] += 1;
            if idx[k] < shape[k] {
                break;
            }
            idx[k] = 0;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_major_becomes_row_major() {
        // a[i][j] = 10 i + j for shape [2, 3]; column-major lists a[0][0], a[1][0], a[0][1], ...
        let col = [0.0, 10.0, 1.0, 11.0, 2.0, 12.0];
        assert_eq!(
            column_to_row_major(&[2, 3], &col),
            vec![0.0, 1.0, 2.0, 10.0, 11.0, 12.0]
        );
        // 3-D: a[i][j][k] = 100 i + 10 j + k, shape [2, 2, 2]
        let col3: Vec<f64> = (0..8)
            .map(|f| {
                let (i, j, k) = (f % 2, (f / 2) % 2, f / 4);
                (100 * i + 10 * j + k) as f64
            })
            .collect();
        assert_eq!(
            column_to_row_major(&[2, 2, 2], &col3),
            vec![0.0, 1.0, 10.0, 11.0, 100.0, 101.0, 110.0, 111.0]
        );
    }

    #[test]
    fn mat_variables_follow_a_colon() {
        assert_eq!(split_var("v.mat:V"), ("v.mat", Some("V")));
        assert_eq!(split_var("dir/v.MAT:data"), ("dir/v.MAT", Some("data")));
        assert_eq!(split_var("v.npy"), ("v.npy", None));
        assert_eq!(split_var("c:/x.npy"), ("c:/x.npy", None));
        assert_eq!(split_var("v.mat"), ("v.mat", None));
    }

    #[test]
    fn npy_orders_and_dtypes() {
        use crate::format::npy;
        let c = npy::encode_f32(&[2, 3], &[0.0, 1.0, 2.0, 10.0, 11.0, 12.0]);
        let a = read_npy(&c).unwrap();
        assert_eq!((a.shape.clone(), a.dtype), (vec![2, 3], "float32"));
        assert_eq!(a.data, vec![0.0, 1.0, 2.0, 10.0, 11.0, 12.0]);
        // the same array in Fortran order
        let mut f = npy::encode_f64(&[2, 3], &[0.0, 10.0, 1.0, 11.0, 2.0, 12.0]);
        let key = b"'fortran_order': False";
        let at = f.windows(key.len()).position(|w| w == key).unwrap();
        f.splice(at..at + 22, b"'fortran_order': True ".iter().copied());
        let a = read_npy(&f).unwrap();
        assert_eq!(a.data, vec![0.0, 1.0, 2.0, 10.0, 11.0, 12.0]);
        let ints = npy::encode_u16(&[2], &[1, 2]);
        let e = read_npy(&ints).unwrap_err();
        assert_eq!(e.field, "header.descr", "{e}");
    }

    #[test]
    fn npy_shapes_that_overflow_are_errors() {
        let dict =
            "{'descr': '<f8', 'fortran_order': False, 'shape': (4294967296, 4294967296, 2), }";
        let mut header = format!("{dict:<117}\n").into_bytes();
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(header.len() as u16).to_le_bytes());
        b.append(&mut header);
        b.extend_from_slice(&[0; 16]);
        let e = read_npy(&b).unwrap_err();
        assert!(e.field.starts_with("header"), "{e}");
    }

    #[test]
    fn mat_headers_are_checked() {
        let mut v73 = vec![b' '; 128];
        v73[..19].copy_from_slice(b"MATLAB 7.3 MAT-file");
        v73[124..126].copy_from_slice(&0x0200u16.to_le_bytes());
        v73[126..128].copy_from_slice(b"IM");
        let e = read_mat(&v73, None, 1 << 20).unwrap_err();
        assert!(e.to_string().contains("v7.3"), "{e}");
        assert!(read_mat(b"not a mat file", None, 1 << 20).is_err());
        // a valid header with garbage after it: an error, not a panic
        let mut junk = v73.clone();
        junk[124..126].copy_from_slice(&0x0100u16.to_le_bytes());
        junk.extend_from_slice(&[0xff; 64]);
        assert!(read_mat(&junk, None, 1 << 20).is_err());
    }
}
