//! UNTRUSTED: `hjrl check`, the trusted checker (`hjrl_check::cli`, the same arguments as
//! `hjrl-verify`) run with what the trusted crate does not link: the pictures of `--plot`
//! and `--hjb-plot`, drawn from the report after the verdict.

use crate::format::error::{InputError, InputErrorKind};
use crate::format::limits::Limits;
use crate::verify;
use hjrl_check::cli::{self, Args};
use std::path::Path;
use std::process::ExitCode;

/// Runs the checker with the pictures.
pub fn run(args: &Args) -> ExitCode {
    let draw = |a: &Args, r: &verify::Report, limits: &Limits| -> Result<(), InputError> {
        if let Some(path) = &a.plot {
            plot_cells(path, &a.cert, r, limits, a.slice.as_deref())?;
        }
        if let Some(path) = &a.hjb_plot {
            plot_hjb(path, &a.cert, r, limits)?;
        }
        Ok(())
    };
    let extras = cli::Extras { draw: Some(&draw) };
    cli::run(args, &extras)
}

/// A parsed `--slice`: the drawn axes and the fixed cell index of every axis.
struct Slice {
    x: usize,
    y: usize,
    fixed: Vec<usize>,
}

/// Parses `--slice` for cell shape `shape` (default: axes 0 and 1, middle cells).
fn parse_slice(spec: Option<&str>, shape: &[usize]) -> Result<Slice, String> {
    let d = shape.len();
    let Some(spec) = spec else {
        if d < 2 {
            return Err(format!("--plot needs at least 2 dimensions, not {d}"));
        }
        return Ok(Slice {
            x: 0,
            y: 1,
            fixed: shape.iter().map(|&n| n / 2).collect(),
        });
    };
    let parts: Vec<&str> = spec.split(',').map(str::trim).collect();
    if parts.len() != d {
        return Err(format!(
            "`{spec}` has {} entries, the certificate has {d} axes",
            parts.len()
        ));
    }
    let (mut x, mut y, mut fixed) = (None, None, vec![0; d]);
    for (k, part) in parts.iter().enumerate() {
        match *part {
            "x" if x.is_none() => x = Some(k),
            "y" if y.is_none() => y = Some(k),
            "x" | "y" => return Err(format!("`{spec}`: `{part}` appears twice")),
            _ => {
                let i: usize = part.parse().map_err(|_| {
                    format!("`{spec}`: entry {k} is `{part}`, not x, y or a cell index")
                })?;
                if i >= shape[k] {
                    return Err(format!(
                        "`{spec}`: cell index {i} on axis {k}, which has {} cells",
                        shape[k]
                    ));
                }
                fixed[k] = i;
            }
        }
    }
    match (x, y) {
        (Some(x), Some(y)) => Ok(Slice { x, y, fixed }),
        _ => Err(format!("`{spec}` must name one axis x and one axis y")),
    }
}

/// `--hjb-plot`: the proved per-cell bounds of `hjb_residual` (2D networks) as a heat map of
/// log10 (drawing only, after the verdict).
pub fn plot_hjb(
    path: &Path,
    cert: &Path,
    r: &verify::Report,
    limits: &Limits,
) -> Result<(), InputError> {
    let fail =
        |msg: String| InputError::new("--hjb-plot", InputErrorKind::Invalid(msg)).in_file(path);
    let Some((shape, bounds)) = &r.hjb_cells else {
        return Err(fail("no hjb_residual was computed (a network value with the travel cost and an infinite horizon is needed)".into()));
    };
    if shape.len() != 2 {
        return Err(fail(format!(
            "the heat map needs a 2D problem, not {}D",
            shape.len()
        )));
    }
    let (_, model, _) = verify::checks::integrity::read_certificate(cert, limits)?;
    let ext = |k: usize| {
        use num_traits::ToPrimitive;
        (
            model.axes[k].lo.to_f64().unwrap_or(0.0),
            model.axes[k].hi.to_f64().unwrap_or(1.0),
        )
    };
    let ((x0, x1), (y0, y1)) = (ext(0), ext(1));
    let logs: Vec<f64> = bounds.iter().map(|b| b.max(1e-300).log10()).collect();
    crate::experiment::plot::heatmap(
        path,
        "hjb_residual: proved log10 bound per cell",
        (shape[0], shape[1]),
        &logs,
        (x0, x1, y0, y1),
        ("x0", "x1"),
        &[],
    )
    .map_err(|e| fail(format!("cannot draw: {e}")))
}

/// `--plot`: the cell verdicts of a 2D certificate (or a 2D slice, `--slice`) as a PNG
/// (drawing only, after the verdict; the picture code is untrusted and cannot change a
/// check).
pub fn plot_cells(
    path: &Path,
    cert: &Path,
    r: &verify::Report,
    limits: &Limits,
    slice: Option<&str>,
) -> Result<(), InputError> {
    let fail = |msg: String| InputError::new("--plot", InputErrorKind::Invalid(msg)).in_file(path);
    let Some((shape, classes)) = &r.cells else {
        return Err(fail(
            "no cells were classified (the certificate makes no sign claim, or its hints.sign is missing or malformed: see the sign row)".into(),
        ));
    };
    let sl = parse_slice(slice, shape)
        .map_err(|m| InputError::new("--slice", InputErrorKind::Invalid(m)))?;
    let (_, problem, _) = crate::verify::checks::integrity::read_certificate(cert, limits)?;
    let bound = |q: &num_rational::BigRational| num_traits::ToPrimitive::to_f64(q).unwrap_or(0.0);
    let (ax, ay) = (&problem.axes[sl.x], &problem.axes[sl.y]);
    let extent = (bound(&ax.lo), bound(&ax.hi), bound(&ay.lo), bound(&ay.hi));
    // C-order strides of the cell array
    let mut strides = vec![1usize; shape.len()];
    for k in (0..shape.len().saturating_sub(1)).rev() {
        strides[k] = strides[k + 1] * shape[k + 1];
    }
    let base: usize = (0..shape.len())
        .filter(|&k| k != sl.x && k != sl.y)
        .map(|k| sl.fixed[k] * strides[k])
        .sum();
    let (nx, ny) = (shape[sl.x], shape[sl.y]);
    let mut plane = Vec::with_capacity(nx * ny);
    for i in 0..nx {
        for j in 0..ny {
            let flat = base + i * strides[sl.x] + j * strides[sl.y];
            plane.push(classes.get(flat).copied().unwrap_or(0));
        }
    }
    let on_slice = |cell: &[usize]| {
        (0..shape.len()).all(|k| k == sl.x || k == sl.y || cell.get(k) == Some(&sl.fixed[k]))
    };
    let mut mismatched: Vec<(usize, usize)> = r
        .to_wire()
        .checks
        .iter()
        .filter_map(|c| c.mismatches.as_ref())
        .flatten()
        .filter(|m| on_slice(&m.cell))
        .filter_map(|m| Some((*m.cell.get(sl.x)?, *m.cell.get(sl.y)?)))
        .collect();
    mismatched.dedup();
    let what = if shape.len() == 2 {
        String::new()
    } else {
        let spec: Vec<String> = (0..shape.len())
            .map(|k| match k {
                k if k == sl.x => "x".to_string(),
                k if k == sl.y => "y".to_string(),
                k => sl.fixed[k].to_string(),
            })
            .collect();
        format!(" (slice {})", spec.join(","))
    };
    let title = format!("hjrl-verify cell verdicts: {}{what}", cert.display());
    crate::experiment::plot::cell_map(path, &title, (nx, ny), &plane, extent, &mismatched)
        .map_err(|e| fail(e.to_string()))
}
