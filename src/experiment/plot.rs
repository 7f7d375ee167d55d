//! PNG pictures (plotters): heatmaps with a colour bar, histograms, cell-verdict maps.
//!
//! Text needs a font: DejaVu Sans is loaded at run time from the system (Debian's
//! `fonts-dejavu-core`, on this project's machines) or from `$HJRL_FONT`.

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

/// Registers the sans-serif font once; an error names the path it tried.
pub fn init_font() -> anyhow::Result<()> {
    let path = std::env::var("HJRL_FONT")
        .unwrap_or_else(|_| "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf".to_string());
    let bytes = std::fs::read(&path).map_err(|e| {
        anyhow::anyhow!(
            "cannot read the font {path} ({e}); install fonts-dejavu-core or set HJRL_FONT"
        )
    })?;
    let mut result = Ok(());
    FONT.call_once(|| {
        let leaked: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        if register_font("sans-serif", FontStyle::Normal, leaked).is_err() {
            result = Err(anyhow::anyhow!("{path} is not a usable TrueType font"));
        }
    });
    result
}

/// A blue (low) - white - red (high) ramp over [lo, hi], white at 0 when lo < 0 < hi.
fn diverging(v: f64, lo: f64, hi: f64) -> RGBColor {
    let mix = |a: (f64, f64, f64), b: (f64, f64, f64), t: f64| {
        let t = t.clamp(0.0, 1.0);
        RGBColor(
            (255.0 * (a.0 + (b.0 - a.0) * t)) as u8,
            (255.0 * (a.1 + (b.1 - a.1) * t)) as u8,
            (255.0 * (a.2 + (b.2 - a.2) * t)) as u8,
        )
    };
    let (blue, white, red) = ((0.1, 0.2, 0.7), (1.0, 1.0, 1.0), (0.75, 0.1, 0.1));
    if lo < 0.0 && hi > 0.0 {
        if v < 0.0 {
            mix(blue, white, 1.0 - v / lo)
        } else {
            mix(white, red, v / hi)
        }
    } else if hi <= 0.0 && lo < 0.0 {
        // nonpositive data (travel cost): white at 0, blue at the minimum
        mix(blue, white, 1.0 - v / lo)
    } else if lo >= 0.0 && hi > 0.0 {
        mix(white, red, v / hi)
    } else if hi > lo {
        mix(blue, red, (v - lo) / (hi - lo))
    } else {
        RGBColor(128, 128, 128)
    }
}

/// The zero level of a plane of `n.0 x n.1` node values (row-major, `at(i, j)`) drawn as the
/// centers of its cells whose four vertices have both signs (< 0 and >= 0), in the plot's
/// coordinates `extent` = (x_lo, x_hi, y_lo, y_hi).
pub fn zero_contour(
    n: (usize, usize),
    extent: (f64, f64, f64, f64),
    at: impl Fn(usize, usize) -> f64,
) -> Vec<(f64, f64)> {
    let (nx, ny) = n;
    if nx < 2 || ny < 2 {
        return Vec::new();
    }
    let (hx, hy) = (
        (extent.1 - extent.0) / (nx - 1) as f64,
        (extent.3 - extent.2) / (ny - 1) as f64,
    );
    (0..nx - 1)
        .flat_map(|i| (0..ny - 1).map(move |j| (i, j)))
        .filter(|&(i, j)| {
            let neg = [(0, 0), (1, 0), (0, 1), (1, 1)]
                .iter()
                .filter(|(a, b)| at(i + a, j + b) < 0.0)
                .count();
            neg > 0 && neg < 4
        })
        .map(|(i, j)| {
            (
                extent.0 + (i as f64 + 0.5) * hx,
                extent.2 + (j as f64 + 0.5) * hy,
            )
        })
        .collect()
}

/// A heatmap of a 2D grid (values[i * ny + j] at x_i, y_j) with a colour bar; `marks` are
/// points drawn in black on top (e.g. a zero-level contour).
#[allow(clippy::too_many_arguments)]
pub fn heatmap(
    path: &Path,
    title: &str,
    (nx, ny): (usize, usize),
    values: &[f64],
    (x0, x1, y0, y1): (f64, f64, f64, f64),
    labels: (&str, &str),
    marks: &[(f64, f64)],
) -> anyhow::Result<()> {
    init_font()?;
    let root = BitMapBackend::new(path, (900, 720)).into_drawing_area();
    root.fill(&WHITE)?;
    let (main, bar) = root.split_horizontally(780);
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let mut chart = ChartBuilder::on(&main)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(labels.0)
        .y_desc(labels.1)
        .disable_mesh()
        .draw()?;
    // at most 300 blocks per axis
    let sx = nx.div_ceil(300).max(1);
    let sy = ny.div_ceil(300).max(1);
    let (hx, hy) = ((x1 - x0) / (nx - 1) as f64, (y1 - y0) / (ny - 1) as f64);
    let mut rects = Vec::new();
    for i in (0..nx).step_by(sx) {
        for j in (0..ny).step_by(sy) {
            let v = values[i * ny + j];
            let (cx, cy) = (x0 + i as f64 * hx, y0 + j as f64 * hy);
            rects.push(Rectangle::new(
                [
                    (cx - hx * sx as f64 / 2.0, cy - hy * sy as f64 / 2.0),
                    (cx + hx * sx as f64 / 2.0, cy + hy * sy as f64 / 2.0),
                ],
                diverging(v, lo, hi).filled(),
            ));
        }
    }
    chart.draw_series(rects)?;
    chart.draw_series(
        marks
            .iter()
            .map(|&(x, y)| Circle::new((x, y), 1, BLACK.filled())),
    )?;
    // colour bar
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(40)
        .margin_bottom(50)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, lo..hi.max(lo + 1e-300))?;
    cb.configure_mesh()
        .disable_x_axis()
        .disable_mesh()
        .y_label_style(("sans-serif", 14))
        .y_label_formatter(&|v| format!("{v:.3}"))
        .draw()?;
    let steps = 200;
    cb.draw_series((0..steps).map(|k| {
        let a = lo + (hi - lo) * k as f64 / steps as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / steps as f64;
        Rectangle::new([(0.0, a), (1.0, b)], diverging(a, lo, hi).filled())
    }))?;
    root.present()?;
    Ok(())
}

/// A histogram of `values` with `bins` bins.
pub fn histogram(
    path: &Path,
    title: &str,
    values: &[f64],
    bins: usize,
    xlabel: &str,
) -> anyhow::Result<()> {
    init_font()?;
    let root = BitMapBackend::new(path, (800, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if values.is_empty() {
        (0.0, 1.0)
    } else if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, lo + 0.5)
    };
    let mut counts = vec![0u64; bins];
    for &v in values {
        let k = (((v - lo) / (hi - lo)) * bins as f64) as usize;
        counts[k.min(bins - 1)] += 1;
    }
    let top = counts.iter().copied().max().unwrap_or(1).max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(lo..hi, 0u64..top + top / 10 + 1)?;
    chart
        .configure_mesh()
        .x_desc(xlabel)
        .y_desc("nodes")
        .draw()?;
    let w = (hi - lo) / bins as f64;
    chart.draw_series(counts.iter().enumerate().map(|(k, &c)| {
        let a = lo + k as f64 * w;
        Rectangle::new([(a, 0), (a + w, c)], RGBColor(60, 90, 170).filled())
    }))?;
    root.present()?;
    Ok(())
}

/// The 2D cells listed as mismatched by a report's `sign` check.
pub fn mismatched_cells(r: &crate::format::report_v1::Report) -> Vec<(usize, usize)> {
    let mut v: Vec<(usize, usize)> = r
        .checks
        .iter()
        .filter_map(|c| c.mismatches.as_ref())
        .flatten()
        .filter_map(|m| Some((*m.cell.first()?, *m.cell.get(1)?)))
        .collect();
    v.dedup();
    v
}

/// The checker's cell verdicts (0 undecided, 1 inside, 2 outside, 3 mixed) with a legend.
pub fn cell_map(
    path: &Path,
    title: &str,
    (cx, cy): (usize, usize),
    classes: &[i8],
    (x0, x1, y0, y1): (f64, f64, f64, f64),
    mismatched: &[(usize, usize)],
) -> anyhow::Result<()> {
    init_font()?;
    let root = BitMapBackend::new(path, (800, 760)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc("x1")
        .y_desc("x2")
        .disable_mesh()
        .draw()?;
    let colour = |c: i8| match c {
        1 => RGBColor(40, 90, 200),
        2 => RGBColor(235, 235, 235),
        3 => RGBColor(250, 170, 40),
        _ => RGBColor(230, 40, 40),
    };
    let (hx, hy) = ((x1 - x0) / cx as f64, (y1 - y0) / cy as f64);
    let mut rects = Vec::new();
    for i in 0..cx {
        for j in 0..cy {
            let c = classes[i * cy + j];
            if c == 2 {
                continue; // the background stands for outside
            }
            let (a, b) = (x0 + i as f64 * hx, y0 + j as f64 * hy);
            rects.push(Rectangle::new(
                [(a, b), (a + hx, b + hy)],
                colour(c).filled(),
            ));
        }
    }
    chart.plotting_area().fill(&colour(2))?;
    chart.draw_series(rects)?;
    chart.draw_series(mismatched.iter().map(|&(i, j)| {
        let (a, b) = (x0 + (i as f64 + 0.5) * hx, y0 + (j as f64 + 0.5) * hy);
        Circle::new((a, b), 1, BLACK.filled())
    }))?;
    for (k, c) in [1, 2, 3, 0].iter().enumerate() {
        let top = y1 - (0.05 + 0.05 * k as f64) * (y1 - y0);
        chart.draw_series(std::iter::once(Rectangle::new(
            [
                (x0 + 0.02 * (x1 - x0), top),
                (x0 + 0.05 * (x1 - x0), top - 0.03 * (y1 - y0)),
            ],
            ShapeStyle::from(&colour(*c)).filled(),
        )))?;
    }
    chart.draw_series(std::iter::once(Text::new(
        "black dots: mismatched cells",
        (x0 + 0.02 * (x1 - x0), y0 + 0.03 * (y1 - y0)),
        ("sans-serif", 14),
    )))?;
    for (k, name) in ["inside", "outside", "mixed", "undecided"]
        .iter()
        .enumerate()
    {
        chart.draw_series(std::iter::once(Text::new(
            name.to_string(),
            (
                x0 + 0.06 * (x1 - x0),
                y1 - (0.075 + 0.05 * k as f64) * (y1 - y0),
            ),
            ("sans-serif", 14),
        )))?;
    }
    root.present()?;
    Ok(())
}

/// Curves y(x) on a log10 y axis (training losses), one colour per series, with a legend.
pub fn loss_curves(
    path: &Path,
    title: &str,
    series: &[(&str, Vec<(f64, f64)>)],
) -> anyhow::Result<()> {
    let named: Vec<(String, Vec<(f64, f64)>)> = series
        .iter()
        .map(|(n, s)| (n.to_string(), s.clone()))
        .collect();
    curves(path, title, ("iteration", "log10 loss"), false, &named)
}

/// Curves on log10-log10 axes (cost against size), one colour per series, with a legend.
pub fn loglog(
    path: &Path,
    title: &str,
    labels: (&str, &str),
    series: &[(String, Vec<(f64, f64)>)],
) -> anyhow::Result<()> {
    curves(
        path,
        title,
        (&format!("log10 {}", labels.0), labels.1),
        true,
        series,
    )
}

/// Curves y(x) on a log10 y axis, and a log10 x axis when `log_x`; points with y <= 0 (or
/// x <= 0 on a log axis) are left out.
fn curves(
    path: &Path,
    title: &str,
    (x_desc, y_desc): (&str, &str),
    log_x: bool,
    series: &[(String, Vec<(f64, f64)>)],
) -> anyhow::Result<()> {
    init_font()?;
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let tx = |x: f64| if log_x { x.log10() } else { x };
    let keep = |p: &&(f64, f64)| p.1 > 0.0 && p.1.is_finite() && (!log_x || p.0 > 0.0);
    let (mut x0, mut x1) = (
        if log_x { f64::INFINITY } else { 0.0 },
        if log_x { f64::NEG_INFINITY } else { 1.0 },
    );
    let (mut ylo, mut yhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in series.iter().flat_map(|(_, s)| s.iter()).filter(keep) {
        x0 = x0.min(tx(p.0));
        x1 = x1.max(tx(p.0));
        ylo = ylo.min(p.1.log10());
        yhi = yhi.max(p.1.log10());
    }
    if !ylo.is_finite() {
        (ylo, yhi) = (-1.0, 0.0);
    }
    if x0.partial_cmp(&x1) != Some(std::cmp::Ordering::Less) {
        (x0, x1) = (x0.min(0.0), x0.max(0.0) + 1.0);
    }
    let (ylo, yhi) = (ylo.floor(), yhi.ceil().max(ylo.floor() + 1.0));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, ylo..yhi)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()?;
    let colours = [
        RGBColor(200, 60, 40),
        RGBColor(40, 90, 200),
        RGBColor(40, 150, 60),
        RGBColor(150, 60, 170),
        RGBColor(220, 140, 20),
        RGBColor(20, 160, 170),
        RGBColor(120, 120, 120),
        RGBColor(180, 120, 60),
        RGBColor(0, 0, 0),
    ];
    for (k, (name, s)) in series.iter().enumerate() {
        let c = colours[k % colours.len()];
        chart
            .draw_series(LineSeries::new(
                s.iter().filter(keep).map(|&(x, y)| (tx(x), y.log10())),
                c,
            ))?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
