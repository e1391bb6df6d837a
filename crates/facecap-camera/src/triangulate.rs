//! Triangulation: reprojection through Q for rectified points, linear (DLT)
//! triangulation from two projection matrices for general ones.

use nalgebra::{Matrix3x4, Matrix4, SMatrix, Vector2, Vector3, Vector4};

/// The 3D point of rectified left pixel `(x, y)` with disparity `d` through the
/// reprojection matrix `q`: `(X, Y, Z, W) = Q (x, y, d, 1)`, point `(X, Y, Z) / W`.
/// `None` when `W` is zero or the result is not finite.
pub fn reproject(q: &Matrix4<f64>, x: f64, y: f64, d: f64) -> Option<Vector3<f64>> {
    let h = q * Vector4::new(x, y, d, 1.0);
    if h.w == 0.0 {
        return None;
    }
    let p = h.xyz() / h.w;
    p.iter().all(|v| v.is_finite()).then_some(p)
}

/// Linear (DLT) triangulation of one point seen at pixel `x1` through `p1` and at `x2`
/// through `p2` (distortion-free pixels). The point is in the frame the projection
/// matrices map from. `None` when the point is at infinity.
///
/// The rows of the 4x4 system are normalised before the SVD so the result does not
/// depend on the scale of the matrices.
pub fn triangulate_dlt(
    p1: &Matrix3x4<f64>,
    p2: &Matrix3x4<f64>,
    x1: Vector2<f64>,
    x2: Vector2<f64>,
) -> Option<Vector3<f64>> {
    let mut a = SMatrix::<f64, 4, 4>::zeros();
    let rows = [
        p1.row(2) * x1.x - p1.row(0),
        p1.row(2) * x1.y - p1.row(1),
        p2.row(2) * x2.x - p2.row(0),
        p2.row(2) * x2.y - p2.row(1),
    ];
    for (i, r) in rows.iter().enumerate() {
        let n = r.norm();
        if n == 0.0 {
            return None;
        }
        a.set_row(i, &(r / n));
    }
    // The null vector of A: the eigenvector of AᵀA of the smallest eigenvalue.
    let svd = (a.transpose() * a).symmetric_eigen();
    let (imin, _) = svd
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    let h = svd.eigenvectors.column(imin);
    if h[3].abs() < 1e-300 {
        return None;
    }
    let p = Vector3::new(h[0], h[1], h[2]) / h[3];
    p.iter().all(|v| v.is_finite()).then_some(p)
}

/// Reprojection error (pixels, mean of both views) of `x` against the observations.
pub fn reprojection_error(
    p1: &Matrix3x4<f64>,
    p2: &Matrix3x4<f64>,
    x1: Vector2<f64>,
    x2: Vector2<f64>,
    x: &Vector3<f64>,
) -> f64 {
    let h = x.push(1.0);
    let a = p1 * h;
    let b = p2 * h;
    ((a.xy() / a.z - x1).norm() + (b.xy() / b.z - x2).norm()) / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rectify::{Rectification, RectifyOptions};
    use crate::synthetic::unrectified_rig;

    #[test]
    fn dlt_recovers_points_through_an_unrectified_rig() {
        let rig = unrectified_rig();
        let (p1, p2) = (rig.left_projection(), rig.right_projection());
        for i in 0..50 {
            let a = i as f64;
            let x = Vector3::new(
                100.0 * (0.3 * a).sin(),
                80.0 * (0.5 * a).cos(),
                450.0 + 4.0 * a,
            );
            let (l, r) = rig.project(&x);
            // Undistort the observed pixels first.
            let l = rig.left.undistort_pixel(l.unwrap());
            let r = rig.right.undistort_pixel(r.unwrap());
            let y = triangulate_dlt(&p1, &p2, l, r).unwrap();
            assert!((y - x).norm() < 1e-6, "{y} vs {x}");
            assert!(reprojection_error(&p1, &p2, l, r, &y) < 1e-6);
        }
    }

    #[test]
    fn q_and_dlt_agree_on_rectified_points() {
        let rig = unrectified_rig();
        let rect = Rectification::compute(
            &rig,
            &RectifyOptions {
                zero_disparity: false,
            },
        )
        .unwrap();
        let x = Vector3::new(20.0, -35.0, 610.0);
        let xr = rect.r1 * x;
        let (pl, pr) = rig.project(&x);
        let ql = rect.rectify_left_point(&rig, pl.unwrap());
        let qr = rect.rectify_right_point(&rig, pr.unwrap());
        let a = reproject(&rect.q, ql.x, ql.y, ql.x - qr.x).unwrap();
        let b = triangulate_dlt(&rect.p1, &rect.p2, ql, qr).unwrap();
        assert!((a - xr).norm() < 1e-6);
        assert!((b - xr).norm() < 1e-6);
        assert!(reproject(&rect.q, 1.0, 1.0, rect.disparity_at_depth(f64::INFINITY)).is_none());
    }
}
