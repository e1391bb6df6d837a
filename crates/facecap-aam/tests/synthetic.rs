//! Synthetic ground truth: known shape and texture modes, perturbed fits, prediction,
//! the .amf round trip, 3D output, tracking, automatic initialisation, RGB textures and
//! the robust search.

use facecap_aam::eval::{Start, perturbed_state, point_to_point};
use facecap_aam::model::AamModel;
use facecap_aam::settings::{BuildSettings, PredictionMethod};
use facecap_aam::synthetic::{
    SyntheticSpec, base_and_modes, make_training_set_with_truth, texture_mode,
};
use facecap_aam::track::{FrameStatus, Source, TrackSettings, Tracker};
use facecap_aam::{FitSettings, Fitter, FitterKind, TrainingSet};
use facecap_capture::Frame;
use facecap_core::procrustes::{FitKind, align_points};
use nalgebra::{DMatrix, DVector, Vector2};

fn settings(levels: usize) -> BuildSettings {
    // The synthetic sets have exactly two shape and two texture modes: keep (nearly) all
    // the variance so truncation does not limit the accuracy being tested.
    BuildSettings {
        levels,
        reference_width: 60,
        shape_variance: 0.995,
        texture_variance: 0.995,
        combined_variance: 0.995,
        // The calibrations are tested where they matter (the tracker tests).
        loss_folds: 0,
        detector_calibration: false,
        // The settings these tests were written for (the defaults are the best for real
        // faces, measured in BENCHMARKS.md).
        channels: facecap_aam::TextureChannels::Grey,
        mirror: facecap_aam::settings::Mirror::Never,
        face_width: 0.0,
        ..BuildSettings::default()
    }
}

/// [`settings`] with the loss test cross-validated (every synthetic image its own
/// "person").
fn calibrated(levels: usize) -> BuildSettings {
    BuildSettings {
        loss_folds: 4,
        ..settings(levels)
    }
}

/// The default synthetic set with `images` images, for `levels` levels.
fn synthetic(images: usize, levels: usize) -> SyntheticSpec {
    SyntheticSpec {
        images,
        levels,
        ..SyntheticSpec::default()
    }
}

/// The draws of the synthetic set that the fitting tests measure on: the spec's default
/// seed and four more. A worst case depends on the draw (one face of a draw can be an
/// outlier of the shape modes: over these draws the worst RGB fit is 0.13-0.95 px),
/// so those tests bound the median over the draws, and the worst draw more loosely: no
/// draw's worst fit 2 px or more off (a diverged fit is tens of pixels off).
const DRAWS: [u64; 5] = [7, 1, 2, 3, 4];

/// `statistic` on every draw of [`DRAWS`]: (median, largest), all printed.
fn over_draws(what: &str, statistic: impl Fn(u64) -> f64) -> (f64, f64) {
    let mut v: Vec<f64> = DRAWS.iter().map(|&seed| statistic(seed)).collect();
    eprintln!("{what}, draws {DRAWS:?}: {v:.3?}");
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[v.len() - 1])
}

fn build(spec: &SyntheticSpec, s: &BuildSettings) -> (TrainingSet, AamModel) {
    let (set, _) = make_training_set_with_truth(spec).unwrap();
    let model = AamModel::build(&set, s, &mut |_, _, _| {}).unwrap();
    (set, model)
}

/// Fraction of `v`'s norm inside the span of the columns of `basis` (orthonormalised).
/// The worst point-to-point error (px) of fits of the first `n` examples from AAM-API's
/// eight starts about their truth.
fn worst_fit(fitter: &mut Fitter, set: &TrainingSet, n: usize) -> f64 {
    let mut worst: f64 = 0.0;
    for ex in set.examples.iter().take(n) {
        let truth = ex.shape.xy();
        for start in Start::aam_api_set() {
            let st = perturbed_state(fitter, &truth, &start, false).unwrap();
            let r = fitter.fit(&ex.pyramid, &st).unwrap();
            worst = worst.max(point_to_point(&r.shape.xy(), &truth).unwrap());
        }
    }
    worst
}

fn in_span(basis: &DMatrix<f64>, v: &DVector<f64>) -> f64 {
    let q = basis.clone().qr().q();
    let p = &q * (q.transpose() * v);
    p.norm() / v.norm()
}

#[test]
fn model_recovers_known_shape_and_texture_modes() {
    let spec = synthetic(20, 1);
    let (_set, model) = build(&spec, &settings(1));
    let sh = &model.shape;
    assert!(sh.n_modes() >= 2, "{} shape modes", sh.n_modes());
    // Rotate the known mode fields into the model frame (the mean is oriented like the
    // first training shape).
    let (base, fields) = base_and_modes(&spec);
    let base_xy: Vec<Vector2<f64>> = base.iter().map(|p| Vector2::new(p.x, p.y)).collect();
    let al = align_points(&base_xy, &sh.mean_xy(), FitKind::Similarity).unwrap();
    let top2 = sh.pca.components.columns(0, 2).into_owned();
    // Procrustes removes the similarity part of a deformation: compare what is left
    // after projecting out translation, scaling and rotation at the mean.
    let mean = sh.mean_xy();
    let k = mean.len();
    let mut sim = DMatrix::zeros(3 * k, 4);
    for (i, p) in mean.iter().enumerate() {
        sim[(3 * i, 0)] = 1.0;
        sim[(3 * i + 1, 1)] = 1.0;
        sim[(3 * i, 2)] = p.x;
        sim[(3 * i + 1, 2)] = p.y;
        sim[(3 * i, 3)] = -p.y;
        sim[(3 * i + 1, 3)] = p.x;
    }
    let qs = sim.qr().q();
    for (k, f) in fields.iter().enumerate() {
        let v = DVector::from_iterator(
            3 * f.len(),
            f.iter().flat_map(|d| {
                let r = al.transform.rotation * Vector2::new(d.x, d.y);
                [r.x, r.y, 0.0]
            }),
        );
        let v = &v - &qs * (qs.transpose() * &v);
        let frac = in_span(&top2, &v);
        assert!(
            frac > 0.97,
            "shape mode {k}: {frac:.4} of it in the first two modes"
        );
    }
    // Texture: the known texture modes (centred) lie in the span of the mean texture and
    // the first two texture modes.
    let l0 = &model.levels[0];
    assert!(l0.texture.n_modes() >= 2);
    let frame = &l0.frame;
    let base_frame: Vec<Vector2<f64>> = base_xy.clone();
    let lo = base_frame.iter().fold(base_frame[0], |m, p| m.inf(p));
    let hi = base_frame.iter().fold(base_frame[0], |m, p| m.sup(p));
    let ns = frame.num_samples();
    let mut basis = DMatrix::zeros(ns, 3);
    for s in 0..ns {
        basis[(s, 0)] = l0.mean_texture[s] as f64;
        basis[(s, 1)] = l0.texture.components[(s, 0)];
        basis[(s, 2)] = l0.texture.components[(s, 1)];
    }
    for k in 0..2 {
        let mut v = DVector::zeros(ns);
        for (s, px) in frame.pixels().iter().enumerate() {
            let p = frame
                .warp_point(&base_frame, &Vector2::new(px.x as f64, px.y as f64))
                .unwrap();
            let u = (p.x - lo.x) / (hi.x - lo.x);
            let w = (p.y - lo.y) / (hi.y - lo.y);
            v[s] = texture_mode(k, u, w);
        }
        let m = v.mean();
        v.add_scalar_mut(-m);
        let frac = in_span(&basis, &v);
        assert!(frac > 0.95, "texture mode {k}: {frac:.4} in the model span");
    }
}

#[test]
fn fit_from_perturbed_truth_converges_to_it() {
    let (median, largest) = over_draws("worst perturbed fit (px)", |seed| {
        let spec = SyntheticSpec {
            seed,
            ..synthetic(14, 2)
        };
        worst_perturbed_fit(&spec, FitSettings::default())
    });
    // Measured: 0.983, 0.203, 0.094, 0.405, 0.172 px (on the sets once drawn from a bare
    // SplitMix64 stream: 0.239, 0.132, 0.369, 0.126, 0.160).
    assert!(median < 0.3, "median over draws {median:.3} px");
    assert!(largest < 2.0, "worst draw {largest:.3} px");
}

#[test]
fn project_out_fitters_converge_to_the_truth() {
    // On the synthetic faces every texture lies in the texture model's span, so the
    // project-out cost is zero at the truth and the Gauss-Newton search must find it.
    for kind in [FitterKind::ProjectOut, FitterKind::CombinedProjectOut] {
        let (median, largest) = over_draws(&format!("{} worst fit (px)", kind.name()), |seed| {
            let spec = SyntheticSpec {
                seed,
                ..synthetic(14, 2)
            };
            worst_perturbed_fit(
                &spec,
                FitSettings {
                    fitter: kind,
                    shape_prior: std::env::var("SP")
                        .ok()
                        .and_then(|v| v.parse().ok())
                        .unwrap_or(100.0),
                    ..FitSettings::default()
                },
            )
        });
        // Measured: project-out 0.164, 0.263, 0.102, 0.116, 0.191 px; combined then
        // project-out 0.167, 0.249, 0.096, 0.120, 0.138 (without the pose-only phase,
        // two draws ended 5-25 px off, the shape at its limits).
        assert!(
            median < 0.3,
            "{}: median over draws {median:.3} px",
            kind.name()
        );
        assert!(largest < 2.0, "{}: worst draw {largest:.3} px", kind.name());
    }
}

/// The worst fit (px) of the first five faces of `spec`'s set from AAM-API's eight starts
/// about their truth; checks that the starts are off the truth.
fn worst_perturbed_fit(spec: &SyntheticSpec, fit: FitSettings) -> f64 {
    let (set, model) = build(spec, &settings(2));
    let mut fitter = Fitter::new(&model, fit);
    let mut worst: f64 = 0.0;
    let mut start_sum = 0.0;
    let mut n = 0;
    for ex in set.examples.iter().take(5) {
        let truth = ex.shape.xy();
        for start in Start::aam_api_set() {
            let st = perturbed_state(&fitter, &truth, &start, false).unwrap();
            let r = fitter.fit(&ex.pyramid, &st).unwrap();
            let e = point_to_point(&r.shape.xy(), &truth).unwrap();
            worst = worst.max(e);
            let inst = model.shape.instance(&st.b_s).unwrap();
            let init: Vec<Vector2<f64>> = inst
                .as_slice()
                .chunks_exact(3)
                .map(|p| st.pose.apply(p[0], p[1]))
                .collect();
            start_sum += point_to_point(&truth.with_points(init).unwrap(), &truth).unwrap();
            n += 1;
        }
    }
    let start_mean = start_sum / n as f64;
    assert!(
        start_mean > 2.0,
        "starts should be off the truth ({start_mean:.2} px)"
    );
    worst
}

#[test]
fn prediction_reduces_the_error_for_every_displacement_kind() {
    let spec = synthetic(12, 2);
    for method in [PredictionMethod::Jacobian, PredictionMethod::Regression] {
        let s = BuildSettings {
            prediction: method,
            ..settings(2)
        };
        let (_set, model) = build(&spec, &s);
        for l in &model.levels {
            assert_eq!(l.checks.len(), 5, "{method:?} level {}", l.level);
            for c in &l.checks {
                // The Jacobian predictor removes a good part of every displacement; the
                // regression, fitted to all experiments at once, is weaker on the
                // combined parameters (the large pose experiments dominate its least
                // squares) but must still help.
                let bound = match method {
                    PredictionMethod::Jacobian => 0.8,
                    PredictionMethod::Regression => 0.97,
                };
                assert!(
                    c.after < bound * c.before,
                    "{method:?} level {} {}: {:.3} -> {:.3} px",
                    l.level,
                    c.kind,
                    c.before,
                    c.after
                );
            }
        }
    }
}

#[test]
fn amf_round_trip_and_damaged_files() {
    let spec = synthetic(8, 2);
    let (set, model) = build(&spec, &settings(2));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.amf");
    model.save(&path).unwrap();
    let back = AamModel::load(&path).unwrap();
    assert_eq!(back.settings, model.settings);
    assert_eq!(back.levels.len(), 2);
    for (a, b) in back.levels.iter().zip(&model.levels) {
        assert_eq!(a.predictor, b.predictor);
        assert_eq!(a.mean_texture, b.mean_texture);
        assert_eq!(a.frame.pixels(), b.frame.pixels());
        assert_eq!(a.checks, b.checks);
    }
    // The loaded model fits exactly like the built one.
    let ex = &set.examples[1];
    let truth = ex.shape.xy();
    let start = Start::aam_api_set()[0];
    let r1 = {
        let mut f = Fitter::new(&model, FitSettings::default());
        let st = perturbed_state(&f, &truth, &start, true).unwrap();
        f.fit(&ex.pyramid, &st).unwrap()
    };
    let r2 = {
        let mut f = Fitter::new(&back, FitSettings::default());
        let st = perturbed_state(&f, &truth, &start, true).unwrap();
        f.fit(&ex.pyramid, &st).unwrap()
    };
    assert_eq!(r1.shape.points, r2.shape.points);
    let d = back.describe();
    assert!(d.contains("landmarks: 17") && d.contains("level 1:"), "{d}");
    // Damaged files are refused with the reason.
    let bytes = std::fs::read(&path).unwrap();
    let bad = dir.path().join("bad.amf");
    std::fs::write(&bad, &bytes[..bytes.len() / 2]).unwrap();
    let e = AamModel::load(&bad).unwrap_err().to_string();
    assert!(e.contains("truncated") && e.contains("bad.amf"), "{e}");
    let mut flipped = bytes.clone();
    let k = bytes.len() - 100;
    flipped[k] ^= 0x10;
    std::fs::write(&bad, &flipped).unwrap();
    let e = AamModel::load(&bad).unwrap_err().to_string();
    assert!(e.contains("corrupted"), "{e}");
    std::fs::write(&bad, b"not a model").unwrap();
    let e = AamModel::load(&bad).unwrap_err().to_string();
    assert!(e.contains("not an .amf"), "{e}");
}

#[test]
fn three_d_output_recovers_depth() {
    let (median, largest) = over_draws("worst z error (px)", |seed| {
        worst_depth_error(&SyntheticSpec {
            depth: true,
            seed,
            ..synthetic(14, 2)
        })
    });
    // Measured: 1.220, 0.135, 0.054, 0.177, 0.128 px (SplitMix64 sets: 0.191, 0.146,
    // 0.125, 0.059, 0.111).
    assert!(median < 0.5, "median over draws {median:.3} px");
    assert!(largest < 2.0, "worst draw {largest:.3} px");
}

/// The worst depth error (px, both sides' mean depth removed) of fits of the first four
/// faces of `spec`'s 3D set; checks that the faces have depth.
fn worst_depth_error(spec: &SyntheticSpec) -> f64 {
    let (set, model) = build(spec, &settings(2));
    assert!(model.shape.has_depth);
    let mut fitter = Fitter::new(&model, FitSettings::default());
    let mut worst_z: f64 = 0.0;
    let mut depth_range: f64 = 0.0;
    for ex in set.examples.iter().take(4) {
        let truth = ex.shape.xy();
        let st = perturbed_state(&fitter, &truth, &Start::aam_api_set()[2], false).unwrap();
        let r = fitter.fit(&ex.pyramid, &st).unwrap();
        let zt: Vec<f64> = ex.shape.points.iter().map(|p| p.z).collect();
        let zf: Vec<f64> = r.shape.points.iter().map(|p| p.z).collect();
        let mt = zt.iter().sum::<f64>() / zt.len() as f64;
        let mf = zf.iter().sum::<f64>() / zf.len() as f64;
        for (a, b) in zt.iter().zip(&zf) {
            worst_z = worst_z.max(((a - mt) - (b - mf)).abs());
        }
        depth_range = depth_range.max(
            zt.iter().cloned().fold(f64::MIN, f64::max)
                - zt.iter().cloned().fold(f64::MAX, f64::min),
        );
    }
    assert!(
        depth_range > 15.0,
        "the synthetic face has depth ({depth_range:.1} px)"
    );
    worst_z
}

#[test]
fn tracker_follows_a_moving_face_and_marks_a_blank_frame_lost() {
    let spec = synthetic(14, 2);
    let (_set, model) = build(&spec, &calibrated(2));
    assert!(model.loss.is_some(), "the loss test is calibrated");
    // A sequence: the face drifts 1.5 px a frame.
    let mut tracker = Tracker::new(&model, TrackSettings::default()).unwrap();
    for i in 0..6 {
        let truth = facecap_aam::synthetic::SyntheticTruth {
            b: [1.0, -0.5],
            t: [0.3, 0.2],
            pose: (1.0, 0.02 * i as f64, 1.5 * i as f64 - 4.0, 0.5 * i as f64),
        };
        let (img, shape) = facecap_aam::synthetic::render(&spec, &truth, 1.0, 0.0).unwrap();
        let t = tracker
            .track(&named(facecap_aam::FrameImage::Grey(img), format!("{i}")))
            .unwrap();
        let e = point_to_point(&t.fit.shape.xy(), &shape.xy()).unwrap();
        assert!(e < 1.0, "frame {i}: {e:.3} px ({t:?})");
        assert_ne!(t.status, FrameStatus::Lost, "frame {i}");
        // The first frame is searched (the grid: no real face for the detector), the
        // others tracked.
        let want = if i == 0 {
            Source::Grid
        } else {
            Source::Tracked
        };
        assert_eq!(t.source, want, "frame {i}");
    }
    // A blank frame and a frame of noise are lost, and say why.
    let blank = facecap_core::imageops::ImageF32::filled(spec.width, spec.height, 128.0);
    let mut rng = facecap_core::rng::Rng::new(3);
    let noise = facecap_core::imageops::ImageF32::from_fn(spec.width, spec.height, |_, _| {
        rng.range(0.0, 255.0) as f32
    });
    for (name, img) in [("blank", blank), ("noise", noise)] {
        let t = tracker
            .track(&named(facecap_aam::FrameImage::Grey(img), name))
            .unwrap();
        assert_eq!(t.status, FrameStatus::Lost, "{name}: {t:?}");
        assert!(t.score > t.limit, "{name}: {t:?}");
        assert!(t.reason.is_some(), "{name}: {t:?}");
    }
}

/// The synthetic faces recoloured so that their luma is the same everywhere: red and
/// green vary against each other, `R = 128 + d`, `G = 128 - d·0.299/0.587`, `B = 128`,
/// with `d` the grey value's deviation from 128. Only a colour model can see them.
fn isoluminant(set: &TrainingSet, levels: usize) -> TrainingSet {
    let mut out = set.clone();
    for e in &mut out.examples {
        let facecap_aam::ImagePyramid::Grey(p) = &e.pyramid else {
            panic!("synthetic sets are grey")
        };
        let g = &p.levels()[0];
        let raw: Vec<f32> = g
            .data()
            .iter()
            .flat_map(|&v| {
                let d = v - 128.0;
                [128.0 + d, 128.0 - d * 0.299 / 0.587, 128.0]
            })
            .collect();
        let rgb =
            facecap_core::frame_image::RgbF32::from_raw(g.width() as u32, g.height() as u32, raw)
                .unwrap();
        e.pyramid =
            facecap_aam::ImagePyramid::new(facecap_aam::FrameImage::Rgb(rgb), levels).unwrap();
    }
    out
}

#[test]
fn rgb_model_fits_faces_that_only_colour_shows() {
    let spec = synthetic(14, 2);
    let (grey_set, _) = make_training_set_with_truth(&spec).unwrap();
    let set = isoluminant(&grey_set, 2);
    // The grey view of these images is flat: no grey model can find the face.
    let ex0 = &set.examples[0];
    let facecap_aam::ImagePyramid::Rgb(levels) = &ex0.pyramid else {
        panic!()
    };
    let luma = facecap_aam::FrameImage::Rgb(levels[0].clone()).to_grey();
    let (lo, hi) = luma
        .data()
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    assert!(hi - lo < 0.5, "luma spans {lo}..{hi}");

    let s = BuildSettings {
        channels: facecap_aam::TextureChannels::Rgb,
        ..settings(2)
    };
    let model = AamModel::build(&set, &s, &mut |_, _, _| {}).unwrap();
    let l0 = &model.levels[0];
    assert_eq!(l0.channels, 3);
    assert_eq!(l0.n_samples(), 3 * l0.frame.num_samples());
    assert!(
        l0.texture.n_modes() >= 2,
        "{} texture modes",
        l0.texture.n_modes()
    );
    // The model survives its file.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rgb.amf");
    model.save(&path).unwrap();
    let model = AamModel::load(&path).unwrap();
    assert_eq!(model.settings.channels, facecap_aam::TextureChannels::Rgb);
    assert!(model.describe().contains("rgb"), "{}", model.describe());

    let mut fitter = Fitter::new(&model, FitSettings::default());
    let (median, largest) = over_draws("worst RGB fit (px)", |seed| {
        let spec = SyntheticSpec {
            seed,
            ..synthetic(14, 2)
        };
        let (grey_set, _) = make_training_set_with_truth(&spec).unwrap();
        let set = isoluminant(&grey_set, 2);
        let model = AamModel::build(&set, &s, &mut |_, _, _| {}).unwrap();
        worst_fit(&mut Fitter::new(&model, FitSettings::default()), &set, 4)
    });
    // Measured: 0.948, 0.243, 0.194, 0.128, 0.156 px (SplitMix64 sets: 0.261, 0.112,
    // 1.682, 0.116, 0.180).
    assert!(median < 0.5, "median over draws {median:.3} px");
    assert!(largest < 2.0, "worst draw {largest:.3} px");

    // A pyramid must already have the model's channels (`Fitter::pyramid` and the
    // tracker convert frames): a grey pyramid is refused with a message.
    let grey_pyr = &grey_set.examples[0].pyramid;
    let st = fitter.state_from_xy(&ex0.shape.xy().points).unwrap();
    let e = fitter.fit(grey_pyr, &st).unwrap_err();
    assert!(e.to_string().contains("channel"), "{e}");
}

#[test]
fn robust_search_resists_an_occluder() {
    let (median, largest) = over_draws("robust / plain mean error, occluded", |seed| {
        let (plain, robust) = occluded_errors(&SyntheticSpec {
            seed,
            ..synthetic(14, 2)
        });
        robust / plain
    });
    // Measured: 0.748, 0.689, 0.733, 0.664, 0.672 (SplitMix64 sets: 0.602, 0.734, 0.763,
    // 0.644, 0.796; on their draw of seed 7 alone the bound was once set at 0.7: plain
    // 4.41 px, robust 2.65 px).
    assert!(median < 0.75, "median over draws {median:.3}");
    assert!(largest < 0.85, "worst draw {largest:.3}");
    // On the clean images the robust search still lands on the truth.
    let (median, largest) = over_draws("worst robust fit, clean (px)", |seed| {
        let spec = SyntheticSpec {
            seed,
            ..synthetic(14, 2)
        };
        let (set, model) = build(&spec, &settings(2));
        let mut fitter = Fitter::new(
            &model,
            FitSettings {
                robust: Some(1.5),
                ..FitSettings::default()
            },
        );
        worst_fit(&mut fitter, &set, 5)
    });
    // Measured: 0.215, 0.128, 0.043, 0.120, 1.520 px (SplitMix64 sets: 0.087, 0.094,
    // 0.191, 0.104, 0.100).
    assert!(
        median < 0.5,
        "clean images, robust: median over draws {median:.3} px"
    );
    assert!(
        largest < 2.0,
        "clean images, robust: worst draw {largest:.3} px"
    );
}

/// The mean errors (px) of plain and robust fits (Huber, 1.5) of the first five faces of
/// `spec`'s set, each with a flat bright block over a cheek and mouth corner, from
/// AAM-API's eight starts.
fn occluded_errors(spec: &SyntheticSpec) -> (f64, f64) {
    let (set, model) = build(spec, &settings(2));
    // Occlude a block over one cheek and mouth corner of each test face with a flat
    // bright patch the model has never seen.
    let occluded: Vec<(facecap_aam::ImagePyramid, facecap_core::shape::Shape2)> = set
        .examples
        .iter()
        .take(5)
        .map(|ex| {
            let facecap_aam::ImagePyramid::Grey(p) = &ex.pyramid else {
                panic!()
            };
            let mut img = p.levels()[0].clone();
            let truth = ex.shape.xy();
            let (lo, hi) = truth.bounds().unwrap();
            let (w, h) = (hi.x - lo.x, hi.y - lo.y);
            for y in (lo.y + 0.6 * h) as usize..(lo.y + 0.9 * h) as usize {
                for x in (lo.x + 0.6 * w) as usize..(lo.x + 0.9 * w) as usize {
                    if let Some(v) = img.get_mut(x, y) {
                        *v = 250.0;
                    }
                }
            }
            (facecap_aam::ImagePyramid::grey(img, 2).unwrap(), truth)
        })
        .collect();
    let mean_error = |robust: Option<f64>| -> f64 {
        let mut fitter = Fitter::new(
            &model,
            FitSettings {
                robust,
                ..FitSettings::default()
            },
        );
        let mut sum = 0.0;
        let mut n = 0.0;
        for (pyr, truth) in &occluded {
            for start in Start::aam_api_set() {
                let st = perturbed_state(&fitter, truth, &start, false).unwrap();
                let r = fitter.fit(pyr, &st).unwrap();
                sum += point_to_point(&r.shape.xy(), truth).unwrap();
                n += 1.0;
            }
        }
        sum / n
    };
    let plain = mean_error(None);
    let robust = mean_error(Some(1.5));
    eprintln!("occluded: plain {plain:.3} px, robust {robust:.3} px");
    (plain, robust)
}

#[test]
fn tracker_finds_a_face_that_jumps_in_the_frame_where_it_jumps() {
    let spec = synthetic(14, 2);
    let (_set, model) = build(&spec, &calibrated(2));
    let frame = |tx: f64, ty: f64| {
        let truth = facecap_aam::synthetic::SyntheticTruth {
            b: [0.0, 0.0],
            t: [0.0, 0.0],
            pose: (1.0, 0.0, tx, ty),
        };
        let (img, shape) = facecap_aam::synthetic::render(&spec, &truth, 1.0, 0.0).unwrap();
        (
            named(facecap_aam::FrameImage::Grey(img), format!("{tx}")),
            shape,
        )
    };
    // Two frames on the left, then the face jumps 31 px to the right. No face detector:
    // the synthetic pattern is no face it can see, and a fit that the grid alone finds
    // where a detector saw nothing is held to a stricter limit (the right fits' 99.5th
    // percentile) than this test is about.
    let frames = [frame(-16.0, 0.0), frame(-15.0, 0.0), frame(16.0, 0.0)];
    let run = |reinit_on_loss: bool| {
        let mut tracker = Tracker::new(
            &model,
            TrackSettings {
                reinit_on_loss,
                detector: None,
                ..TrackSettings::default()
            },
        )
        .unwrap();
        frames
            .iter()
            .map(|(f, truth)| {
                let t = tracker.track(f).unwrap();
                (
                    point_to_point(&t.fit.shape.xy(), &truth.xy()).unwrap(),
                    t.status,
                )
            })
            .collect::<Vec<_>>()
    };
    let with = run(true);
    let without = run(false);
    for (i, (e, status)) in with.iter().enumerate() {
        assert!(*e < 1.0, "frame {i}: {e:.3} px ({status:?})");
        assert_ne!(*status, FrameStatus::Lost, "frame {i}");
    }
    // Without the immediate re-initialisation the jump frame is lost.
    assert_eq!(without[2].1, FrameStatus::Lost, "{without:?}");
    assert!(without[2].0 > 5.0, "{without:?}");
}

/// A fit that only the grid search found, in a frame where the face detector looked and
/// saw no face (the synthetic pattern is no face it can see), is held to the right fits'
/// 99.5th percentile of the calibration where that is below `T` (the grid's best fit on a
/// frame without a face can pass `T`); without a detector the limit is `T`.
#[test]
fn a_grid_fit_where_the_detector_saw_no_face_is_held_to_the_right_fits_limit() {
    let spec = SyntheticSpec {
        images: 14,
        levels: 2,
        ..SyntheticSpec::default()
    };
    let (_set, model) = build(&spec, &calibrated(2));
    let loss = model.loss_calibration();
    assert!(
        loss.right_high < loss.threshold,
        "the right fits' 99.5th percentile {} is under T {}",
        loss.right_high,
        loss.threshold
    );
    let truth = facecap_aam::synthetic::SyntheticTruth {
        b: [0.5, 0.0],
        t: [0.0, 0.0],
        pose: (1.0, 0.0, 2.0, -1.0),
    };
    let (img, _) = facecap_aam::synthetic::render(&spec, &truth, 1.0, 0.0).unwrap();
    let frame = named(facecap_aam::FrameImage::Grey(img), "face");
    for (detector, limit) in [
        (TrackSettings::default().detector, loss.right_high),
        (None, loss.threshold),
    ] {
        let with = detector.is_some();
        let mut tracker = Tracker::new(
            &model,
            TrackSettings {
                detector,
                ..TrackSettings::default()
            },
        )
        .unwrap();
        let t = tracker.track(&frame).unwrap();
        assert_eq!(t.source, Source::Grid, "detector {with}: {t:?}");
        assert_eq!(t.limit, limit, "detector {with}");
        assert_eq!(t.status == FrameStatus::Lost, t.score > limit, "{t:?}");
    }
}

/// The set converted to another texture channel kind (edge features of the grey images).
fn with_channels(
    set: &TrainingSet,
    channels: facecap_aam::TextureChannels,
    levels: usize,
) -> TrainingSet {
    let mut out = set.clone();
    for e in &mut out.examples {
        let facecap_aam::ImagePyramid::Grey(p) = &e.pyramid else {
            panic!("synthetic sets are grey")
        };
        let frame = facecap_aam::FrameImage::Grey(p.levels()[0].clone());
        e.pyramid = facecap_aam::ImagePyramid::with_channels(&frame, channels, levels).unwrap();
    }
    out
}

#[test]
fn edge_model_fits_perturbed_faces_and_survives_its_amf() {
    let spec = synthetic(14, 2);
    let (grey, _) = make_training_set_with_truth(&spec).unwrap();
    let set = with_channels(&grey, facecap_aam::TextureChannels::Edge, 2);
    let s = BuildSettings {
        channels: facecap_aam::TextureChannels::Edge,
        ..settings(2)
    };
    let model = AamModel::build(&set, &s, &mut |_, _, _| {}).unwrap();
    assert_eq!(
        model.levels[0].n_samples(),
        2 * model.levels[0].frame.num_samples()
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("edge.amf");
    model.save(&path).unwrap();
    let model = AamModel::load(&path).unwrap();
    assert_eq!(model.settings.channels, facecap_aam::TextureChannels::Edge);
    let mut fitter = Fitter::new(&model, FitSettings::default());
    let worst = worst_fit(&mut fitter, &set, 5);
    assert!(worst < 0.5, "worst edge-feature fit {worst:.3} px");
    // A grey pyramid is refused by an edge model.
    let e = fitter.fit(
        &grey.examples[0].pyramid,
        &fitter.mean_state(model.shape.mean_pose),
    );
    assert!(e.unwrap_err().to_string().contains("channel"));
}

#[test]
fn mirrored_copies_sample_what_the_mirror_image_shows() {
    // Width 160 is divisible by 4: every level of the mirror image's pyramid is exactly
    // the mirrored level.
    let spec = synthetic(6, 3);
    let (grey, _) = make_training_set_with_truth(&spec).unwrap();
    let mean: Vec<Vector2<f64>> = (0..grey.examples[0].shape.len())
        .map(|i| {
            grey.examples
                .iter()
                .map(|e| Vector2::new(e.shape.points[i].x, e.shape.points[i].y))
                .sum::<Vector2<f64>>()
                / grey.examples.len() as f64
        })
        .collect();
    let mirror = facecap_core::shape::mirror_correspondence(&mean, 0.1).unwrap();
    assert_eq!(
        mirror,
        vec![6, 5, 4, 3, 2, 1, 0, 11, 10, 9, 8, 7, 13, 12, 14, 16, 15]
    );
    for channels in [
        facecap_aam::TextureChannels::Grey,
        facecap_aam::TextureChannels::Edge,
    ] {
        let set = with_channels(&grey, channels, 3);
        let s = BuildSettings {
            channels,
            ..settings(3)
        };
        let model = AamModel::build(&set, &s, &mut |_, _, _| {}).unwrap();
        let e = &set.examples[1];
        let copy = e.mirrored_copy(&mirror).unwrap();
        let back = copy.mirrored_copy(&mirror).unwrap();
        assert!(copy.mirrored && !back.mirrored);
        for (p, q) in back.shape.points.iter().zip(&e.shape.points) {
            assert!((p - q).norm() < 1e-9);
        }
        // The mirror image itself, and its pyramid.
        let facecap_aam::ImagePyramid::Grey(p) = &grey.examples[1].pyramid else {
            panic!()
        };
        let g = &p.levels()[0];
        let flipped = facecap_core::imageops::ImageF32::from_fn(g.width(), g.height(), |x, y| {
            g.get(g.width() - 1 - x, y).unwrap()
        });
        let fp = facecap_aam::ImagePyramid::with_channels(
            &facecap_aam::FrameImage::Grey(flipped),
            channels,
            3,
        )
        .unwrap();
        for (l, lm) in model.levels.iter().enumerate() {
            let pts: Vec<Vector2<f64>> = copy
                .shape
                .points
                .iter()
                .map(|p| facecap_aam::model::level_point(Vector2::new(p.x, p.y), l))
                .collect();
            let mut warp = facecap_core::warp::PiecewiseAffine::default();
            let (mut a, mut b) = (vec![0.0; lm.n_samples()], vec![0.0; lm.n_samples()]);
            let norm = s.normalisation;
            lm.sample(&mut warp, copy.level(l).unwrap(), &pts, norm, &mut a)
                .unwrap();
            lm.sample(&mut warp, fp.level(l).unwrap(), &pts, norm, &mut b)
                .unwrap();
            let worst = a
                .iter()
                .zip(&b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0f32, f32::max);
            assert!(worst < 1e-3, "{channels:?} level {l}: {worst}");
        }
    }
    // A mirrored model: twice the examples, the same faces fitted.
    let s = BuildSettings {
        mirror: facecap_aam::settings::Mirror::Always,
        ..settings(2)
    };
    let set2 = with_channels(&grey, facecap_aam::TextureChannels::Grey, 2);
    let model = AamModel::build(&set2, &s, &mut |_, _, _| {}).unwrap();
    assert_eq!(model.training.len(), set2.examples.len());
    let mut fitter = Fitter::new(&model, FitSettings::default());
    for ex in &set2.examples {
        let truth = ex.shape.xy();
        let st = perturbed_state(&fitter, &truth, &Start::aam_api_set()[0], false).unwrap();
        let r = fitter.fit(&ex.pyramid, &st).unwrap();
        let err = point_to_point(&r.shape.xy(), &truth).unwrap();
        assert!(err < 0.5, "mirrored model: {err:.3} px");
    }
}

/// A frame made in memory with this name.
fn named(image: facecap_aam::FrameImage, name: impl Into<String>) -> Frame {
    Frame {
        name: name.into(),
        ..Frame::new(image, 0)
    }
}

/// A model holding a number a reader would refuse is not written (absurd training data
/// made a model that `aam-build describe` then could not read).
#[test]
fn a_model_that_would_not_read_back_is_not_written() {
    let (_, mut model) = build(&synthetic(8, 1), &settings(1));
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("m.amf");
    model.save(&p).unwrap();
    let before = std::fs::read(&p).unwrap();
    model.levels[0].training_error = f64::NAN;
    let e = model.save(&p).unwrap_err().to_string();
    assert!(
        e.contains("m.amf") && e.contains("would not read back"),
        "{e}"
    );
    assert_eq!(std::fs::read(&p).unwrap(), before, "the old model stays");
}

/// A model file whose sections contradict each other (edited, checksums recomputed) is
/// refused on load: a level section its settings do not count, a scheme of another
/// point count, a section this version does not write.
#[test]
fn a_model_whose_sections_disagree_is_refused() {
    use facecap_aam::amf::Container;
    let (_, model) = build(&synthetic(8, 2), &settings(2));
    let p = std::path::Path::new("m.amf");
    let c = model.to_container();
    type Edit<'a> = &'a dyn Fn(&str, &[u8]) -> Option<Vec<u8>>;
    let edited = |f: Edit, extra: Option<(&str, Vec<u8>)>| {
        let mut out = Container::new("AAM");
        for tag in c.tags() {
            let bytes = c.section(tag).unwrap();
            if let Some(b) = f(tag, bytes) {
                out.push(tag, b);
            }
        }
        if let Some((t, b)) = extra {
            out.push(t, b);
        }
        AamModel::from_container(&out, p)
            .map(|_| ())
            .unwrap_err()
            .to_string()
    };
    let same = |_: &str, b: &[u8]| Some(b.to_vec());
    let level1 = c.section("LEVEL1").unwrap().to_vec();
    let e = edited(&same, Some(("LEVEL2", level1)));
    assert!(
        e.contains("section 'LEVEL2', but its settings say 2 levels"),
        "{e}"
    );
    let e = edited(&same, Some(("NOTES", b"x".to_vec())));
    assert!(e.contains("unknown section 'NOTES'"), "{e}");
    let with_scheme = |tag: &str, b: &[u8]| {
        if tag != "SETTINGS" {
            return Some(b.to_vec());
        }
        let mut s = model.settings.clone();
        s.scheme = Some("imm-73".into());
        let mut w = facecap_aam::amf::ByteWriter::new();
        w.str(&s.to_toml());
        Some(w.into_bytes())
    };
    let e = edited(&with_scheme, None);
    assert!(e.contains("scheme 'imm-73' (73 points)"), "{e}");
    // The file as written loads.
    AamModel::from_container(&c, p).unwrap();
}
