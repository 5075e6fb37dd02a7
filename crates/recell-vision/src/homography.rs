//! Plane-to-plane homographies from four correspondences.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// The homography `H` with `dst ~ H · src` (homogeneous, `H[2][2] = 1`)
/// from four point pairs, by solving the 8×8 direct linear system. None when
/// three of the points are collinear.
pub fn from_four_points(src: &[[f64; 2]; 4], dst: &[[f64; 2]; 4]) -> Option<Matrix3<f64>> {
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    let mut b = SVector::<f64, 8>::zeros();
    for i in 0..4 {
        let [x, y] = src[i];
        let [u, v] = dst[i];
        let r = 2 * i;
        a.fixed_view_mut::<1, 8>(r, 0).copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]);
        a.fixed_view_mut::<1, 8>(r + 1, 0).copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]);
        b[r] = u;
        b[r + 1] = v;
    }
    let h = a.lu().solve(&b)?;
    if !h.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0))
}

/// Maps a point through a homography.
#[inline]
pub fn apply(h: &Matrix3<f64>, p: [f64; 2]) -> [f64; 2] {
    let q = h * Vector3::new(p[0], p[1], 1.0);
    [q.x / q.z, q.y / q.z]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_points_map_exactly_and_collinear_points_fail() {
        let src = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let dst = [[10.0, 12.0], [52.0, 9.0], [60.0, 48.0], [8.0, 40.0]];
        let h = from_four_points(&src, &dst).unwrap();
        for (s, d) in src.iter().zip(&dst) {
            let m = apply(&h, *s);
            assert!((m[0] - d[0]).abs() < 1e-9 && (m[1] - d[1]).abs() < 1e-9);
        }
        let bad = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]];
        assert!(from_four_points(&bad, &dst).is_none());
    }
}
