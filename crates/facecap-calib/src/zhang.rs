//! Zhang's closed-form initialisation (Zhang 2000, "A flexible new technique for camera
//! calibration"): plane-to-image homographies, the image of the absolute conic from
//! their constraints, intrinsics from it, and each view's pose from its homography.

use nalgebra::{DMatrix, Matrix3, Vector2, Vector3};

use crate::lm::{LmOptions, Problem, levenberg_marquardt};

/// Hartley's normalisation: centroid to the origin, mean distance √2.
fn normalisation(pts: &[Vector2<f64>]) -> Matrix3<f64> {
    let n = pts.len() as f64;
    let c = pts.iter().sum::<Vector2<f64>>() / n;
    let d = pts.iter().map(|p| (p - c).norm()).sum::<f64>() / n;
    let s = if d > 0.0 {
        std::f64::consts::SQRT_2 / d
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0)
}

fn apply(h: &Matrix3<f64>, p: &Vector2<f64>) -> Vector2<f64> {
    let q = h * Vector3::new(p.x, p.y, 1.0);
    Vector2::new(q.x / q.z, q.y / q.z)
}

struct HomographyFit<'a> {
    src: &'a [Vector2<f64>],
    dst: &'a [Vector2<f64>],
}

impl Problem for HomographyFit<'_> {
    fn num_params(&self) -> usize {
        8
    }
    fn num_residuals(&self) -> usize {
        2 * self.src.len()
    }
    fn residuals(&self, p: &[f64], out: &mut [f64]) {
        let h = Matrix3::new(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], 1.0);
        for (i, (s, d)) in self.src.iter().zip(self.dst).enumerate() {
            let q = apply(&h, s);
            out[2 * i] = q.x - d.x;
            out[2 * i + 1] = q.y - d.y;
        }
    }
}

/// The homography taking plane points `src` to image points `dst`: normalised DLT, then
/// refined to minimise the image distances. `None` for degenerate input.
pub fn find_homography(src: &[Vector2<f64>], dst: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
    if src.len() < 4 || src.len() != dst.len() {
        return None;
    }
    let ts = normalisation(src);
    let td = normalisation(dst);
    let n = src.len();
    let mut a = DMatrix::zeros(2 * n, 9);
    for i in 0..n {
        let s = apply(&ts, &src[i]);
        let d = apply(&td, &dst[i]);
        let (x, y, u, v) = (s.x, s.y, d.x, d.y);
        let r0 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        let r1 = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v];
        for j in 0..9 {
            a[(2 * i, j)] = r0[j];
            a[(2 * i + 1, j)] = r1[j];
        }
    }
    let ata = a.transpose() * &a;
    let eig = ata.symmetric_eigen();
    let k = eig.eigenvalues.imin();
    let h = eig.eigenvectors.column(k);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let hm = td.try_inverse()? * hn * ts;
    if hm[(2, 2)].abs() < 1e-12 {
        return None;
    }
    let hm = hm / hm[(2, 2)];
    let p0: Vec<f64> = hm.iter().copied().collect::<Vec<_>>();
    // nalgebra is column-major: re-read row-major
    let p0 = [p0[0], p0[3], p0[6], p0[1], p0[4], p0[7], p0[2], p0[5]];
    let r = levenberg_marquardt(
        &HomographyFit { src, dst },
        &p0,
        &LmOptions {
            max_iters: 20,
            ..Default::default()
        },
    );
    let p = r.params;
    let h = Matrix3::new(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], 1.0);
    h.iter().all(|v| v.is_finite()).then_some(h)
}

/// Intrinsic matrix from plane homographies (Zhang's closed form). With `skew` false the
/// constraint `B12 = 0` is added (zero skew). `None` when the views do not determine a
/// valid camera (e.g. all boards parallel to the image).
pub fn intrinsics_from_homographies(hs: &[Matrix3<f64>], skew: bool) -> Option<Matrix3<f64>> {
    let v = |h: &Matrix3<f64>, i: usize, j: usize| -> [f64; 6] {
        let (hi, hj) = (h.column(i), h.column(j));
        [
            hi[0] * hj[0],
            hi[0] * hj[1] + hi[1] * hj[0],
            hi[1] * hj[1],
            hi[2] * hj[0] + hi[0] * hj[2],
            hi[2] * hj[1] + hi[1] * hj[2],
            hi[2] * hj[2],
        ]
    };
    let rows = 2 * hs.len() + usize::from(!skew);
    let mut vm = DMatrix::zeros(rows, 6);
    for (k, h) in hs.iter().enumerate() {
        // scale each homography for conditioning
        let h = h / h.column(0).norm().max(h.column(1).norm());
        let v12 = v(&h, 0, 1);
        let v11 = v(&h, 0, 0);
        let v22 = v(&h, 1, 1);
        for j in 0..6 {
            vm[(2 * k, j)] = v12[j];
            vm[(2 * k + 1, j)] = v11[j] - v22[j];
        }
    }
    if !skew {
        // weight comparable to the other rows
        let w = (0..2 * hs.len()).map(|i| vm.row(i).norm()).sum::<f64>() / (2 * hs.len()) as f64;
        vm[(rows - 1, 1)] = w;
    }
    if hs.len() < 2 + usize::from(skew) {
        return None;
    }
    let vtv = vm.transpose() * &vm;
    let eig = vtv.symmetric_eigen();
    let mut b = eig
        .eigenvectors
        .column(eig.eigenvalues.imin())
        .clone_owned();
    if b[0] < 0.0 {
        b = -b;
    }
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    if den <= 0.0 || b11 <= 0.0 {
        return None;
    }
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    if lambda / b11 <= 0.0 {
        return None;
    }
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / den).sqrt();
    let gamma = if skew {
        -b12 * alpha * alpha * beta / lambda
    } else {
        0.0
    };
    let u0 = gamma * v0 / beta - b13 * alpha * alpha / lambda;
    let k = Matrix3::new(alpha, gamma, u0, 0.0, beta, v0, 0.0, 0.0, 1.0);
    k.iter().all(|x| x.is_finite()).then_some(k)
}

/// Focal lengths from homographies with the principal point fixed at `(cx, cy)` (the
/// fallback when Zhang's closed form fails, as OpenCV's own initialisation).
pub fn focal_from_homographies(hs: &[Matrix3<f64>], cx: f64, cy: f64) -> Option<Matrix3<f64>> {
    let t = Matrix3::new(1.0, 0.0, -cx, 0.0, 1.0, -cy, 0.0, 0.0, 1.0);
    let mut a = DMatrix::zeros(2 * hs.len(), 2);
    let mut rhs = nalgebra::DVector::zeros(2 * hs.len());
    for (k, h) in hs.iter().enumerate() {
        let h = t * h;
        let h = h / h.column(0).norm().max(h.column(1).norm());
        let (h1, h2) = (h.column(0), h.column(1));
        a[(2 * k, 0)] = h1[0] * h2[0];
        a[(2 * k, 1)] = h1[1] * h2[1];
        rhs[2 * k] = -h1[2] * h2[2];
        a[(2 * k + 1, 0)] = h1[0] * h1[0] - h2[0] * h2[0];
        a[(2 * k + 1, 1)] = h1[1] * h1[1] - h2[1] * h2[1];
        rhs[2 * k + 1] = -(h1[2] * h1[2] - h2[2] * h2[2]);
    }
    let x = (a.transpose() * &a).try_inverse()? * a.transpose() * rhs;
    if x[0] <= 0.0 || x[1] <= 0.0 {
        return None;
    }
    Some(Matrix3::new(
        1.0 / x[0].sqrt(),
        0.0,
        cx,
        0.0,
        1.0 / x[1].sqrt(),
        cy,
        0.0,
        0.0,
        1.0,
    ))
}

/// The pose (rotation, translation) of the plane `z = 0` from its homography and `K`.
pub fn pose_from_homography(
    k: &Matrix3<f64>,
    h: &Matrix3<f64>,
) -> Option<(Matrix3<f64>, Vector3<f64>)> {
    let ki = k.try_inverse()?;
    let m = ki * h;
    let (m1, m2, m3) = (
        m.column(0).clone_owned(),
        m.column(1).clone_owned(),
        m.column(2).clone_owned(),
    );
    let mut lam = 2.0 / (m1.norm() + m2.norm());
    if m3.z * lam < 0.0 {
        lam = -lam;
    }
    let r1 = m1 * lam;
    let r2 = m2 * lam;
    let r3 = r1.cross(&r2);
    let q = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = q.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        r = -r;
    }
    Some((r, m3 * lam))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn homography_recovered() {
        let h = Matrix3::new(1.2, 0.1, 30.0, -0.05, 0.9, 40.0, 1e-4, 2e-4, 1.0);
        let src: Vec<_> = (0..20)
            .map(|i| Vector2::new((i % 5) as f64 * 10.0, (i / 5) as f64 * 10.0))
            .collect();
        let dst: Vec<_> = src.iter().map(|p| apply(&h, p)).collect();
        let e = find_homography(&src, &dst).unwrap();
        assert!((e - h).norm() < 1e-8, "{e}");
    }
}
