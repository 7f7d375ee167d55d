//! Fits a foreign array to a problem's grid: drops singleton axes (MATLAB keeps at least
//! two), picks one time slice when the array has one axis more than the grid (helperOC and
//! OptimizedDP put time last, hj_reachability first), checks the shape axis by axis, and
//! refuses non-finite entries by node.

use super::array::ForeignArray;
use crate::format::error::InputError;

/// Which axis of an array with one axis more than the grid is time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum TimeAxis {
    /// `V(x1, ..., xn, t)`: helperOC's `data` (final tube last), OptimizedDP's `HJSolver`
    /// result (final tube at index 0: pass `--time-index 0`).
    Last,
    /// `V[t, x1, ..., xn]`: hj_reachability's `hj.solve` over several times.
    First,
}

/// How to read the time axis, when there is one.
#[derive(Clone, Copy, Debug)]
pub struct TimeSlice {
    /// `None`: the one that matches the grid's shape (an error when both do).
    pub axis: Option<TimeAxis>,
    /// The slice; negative counts from the end (-1: the last, which is the final tube of
    /// helperOC's and hj_reachability's arrays; OptimizedDP's is at 0).
    pub index: i64,
}

impl Default for TimeSlice {
    fn default() -> Self {
        TimeSlice {
            axis: None,
            index: -1,
        }
    }
}

/// What the fitting did, for the certificate's provenance.
#[derive(Clone, Debug, PartialEq)]
pub struct Fitted {
    /// The grid's values in C order.
    pub values: Vec<f64>,
    /// `Some((axis, index))`: the slice taken from the array's time axis.
    pub time: Option<(TimeAxis, usize)>,
}

/// Fits `a` to a grid of `shape` (nodes per axis, in the problem's axis order).
pub fn fit(a: ForeignArray, shape: &[usize], time: TimeSlice) -> Result<Fitted, InputError> {
    let field = a.field.clone();
    let kept: Vec<usize> = a.shape.iter().copied().filter(|&s| s != 1).collect();
    let (values, taken) = if kept == shape {
        (a.data, None)
    } else if kept.len() == shape.len() + 1 {
        let axis = time_axis(&kept, shape, time.axis, &field)?;
        let steps = match axis {
            TimeAxis::Last => kept[shape.len()],
            TimeAxis::First => kept[0],
        };
        let index = time_index(time.index, steps, &field)?;
        (slice(&a.data, &kept, axis, index), Some((axis, index)))
    } else {
        return Err(shape_error(&a.shape, shape, &field));
    };
    if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
        return Err(InputError::invalid(
            format!("{field}{:?}", unflatten(bad, shape)),
            format!(
                "{} at grid node {:?}: a value grid must be finite",
                values[bad],
                unflatten(bad, shape)
            ),
        ));
    }
    Ok(Fitted {
        values,
        time: taken,
    })
}

fn time_axis(
    kept: &[usize],
    shape: &[usize],
    asked: Option<TimeAxis>,
    field: &str,
) -> Result<TimeAxis, InputError> {
    let n = shape.len();
    let last = kept[..n] == *shape;
    let first = kept[1..] == *shape;
    match (asked, last, first) {
        (Some(TimeAxis::Last), true, _) | (None, true, false) => Ok(TimeAxis::Last),
        (Some(TimeAxis::First), _, true) | (None, false, true) => Ok(TimeAxis::First),
        (None, true, true) => Err(InputError::invalid(
            field,
            format!(
                "size {kept:?} has a time axis either first or last: say which with --time-axis"
            ),
        )),
        _ => Err(shape_error(kept, shape, field)),
    }
}

fn time_index(index: i64, steps: usize, field: &str) -> Result<usize, InputError> {
    let steps_i = i64::try_from(steps).unwrap_or(i64::MAX);
    let i = if index < 0 { steps_i + index } else { index };
    if (0..steps_i).contains(&i) {
        Ok(i as usize)
    } else {
        Err(InputError::invalid(
            field,
            format!("--time-index {index} outside the {steps} time slices"),
        ))
    }
}

fn shape_error(got: &[usize], shape: &[usize], field: &str) -> InputError {
    let mut reversed = shape.to_vec();
    reversed.reverse();
    let kept: Vec<usize> = got.iter().copied().filter(|&s| s != 1).collect();
    let hint = if kept == reversed && reversed != shape {
        " (the grid's axes reversed: an array written in one memory order and labeled in the other? numpy's `np.save(f, V)` of a C-order V, or MATLAB's column-major V, each labels its order; transposing a MATLAB array before saving it as .npy reverses its axes)"
    } else {
        ""
    };
    InputError::invalid(
        field,
        format!(
            "shape {got:?} does not fit the problem's grid {shape:?} (nodes per axis, in the problem's axis order; with a time axis: one more axis, first or last){hint}"
        ),
    )
}

/// The slice `index` of the C-order array `data` of shape `kept` along its time axis.
fn slice(data: &[f64], kept: &[usize], axis: TimeAxis, index: usize) -> Vec<f64> {
    match axis {
        TimeAxis::First => {
            let len: usize = kept[1..].iter().product();
            data[index * len..(index + 1) * len].to_vec()
        }
        TimeAxis::Last => {
            let steps = kept[kept.len() - 1];
            data.iter().skip(index).step_by(steps).copied().collect()
        }
    }
}

/// The multi-index of C-order `flat` in `shape`.
fn unflatten(mut flat: usize, shape: &[usize]) -> Vec<usize> {
    let mut idx = vec![0usize; shape.len()];
    for k in (0..shape.len()).rev() {
        idx[k] = flat % shape[k].max(1);
        flat /= shape[k].max(1);
    }
    idx
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arr(shape: &[usize]) -> ForeignArray {
        let len: usize = shape.iter().product();
        ForeignArray {
            shape: shape.to_vec(),
            data: (0..len).map(|i| i as f64).collect(),
            dtype: "float64",
            field: "V".into(),
        }
    }

    #[test]
    fn exact_and_singleton_shapes_fit() {
        let f = fit(arr(&[3, 4]), &[3, 4], TimeSlice::default()).unwrap();
        assert_eq!(f.values.len(), 12);
        assert_eq!(f.time, None);
        let f = fit(arr(&[3, 1, 4]), &[3, 4], TimeSlice::default()).unwrap();
        assert_eq!(f.values, (0..12).map(f64::from).collect::<Vec<_>>());
    }

    #[test]
    fn time_slices() {
        // last axis time (helperOC): V(x, y, t) with 2 steps; slice -1 = t index 1
        let f = fit(arr(&[3, 4, 2]), &[3, 4], TimeSlice::default()).unwrap();
        assert_eq!(f.time, Some((TimeAxis::Last, 1)));
        assert_eq!(f.values[..3], [1.0, 3.0, 5.0]);
        // first axis time (hj_reachability): V[t, x, y]
        let f = fit(
            arr(&[5, 3, 4]),
            &[3, 4],
            TimeSlice {
                axis: None,
                index: 0,
            },
        )
        .unwrap();
        assert_eq!(f.time, Some((TimeAxis::First, 0)));
        assert_eq!(f.values[..3], [0.0, 1.0, 2.0]);
        // both readings possible: must be told
        let e = fit(arr(&[3, 3, 3]), &[3, 3], TimeSlice::default()).unwrap_err();
        assert!(e.to_string().contains("--time-axis"), "{e}");
        let told = TimeSlice {
            axis: Some(TimeAxis::First),
            index: -1,
        };
        let f = fit(arr(&[3, 3, 3]), &[3, 3], told).unwrap();
        assert_eq!(f.values[0], 18.0);
        // an index outside
        let out = TimeSlice {
            axis: None,
            index: 2,
        };
        assert!(fit(arr(&[3, 4, 2]), &[3, 4], out).is_err());
    }

    #[test]
    fn wrong_shapes_and_reversed_axes_are_named() {
        let e = fit(arr(&[3, 5]), &[3, 4], TimeSlice::default()).unwrap_err();
        assert_eq!(e.field, "V");
        assert!(e.to_string().contains("[3, 5]"), "{e}");
        let e = fit(arr(&[4, 3]), &[3, 4], TimeSlice::default()).unwrap_err();
        assert!(e.to_string().contains("reversed"), "{e}");
    }

    #[test]
    fn non_finite_values_are_located() {
        let mut a = arr(&[3, 4]);
        a.data[6] = f64::NAN;
        let e = fit(a, &[3, 4], TimeSlice::default()).unwrap_err();
        assert_eq!(e.field, "V[1, 2]");
        assert!(e.to_string().contains("NaN"), "{e}");
    }
}
