//! Stereo calibration: the right camera's rotation R and translation T relative to the
//! left (`X_right = R X_left + T`, the stereo crate's and OpenCV's convention), refined
//! jointly with every view's board pose over both images (OpenCV's `stereoCalibrate`),
//! the intrinsics fixed or refined.

use facecap_camera::{ImageSize, Pose, StereoRig};
use nalgebra::{DMatrix, Matrix3, Rotation3, Vector2, Vector3};

use crate::calibrate::{
    CalibError, CalibrationOptions, MonoCalibration, check_views, rms_of, rot_of, solve, step_of,
    view_residuals,
};
use crate::lm::Problem;
use crate::model::*;

facecap_core::with_defaults! {
    /// Options of [`stereo_calibrate`].
    #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
    pub struct StereoOptions {
        /// Keep both cameras' intrinsics and distortion as the single-camera calibrations
        /// found them (OpenCV's `CALIB_FIX_INTRINSIC`); otherwise refine them too, with the
        /// same free parameters as `mono`.
        pub fix_intrinsics: bool = true,
        /// What the single-camera calibrations fit (and the joint refinement, when the
        /// intrinsics are not fixed).
        pub mono: CalibrationOptions = CalibrationOptions::default(),
        pub max_iters: usize = 100,
    }
}

/// A calibrated stereo rig with its views.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoCalibration {
    pub rig: StereoRig,
    /// Board-to-left-camera pose of each view.
    pub left_poses: Vec<Pose>,
    /// RMS reprojection error over both images of all views (pixels), as OpenCV's
    /// `stereoCalibrate` reports it.
    pub rms: f64,
    /// RMS of each view (left and right image together).
    pub per_view_rms: Vec<f64>,
    pub iterations: usize,
}

struct StereoProblem<'a> {
    object: &'a [Vector3<f64>],
    left: &'a [Vec<Vector2<f64>>],
    right: &'a [Vec<Vector2<f64>>],
    base_l: [f64; NCAM],
    base_r: [f64; NCAM],
    free: Vec<usize>,
}

impl StereoProblem<'_> {
    fn nf(&self) -> usize {
        self.free.len()
    }
    fn cams(&self, p: &[f64]) -> ([f64; NCAM], [f64; NCAM]) {
        let (mut l, mut r) = (self.base_l, self.base_r);
        let nf = self.nf();
        for (k, &i) in self.free.iter().enumerate() {
            l[i] = p[k];
            r[i] = p[nf + k];
        }
        (l, r)
    }
    fn rel_off(&self) -> usize {
        2 * self.nf()
    }
    fn view_off(&self, v: usize) -> usize {
        2 * self.nf() + 6 + 6 * v
    }
    /// Residuals of view `v`: left image then right image.
    #[allow(clippy::too_many_arguments)]
    fn view(
        &self,
        v: usize,
        cl: &[f64],
        cr: &[f64],
        rel_r: &Matrix3<f64>,
        rel_t: &Vector3<f64>,
        q: &[f64],
        out: &mut [f64],
    ) {
        let n2 = 2 * self.object.len();
        let rl = rot_of(q);
        let tl = Vector3::new(q[3], q[4], q[5]);
        view_residuals(cl, &rl, &tl, self.object, &self.left[v], &mut out[..n2]);
        let rr = rel_r * rl;
        let tr = rel_r * tl + rel_t;
        view_residuals(
            cr,
            &rr,
            &tr,
            self.object,
            &self.right[v],
            &mut out[n2..2 * n2],
        );
    }
}

impl Problem for StereoProblem<'_> {
    fn num_params(&self) -> usize {
        2 * self.nf() + 6 + 6 * self.left.len()
    }
    fn num_residuals(&self) -> usize {
        4 * self.object.len() * self.left.len()
    }
    fn residuals(&self, p: &[f64], out: &mut [f64]) {
        let (cl, cr) = self.cams(p);
        let ro = self.rel_off();
        let rel_r = rot_of(&p[ro..ro + 3]);
        let rel_t = Vector3::new(p[ro + 3], p[ro + 4], p[ro + 5]);
        let m = 4 * self.object.len();
        for v in 0..self.left.len() {
            let o = self.view_off(v);
            self.view(
                v,
                &cl,
                &cr,
                &rel_r,
                &rel_t,
                &p[o..o + 6],
                &mut out[m * v..m * (v + 1)],
            );
        }
    }
    fn jacobian(&self, p: &[f64], jac: &mut DMatrix<f64>) {
        jac.fill(0.0);
        let (cl, cr) = self.cams(p);
        let nf = self.nf();
        let ro = self.rel_off();
        let rel0: [f64; 6] = p[ro..ro + 6].try_into().unwrap();
        let rel_r0 = rot_of(&rel0);
        let rel_t0 = Vector3::new(rel0[3], rel0[4], rel0[5]);
        let m = 4 * self.object.len();
        let mut rp = vec![0.0; m];
        let mut rm = vec![0.0; m];
        for v in 0..self.left.len() {
            let o = self.view_off(v);
            let q0: [f64; 6] = p[o..o + 6].try_into().unwrap();
            let row0 = m * v;
            let col = |jac: &mut DMatrix<f64>, c: usize, h: f64, rp: &[f64], rm: &[f64]| {
                for r in 0..m {
                    jac[(row0 + r, c)] = (rp[r] - rm[r]) / (2.0 * h);
                }
            };
            for (k, &i) in self.free.iter().enumerate() {
                for (side, base) in [(0usize, &cl), (1, &cr)] {
                    let h = step_of(base[i]);
                    let mut c = *base;
                    c[i] = base[i] + h;
                    let (a, b) = if side == 0 { (&c, &cr) } else { (&cl, &c) };
                    self.view(v, a, b, &rel_r0, &rel_t0, &q0, &mut rp);
                    let mut c2 = *base;
                    c2[i] = base[i] - h;
                    let (a, b) = if side == 0 { (&c2, &cr) } else { (&cl, &c2) };
                    self.view(v, a, b, &rel_r0, &rel_t0, &q0, &mut rm);
                    col(jac, side * nf + k, h, &rp, &rm);
                }
            }
            let at_relative = |q: &[f64; 6], out: &mut [f64]| {
                let t = Vector3::new(q[3], q[4], q[5]);
                self.view(v, &cl, &cr, &rot_of(q), &t, &q0, out);
            };
            for j in 0..6 {
                let h = if j < 3 { 1e-7 } else { step_of(rel0[j]) };
                let mut q = rel0;
                q[j] = rel0[j] + h;
                at_relative(&q, &mut rp);
                q[j] = rel0[j] - h;
                at_relative(&q, &mut rm);
                col(jac, ro + j, h, &rp, &rm);
            }
            for j in 0..6 {
                let h = if j < 3 { 1e-7 } else { step_of(q0[j]) };
                let mut q = q0;
                q[j] = q0[j] + h;
                self.view(v, &cl, &cr, &rel_r0, &rel_t0, &q, &mut rp);
                q[j] = q0[j] - h;
                self.view(v, &cl, &cr, &rel_r0, &rel_t0, &q, &mut rm);
                col(jac, o + j, h, &rp, &rm);
            }
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Calibrates a stereo rig from the same board's views in both cameras (`left[i]` and
/// `right[i]` are one pair), starting from each camera's own calibration on these views.
pub fn stereo_calibrate(
    object: &[Vector3<f64>],
    left: &[Vec<Vector2<f64>>],
    right: &[Vec<Vector2<f64>>],
    left_cal: &MonoCalibration,
    right_cal: &MonoCalibration,
    image_size: ImageSize,
    opts: &StereoOptions,
) -> Result<StereoCalibration, CalibError> {
    if left.len() != right.len() {
        return Err(CalibError::ViewMismatch {
            left: left.len(),
            right: right.len(),
        });
    }
    check_views(object, left)?;
    check_views(object, right)?;
    if left_cal.poses.len() != left.len() || right_cal.poses.len() != right.len() {
        return Err(CalibError::ViewMismatch {
            left: left_cal.poses.len(),
            right: right_cal.poses.len(),
        });
    }
    // Initial R, T: the median over views of each view's relative pose (as OpenCV).
    let mut rv: [Vec<f64>; 6] = Default::default();
    for (pl, pr) in left_cal.poses.iter().zip(&right_cal.poses) {
        let r = pr.rotation * pl.rotation.transpose();
        let t = pr.translation - r * pl.translation;
        let a = Rotation3::from_matrix(&r).scaled_axis();
        for (k, x) in [a.x, a.y, a.z, t.x, t.y, t.z].into_iter().enumerate() {
            rv[k].push(x);
        }
    }
    let rel0: Vec<f64> = rv.into_iter().map(median).collect();
    let free = if opts.fix_intrinsics {
        Vec::new()
    } else {
        opts.mono.mask().indices()
    };
    let base_l = camera_to_params(&left_cal.camera);
    let base_r = camera_to_params(&right_cal.camera);
    let problem = StereoProblem {
        object,
        left,
        right,
        base_l,
        base_r,
        free: free.clone(),
    };
    let mut p0: Vec<f64> = free.iter().map(|&i| base_l[i]).collect();
    p0.extend(free.iter().map(|&i| base_r[i]));
    p0.extend_from_slice(&rel0);
    for pose in &left_cal.poses {
        p0.extend_from_slice(&pose_to_params(pose));
    }
    let lm = solve(&problem, &p0, opts.max_iters)?;
    let p = &lm.params;
    let (cl, cr) = problem.cams(p);
    let mut res = vec![0.0; problem.num_residuals()];
    problem.residuals(p, &mut res);
    let ro = problem.rel_off();
    let rel = params_to_pose(&p[ro..ro + 6]);
    let rig = StereoRig {
        left: params_to_camera(&cl),
        right: params_to_camera(&cr),
        rotation: rel.rotation,
        translation: rel.translation,
        image_size,
    };
    let m = 4 * object.len();
    Ok(StereoCalibration {
        rig,
        left_poses: (0..left.len())
            .map(|v| params_to_pose(&p[problem.view_off(v)..problem.view_off(v) + 6]))
            .collect(),
        rms: rms_of(&res),
        per_view_rms: res.chunks(m).map(rms_of).collect(),
        iterations: lm.iterations,
    })
}
