//! Single-camera calibration: Zhang's initialisation, then Levenberg-Marquardt refinement
//! of the intrinsics, the distortion and every view's pose, minimising the reprojection
//! error (OpenCV's `calibrateCamera`).

use facecap_camera::{Camera, ImageSize, Pose};
use nalgebra::{DMatrix, Matrix3, Rotation3, Vector2, Vector3};

use crate::lm::{LmOptions, LmResult, Problem, levenberg_marquardt};
use crate::model::*;
use crate::zhang;

facecap_core::with_defaults! {
    /// What the single-camera calibration fits. The default is OpenCV's `calibrateCamera`
    /// with no flags: `fx fy cx cy k1 k2 p1 p2 k3`, no skew.
    #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
    pub struct CalibrationOptions {
        /// Fit the skew `K[0][1]`.
        pub fit_skew: bool = false,
        /// Fit the tangential distortion `p1 p2`.
        pub fit_tangential: bool = true,
        /// Fit the sixth-order radial term `k3`.
        pub fit_k3: bool = true,
        /// Levenberg-Marquardt iterations at most.
        pub max_iters: usize = 100,
    }
}

impl CalibrationOptions {
    pub(crate) fn mask(&self) -> FreeMask {
        let mut m = [true; NCAM];
        m[SKEW] = self.fit_skew;
        m[P1] = self.fit_tangential;
        m[P2] = self.fit_tangential;
        m[K3] = self.fit_k3;
        FreeMask(m)
    }
}

/// Why a calibration failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibError {
    #[error("{found} usable view(s); at least 3 are needed")]
    TooFewViews { found: usize },
    #[error("view {view} has {found} image points for {expected} board points")]
    PointCount {
        view: usize,
        found: usize,
        expected: usize,
    },
    #[error("the initial estimate failed: {0}")]
    Initialisation(String),
    #[error("left and right have different numbers of views ({left} and {right})")]
    ViewMismatch { left: usize, right: usize },
    #[error("the optimisation diverged")]
    Diverged,
}

/// A calibrated camera with its views.
#[derive(Debug, Clone, PartialEq)]
pub struct MonoCalibration {
    pub camera: Camera,
    /// Board-to-camera pose of each view.
    pub poses: Vec<Pose>,
    /// RMS reprojection error over all points (pixels), as OpenCV reports it.
    pub rms: f64,
    /// RMS reprojection error of each view.
    pub per_view_rms: Vec<f64>,
    pub iterations: usize,
}

/// Residuals (projected minus observed) of one view.
#[inline]
pub(crate) fn view_residuals(
    cam: &[f64],
    rot: &Matrix3<f64>,
    t: &Vector3<f64>,
    object: &[Vector3<f64>],
    obs: &[Vector2<f64>],
    out: &mut [f64],
) {
    for (i, (x, o)) in object.iter().zip(obs).enumerate() {
        let p = project_cam(cam, &(rot * x + t));
        out[2 * i] = p.x - o.x;
        out[2 * i + 1] = p.y - o.y;
    }
}

#[inline]
pub(crate) fn rot_of(p: &[f64]) -> Matrix3<f64> {
    Rotation3::from_scaled_axis(Vector3::new(p[0], p[1], p[2])).into_inner()
}

/// Levenberg-Marquardt from `p0`, at most `max_iters` iterations; a non-finite final cost
/// is [`CalibError::Diverged`].
pub(crate) fn solve(
    problem: &impl Problem,
    p0: &[f64],
    max_iters: usize,
) -> Result<LmResult, CalibError> {
    let lm = levenberg_marquardt(
        problem,
        p0,
        &LmOptions {
            max_iters,
            ..Default::default()
        },
    );
    if !lm.cost.is_finite() {
        return Err(CalibError::Diverged);
    }
    Ok(lm)
}

#[inline]
pub(crate) fn step_of(v: f64) -> f64 {
    1e-6 * v.abs().max(1e-2)
}

struct MonoProblem<'a> {
    object: &'a [Vector3<f64>],
    views: &'a [Vec<Vector2<f64>>],
    base: [f64; NCAM],
    free: Vec<usize>,
}

impl MonoProblem<'_> {
    fn cam(&self, p: &[f64]) -> [f64; NCAM] {
        let mut c = self.base;
        for (k, &i) in self.free.iter().enumerate() {
            c[i] = p[k];
        }
        c
    }
    fn nfree(&self) -> usize {
        self.free.len()
    }
}

impl Problem for MonoProblem<'_> {
    fn num_params(&self) -> usize {
        self.nfree() + 6 * self.views.len()
    }
    fn num_residuals(&self) -> usize {
        2 * self.object.len() * self.views.len()
    }
    fn residuals(&self, p: &[f64], out: &mut [f64]) {
        let cam = self.cam(p);
        let n = self.object.len();
        for (v, obs) in self.views.iter().enumerate() {
            let q = &p[self.nfree() + 6 * v..self.nfree() + 6 * v + 6];
            let t = Vector3::new(q[3], q[4], q[5]);
            view_residuals(
                &cam,
                &rot_of(q),
                &t,
                self.object,
                obs,
                &mut out[2 * n * v..2 * n * (v + 1)],
            );
        }
    }
    fn jacobian(&self, p: &[f64], jac: &mut DMatrix<f64>) {
        jac.fill(0.0);
        let n = self.object.len();
        let nf = self.nfree();
        let mut rp = vec![0.0; 2 * n];
        let mut rm = vec![0.0; 2 * n];
        let cam0 = self.cam(p);
        for (v, obs) in self.views.iter().enumerate() {
            let off = nf + 6 * v;
            let q0: [f64; 6] = p[off..off + 6].try_into().unwrap();
            let row0 = 2 * n * v;
            let rot0 = rot_of(&q0);
            let t0 = Vector3::new(q0[3], q0[4], q0[5]);
            // intrinsics
            for (k, &i) in self.free.iter().enumerate() {
                let h = step_of(cam0[i]);
                let mut c = cam0;
                c[i] = cam0[i] + h;
                view_residuals(&c, &rot0, &t0, self.object, obs, &mut rp);
                c[i] = cam0[i] - h;
                view_residuals(&c, &rot0, &t0, self.object, obs, &mut rm);
                for r in 0..2 * n {
                    jac[(row0 + r, k)] = (rp[r] - rm[r]) / (2.0 * h);
                }
            }
            // pose
            let at_pose = |q: &[f64; 6], out: &mut [f64]| {
                let t = Vector3::new(q[3], q[4], q[5]);
                view_residuals(&cam0, &rot_of(q), &t, self.object, obs, out);
            };
            for j in 0..6 {
                let h = if j < 3 { 1e-7 } else { step_of(q0[j]) };
                let mut q = q0;
                q[j] = q0[j] + h;
                at_pose(&q, &mut rp);
                q[j] = q0[j] - h;
                at_pose(&q, &mut rm);
                for r in 0..2 * n {
                    jac[(row0 + r, off + j)] = (rp[r] - rm[r]) / (2.0 * h);
                }
            }
        }
    }
}

/// RMS of a residual slice as OpenCV reports it: `sqrt(Σ |e|² / points)`.
pub(crate) fn rms_of(res: &[f64]) -> f64 {
    let pts = res.len() / 2;
    (res.iter().map(|v| v * v).sum::<f64>() / pts.max(1) as f64).sqrt()
}

/// Initial intrinsics and poses: Zhang's closed form (or OpenCV's fixed-centre focal
/// estimate where it fails), no distortion.
pub fn initial_estimate(
    object: &[Vector3<f64>],
    views: &[Vec<Vector2<f64>>],
    image_size: ImageSize,
    fit_skew: bool,
) -> Result<(Matrix3<f64>, Vec<Pose>), CalibError> {
    let plane: Vec<Vector2<f64>> = object.iter().map(|x| Vector2::new(x.x, x.y)).collect();
    let hs: Vec<Matrix3<f64>> = views
        .iter()
        .enumerate()
        .map(|(i, v)| {
            zhang::find_homography(&plane, v)
                .ok_or_else(|| CalibError::Initialisation(format!("no homography for view {i}")))
        })
        .collect::<Result<_, _>>()?;
    let (w, h) = (image_size.width as f64, image_size.height as f64);
    let plausible = |k: &Matrix3<f64>| {
        k[(0, 0)] > 0.0
            && k[(1, 1)] > 0.0
            && k[(0, 2)] > 0.0
            && k[(0, 2)] < w
            && k[(1, 2)] > 0.0
            && k[(1, 2)] < h
            && (k[(0, 0)] / k[(1, 1)]).ln().abs() < 0.5
    };
    let k = match zhang::intrinsics_from_homographies(&hs, fit_skew) {
        Some(k) if plausible(&k) => k,
        _ => zhang::focal_from_homographies(&hs, (w - 1.0) / 2.0, (h - 1.0) / 2.0)
            .filter(plausible)
            .ok_or_else(|| {
                CalibError::Initialisation("the views do not determine the focal length".into())
            })?,
    };
    let poses = hs
        .iter()
        .map(|hm| {
            zhang::pose_from_homography(&k, hm)
                .map(|(r, t)| Pose {
                    rotation: r,
                    translation: t,
                })
                .ok_or_else(|| CalibError::Initialisation("no pose from a homography".into()))
        })
        .collect::<Result<_, _>>()?;
    Ok((k, poses))
}

pub(crate) fn check_views(
    object: &[Vector3<f64>],
    views: &[Vec<Vector2<f64>>],
) -> Result<(), CalibError> {
    if views.len() < 3 {
        return Err(CalibError::TooFewViews { found: views.len() });
    }
    for (i, v) in views.iter().enumerate() {
        if v.len() != object.len() {
            return Err(CalibError::PointCount {
                view: i,
                found: v.len(),
                expected: object.len(),
            });
        }
    }
    Ok(())
}

/// Calibrates one camera from views of a planar target: `object` are the target's points
/// (z = 0), `views[i]` their pixels in image `i`.
pub fn calibrate_camera(
    object: &[Vector3<f64>],
    views: &[Vec<Vector2<f64>>],
    image_size: ImageSize,
    opts: &CalibrationOptions,
) -> Result<MonoCalibration, CalibError> {
    check_views(object, views)?;
    let (k, poses) = initial_estimate(object, views, image_size, opts.fit_skew)?;
    let mut base = [0.0; NCAM];
    base[FX] = k[(0, 0)];
    base[FY] = k[(1, 1)];
    base[CX] = k[(0, 2)];
    base[CY] = k[(1, 2)];
    base[SKEW] = if opts.fit_skew { k[(0, 1)] } else { 0.0 };
    let free = opts.mask().indices();
    let problem = MonoProblem {
        object,
        views,
        base,
        free: free.clone(),
    };
    let mut p0: Vec<f64> = free.iter().map(|&i| base[i]).collect();
    for pose in &poses {
        p0.extend_from_slice(&pose_to_params(pose));
    }
    let lm = solve(&problem, &p0, opts.max_iters)?;
    let cam = problem.cam(&lm.params);
    let mut res = vec![0.0; problem.num_residuals()];
    problem.residuals(&lm.params, &mut res);
    let n2 = 2 * object.len();
    let per_view_rms = res.chunks(n2).map(rms_of).collect();
    let nf = free.len();
    let poses = (0..views.len())
        .map(|v| params_to_pose(&lm.params[nf + 6 * v..nf + 6 * v + 6]))
        .collect();
    Ok(MonoCalibration {
        camera: params_to_camera(&cam),
        poses,
        rms: rms_of(&res),
        per_view_rms,
        iterations: lm.iterations,
    })
}
