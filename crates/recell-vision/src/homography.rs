//! Plane-to-plane homographies from four or more correspondences.

use nalgebra::{DMatrix, Matrix3, SMatrix, SVector, Vector3};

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

/// The least-squares homography `dst ~ H · src` from four or more point
/// pairs (normalised DLT: both point sets centred and scaled, the null
/// vector of the 2N × 9 system by SVD). None with fewer than four pairs or
/// degenerate points.
pub fn from_points(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    if src.len() < 4 || src.len() != dst.len() {
        return None;
    }
    let (ts, td) = (normaliser(src)?, normaliser(dst)?);
    let mut a = DMatrix::<f64>::zeros(2 * src.len().max(5), 9);
    for (i, (s, d)) in src.iter().zip(dst).enumerate() {
        let [x, y] = apply(&ts, *s);
        let [u, v] = apply(&td, *d);
        let r = 2 * i;
        a.row_mut(r).copy_from_slice(&[-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u]);
        a.row_mut(r + 1).copy_from_slice(&[0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v]);
    }
    // Rows of zeros pad the system to at least 9 rows so the SVD gives all
    // nine right singular vectors.
    let svd = a.svd(false, true);
    let v_t = svd.v_t?;
    let (smallest, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .fold((0, f64::INFINITY), |best, (i, &s)| if s < best.1 { (i, s) } else { best });
    let hn = v_t.row(smallest);
    let hn = Matrix3::new(hn[0], hn[1], hn[2], hn[3], hn[4], hn[5], hn[6], hn[7], hn[8]);
    let h = td.try_inverse()? * hn * ts;
    if h[(2, 2)].abs() < 1e-300 || !h.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(h / h[(2, 2)])
}

/// Moves the points' centroid to the origin and their mean distance to √2.
fn normaliser(points: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    let n = points.len() as f64;
    let (mx, my) = points.iter().fold((0.0, 0.0), |(x, y), p| (x + p[0] / n, y + p[1] / n));
    let mean = points.iter().map(|p| (p[0] - mx).hypot(p[1] - my)).sum::<f64>() / n;
    if mean <= 0.0 || !mean.is_finite() {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / mean;
    Some(Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0))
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

    #[test]
    fn many_points_give_the_same_homography_as_four() {
        let src = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let dst = [[10.0, 12.0], [52.0, 9.0], [60.0, 48.0], [8.0, 40.0]];
        let h4 = from_four_points(&src, &dst).unwrap();
        let more: Vec<[f64; 2]> = (0..8).map(|i| [0.3 * i as f64, 0.7 * (i % 3) as f64]).collect();
        let mapped: Vec<[f64; 2]> = more.iter().map(|p| apply(&h4, *p)).collect();
        let h = from_points(&more, &mapped).unwrap();
        for (s, d) in src.iter().zip(&dst) {
            let m = apply(&h, *s);
            assert!((m[0] - d[0]).abs() < 1e-8 && (m[1] - d[1]).abs() < 1e-8, "{m:?} vs {d:?}");
        }
        assert!(from_points(&more[..3], &mapped[..3]).is_none());
    }
}
