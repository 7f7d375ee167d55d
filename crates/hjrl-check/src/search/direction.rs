//! Candidate separating directions for the checker's "outside" proofs (untrusted, f64).

/// The index (of `count` directions at angles 2 pi j / count) nearest to the angle of the
/// vector (x, y); 0 for the zero vector.
pub fn nearest(x: f64, y: f64, count: usize) -> usize {
    if count == 0 || !(x.is_finite() && y.is_finite()) {
        return 0;
    }
    let turn = y.atan2(x) / std::f64::consts::TAU;
    let j = (turn * count as f64).round() as i64;
    j.rem_euclid(count as i64) as usize
}

#[cfg(test)]
mod tests {
    #[test]
    fn nearest_direction() {
        assert_eq!(super::nearest(1.0, 0.0, 64), 0);
        assert_eq!(super::nearest(0.0, 1.0, 64), 16);
        assert_eq!(super::nearest(-1.0, -1e-9, 64), 32);
        assert_eq!(super::nearest(0.0, -1.0, 64), 48);
    }
}
