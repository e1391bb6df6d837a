//! The database generator: subjects × expressions as stereo pairs, random mixtures,
//! a webcam sequence and chessboard scenes, with every file of ground truth and a
//! manifest.
//!
//! # Layout of the output folder
//! ```text
//! manifest.json                 every parameter, the seed, and the list of items
//! rig.ini, rig.yml              the stereo rig (SVS parameter file, OpenCV YAML)
//! facecap-sparse.toml           the landmark scheme used
//! faces/NAME.left.png           left image (grey 8-bit, or RGB with --colour)
//! faces/NAME.right.png          right image
//! faces/NAME.asf                left-image landmarks (AAM-API, relative coordinates)
//! faces/NAME.asf3d              the true training shape (see output::training_shape)
//! faces/NAME.gt.json            3D landmarks (mm, left camera frame), 2D per view,
//!                               visibility, weights, pose, light
//! sequence/webcam.json          the webcam (intrinsics, distortion, image size)
//! sequence/frame_NNNN.png/.asf/.gt.json   the tracking sequence
//! chessboards/board_NN.*        planar chessboard pairs (see crate::chessboard)
//! chessboards/corner.*          the right-angle corner target
//! ```
//! `NAME` is `sSS_EXPRESSION` (e.g. `s01_happiness`) or `sSS_mixNN` for random mixtures.
//!
//! # Determinism
//! All random choices are drawn up front from streams derived from the seed and the
//! item's identity ([`Rng::derive`]), items are rendered in parallel but each only from
//! its own parameters, and files are written whole and atomically: the same seed and
//! options give byte-identical files whatever the thread count.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::SynthError;
use crate::camera::StereoRig;
use crate::chessboard::{self, BoardScene};
use crate::expression::{Expression, Weights, blend, random_mixture};
use crate::head::{Head, ProceduralFace, Subject};
use crate::output::{
    self, annotation, scheme_point_info, training_shape, write_asf, write_asf3d, write_json,
    write_png,
};
use crate::raster::{Background, RenderOptions};
use crate::rig::{RigKind, webcam};
use crate::scene::{self, HeadPose, LandmarkTruth, Look, mono_view, render_shot, stereo_views};
use facecap_core::rng::Rng;

/// Which head to render.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum HeadChoice {
    /// The project's own procedural head.
    Procedural,
    /// The ICT-FaceKit head from the given folder.
    Ict { dir: PathBuf },
}

/// The background choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BackgroundChoice {
    Plain,
    Textured,
}

facecap_core::with_defaults! {
    /// Every parameter of a database (written to the manifest).
    #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
    pub struct DatabaseConfig {
        pub seed: u64 = 1,
        pub head: HeadChoice = HeadChoice::Procedural,
        /// Number of subjects (subject 0 is the default head).
        pub subjects: usize = 3,
        /// Expressions rendered for every subject.
        pub expressions: Vec<Expression> = Expression::ALL.to_vec(),
        /// Strength of the expressions (1 = the FACS prototype).
        pub strength: f64 = 1.0,
        /// Random expression mixtures per subject.
        pub mixtures: usize = 0,
        pub rig: RigKind = RigKind::Rectified,
        pub supersampling: u32 = 3,
        /// RGB images instead of grey.
        pub colour: bool = false,
        pub background: BackgroundChoice = BackgroundChoice::Textured,
        /// Frames of the webcam sequence (0 = none).
        pub sequence_frames: usize = 0,
        /// Planar chessboard pairs (0 = none).
        pub chessboards: usize = 0,
        /// Render the right-angle corner target.
        pub corner_target: bool = false,
        /// Samples per pixel and axis of the chessboard ray tracer (edges get 4x more).
        pub board_supersampling: u32 = 4,
        /// Skip the face pairs (only sequence / chessboards).
        pub no_faces: bool = false,
        /// The landmark scheme (facecap-sparse).
        pub scheme: String = "facecap-sparse".into(),
        /// Scale of the face pairs' random head rotations (1: yaw ±6°, pitch ±5°, roll ±4°).
        #[serde(default = "one")]
        pub pose_spread: f64 = 1.0,
    }
}

fn one() -> f64 {
    1.0
}

/// One face pair of the manifest.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FaceItem {
    pub name: String,
    pub subject: usize,
    /// Expression name, or `"mixture"`.
    pub expression: String,
    pub strength: f64,
    pub weights: Weights,
    pub pose: HeadPose,
    pub light: crate::raster::Light,
}

/// The ground-truth file of a face pair or frame (`*.gt.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FaceTruthFile {
    pub format: String,
    /// What the numbers mean.
    pub conventions: String,
    pub scheme: String,
    pub item: FaceItem,
    /// Image file per view (relative to this file).
    pub images: Vec<String>,
    pub landmarks: LandmarkTruth,
    /// For unrectified rigs: the 3D points in the rectified left camera frame (R1 X).
    pub points_rectified_left_mm: Option<Vec<[f64; 3]>>,
}

/// The manifest (`manifest.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    pub generator: String,
    pub version: String,
    pub config: DatabaseConfig,
    pub subjects: Vec<Subject>,
    pub faces: Vec<FaceItem>,
    pub sequence: Vec<FaceItem>,
    pub chessboards: Vec<BoardScene>,
    pub files: Vec<String>,
}

/// Progress: (stage, done, total).
pub type Progress<'a> = &'a (dyn Fn(&str, usize, usize) + Sync);

const CONVENTIONS: &str = "3D points in mm in the left camera frame (x right, y down, z forward; the rig's reference frame); pixels through the lens with the centre of the top-left pixel at (0, 0); visibility from the z-buffer with a 3 mm tolerance";

/// Writes every item in parallel with `write`, reporting each one done to `progress` as
/// `stage`.
fn write_all<T: Sync>(
    stage: &str,
    items: &[T],
    progress: Progress,
    write: impl Fn(&T) -> Result<(), SynthError> + Sync + Send,
) -> Result<(), SynthError> {
    let done = std::sync::atomic::AtomicUsize::new(0);
    items
        .par_iter()
        .map(|item| {
            write(item)?;
            let d = done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1;
            progress(stage, d, items.len());
            Ok(())
        })
        .collect::<Result<Vec<()>, SynthError>>()?;
    Ok(())
}

/// Lists `folder/NAME.EXT` in `files` for each of `names` and each of `exts`.
fn list_files<'a>(
    files: &mut Vec<String>,
    folder: &str,
    names: impl Iterator<Item = &'a String>,
    exts: &[&str],
) {
    for name in names {
        for ext in exts {
            files.push(format!("{folder}/{name}.{ext}"));
        }
    }
}

/// Generates a database into `out` (created if needed).
pub fn generate(
    config: &DatabaseConfig,
    out: &Path,
    progress: Progress,
) -> Result<Manifest, SynthError> {
    if config.supersampling == 0 || config.supersampling > 8 {
        return Err(SynthError::Invalid(format!(
            "supersampling {} is not in 1..=8",
            config.supersampling
        )));
    }
    if !(config.strength.is_finite() && config.strength >= 0.0) {
        return Err(SynthError::Invalid(format!(
            "strength {} is not a non-negative number",
            config.strength
        )));
    }
    let scheme = facecap_core::scheme::Scheme::builtin_or_file(&config.scheme)
        .map_err(|e| SynthError::Invalid(format!("scheme '{}': {e}", config.scheme)))?;
    let names: Vec<String> = scheme
        .names()
        .ok_or_else(|| {
            SynthError::Invalid(format!("scheme '{}' has no point names", config.scheme))
        })?
        .to_vec();
    let info = scheme_point_info(&scheme);
    for d in ["faces", "sequence", "chessboards"] {
        let p = out.join(d);
        std::fs::create_dir_all(&p).map_err(|source| SynthError::Io { path: p, source })?;
    }
    let rig = config.rig.rig();
    let mut files: Vec<String> = Vec::new();
    let rect = facecap_camera::rectify::Rectification::compute(&rig, &Default::default()).ok();
    for name in ["rig.ini", "rig.yml"] {
        let p = out.join(name);
        facecap_camera::files::write_rig(&p, &rig)
            .map_err(|e| SynthError::Format(format!("{}: {e}", p.display())))?;
        files.push(name.into());
    }
    let scheme_text = match facecap_core::scheme::Scheme::builtin_text(&config.scheme) {
        Some(t) => Some(t.to_string()),
        None => std::fs::read_to_string(&config.scheme).ok(),
    };
    if let Some(text) = scheme_text {
        let name = format!("{}.toml", scheme.name());
        output::write_bytes(&out.join(&name), text.as_bytes())?;
        files.push(name);
    }

    // Subjects and their heads.
    let subjects: Vec<Subject> = (0..config.subjects)
        .map(|i| Subject::generate(config.seed, i))
        .collect();
    let needs_heads = (!config.no_faces && config.subjects > 0) || config.sequence_frames > 0;
    progress("heads", 0, subjects.len());
    let heads: Vec<Box<dyn Head>> = if needs_heads {
        build_heads(&config.head, &subjects)?
    } else {
        Vec::new()
    };
    progress("heads", subjects.len(), subjects.len());
    let landmark_ids = landmark_ids(&heads, &names, &config.scheme)?;

    // Face pairs: parameters first (deterministic), then render in parallel.
    let mut faces: Vec<FaceItem> = Vec::new();
    if !config.no_faces {
        for s in &subjects {
            let mut jobs: Vec<(String, String, f64, Weights)> = config
                .expressions
                .iter()
                .map(|e| {
                    (
                        format!("s{:02}_{}", s.index, e.name()),
                        e.name().to_string(),
                        config.strength,
                        e.weights(config.strength),
                    )
                })
                .collect();
            for m in 0..config.mixtures {
                let mut rng = Rng::derive(config.seed, "mixture", (s.index * 1000 + m) as u64);
                jobs.push((
                    format!("s{:02}_mix{:02}", s.index, m),
                    "mixture".into(),
                    1.0,
                    random_mixture(&mut rng),
                ));
            }
            for (name, expression, strength, weights) in jobs {
                let mut rng = Rng::derive(config.seed, &format!("face/{name}"), 0);
                let mut pose = scene::random_stereo_pose(&mut rng, rig.baseline());
                pose.yaw_deg *= config.pose_spread;
                pose.pitch_deg *= config.pose_spread;
                pose.roll_deg *= config.pose_spread;
                let light = scene::random_light(&mut rng);
                faces.push(FaceItem {
                    name,
                    subject: s.index,
                    expression,
                    strength,
                    weights,
                    pose,
                    light,
                });
            }
        }
    }
    let look_for = |light: crate::raster::Light, seed_name: &str| Look {
        light,
        background: background(config, seed_name),
        options: RenderOptions {
            supersampling: config.supersampling,
            band_rows: 8,
        },
    };
    let views = stereo_views(&rig);
    let writer = FaceWriter {
        out,
        info: &info,
        scheme: &config.scheme,
        colour: config.colour,
    };
    progress("faces", 0, faces.len());
    write_all("faces", &faces, progress, |item| {
        let head = heads[item.subject].as_ref();
        let shot = render_shot(
            head,
            &names,
            &landmark_ids[item.subject],
            &item.weights,
            &item.pose,
            &views,
            &look_for(item.light, &item.name),
        );
        writer.face("faces", item, &shot, &rig, rect.as_ref())
    })?;
    let face_files = ["left.png", "right.png", "asf", "asf3d", "gt.json"];
    let listed = faces.iter().map(|f| &f.name);
    list_files(&mut files, "faces", listed, &face_files);

    // Webcam sequence: subject 0 going through expressions with small in-plane motion.
    let mut sequence = Vec::new();
    if config.sequence_frames > 0 && !heads.is_empty() {
        let cam = webcam();
        let (w, h) = (640, 480);
        let p = out.join("sequence/webcam.json");
        write_json(
            &p,
            &serde_json::json!({
                "camera": cam, "width": w, "height": h,
                "conventions": CONVENTIONS,
            }),
        )?;
        files.push("sequence/webcam.json".into());
        let keys = [
            Expression::Neutral,
            Expression::Happiness,
            Expression::Neutral,
            Expression::Surprise,
            Expression::Sadness,
            Expression::Neutral,
            Expression::Anger,
            Expression::Disgust,
            Expression::Fear,
            Expression::Neutral,
        ];
        let n = config.sequence_frames;
        let mut light_rng = Rng::derive(config.seed, "sequence/light", 0);
        let light = scene::random_light(&mut light_rng);
        for i in 0..n {
            let t = if n > 1 {
                i as f64 / (n - 1) as f64
            } else {
                0.0
            };
            let seg = t * (keys.len() - 1) as f64;
            let k = (seg.floor() as usize).min(keys.len() - 2);
            let u = seg - k as f64;
            let u = u * u * (3.0 - 2.0 * u);
            let weights = blend(
                &keys[k].weights(config.strength),
                &keys[k + 1].weights(config.strength),
                u,
            );
            let ph = 2.0 * std::f64::consts::PI * t;
            let mut pose = HeadPose::facing(
                12.0 * libm::sin(ph),
                15.0 + 8.0 * libm::sin(2.0 * ph + 0.5),
                480.0 + 40.0 * libm::sin(ph * 1.5),
            );
            pose.roll_deg = 8.0 * libm::sin(ph * 2.0 + 1.0);
            sequence.push(FaceItem {
                name: format!("frame_{i:04}"),
                subject: 0,
                expression: if u < 0.5 {
                    keys[k].name()
                } else {
                    keys[k + 1].name()
                }
                .to_string(),
                strength: config.strength,
                weights,
                pose,
                light,
            });
        }
        let view = [mono_view(cam, w, h)];
        write_all("sequence", &sequence, progress, |item| {
            let shot = render_shot(
                heads[0].as_ref(),
                &names,
                &landmark_ids[0],
                &item.weights,
                &item.pose,
                &view,
                &look_for(item.light, "sequence"),
            );
            writer.frame(item, &shot)
        })?;
        let frame_files = ["png", "asf", "gt.json"];
        let listed = sequence.iter().map(|f| &f.name);
        list_files(&mut files, "sequence", listed, &frame_files);
    }

    // Chessboards.
    let mut boards = Vec::new();
    for i in 0..config.chessboards {
        let mut rng = Rng::derive(config.seed, "chessboard", i as u64);
        boards.push(chessboard::random_planar_scene(
            &mut rng,
            &format!("board_{i:02}"),
        ));
    }
    if config.corner_target {
        boards.push(chessboard::corner_target_scene("corner"));
    }
    write_all("chessboards", &boards, progress, |b| {
        chessboard::write_scene(out, b, &rig, config.board_supersampling.max(1))
    })?;
    let board_files = ["left.png", "right.png", "gt.json"];
    let listed = boards.iter().map(|b| &b.name);
    list_files(&mut files, "chessboards", listed, &board_files);

    let manifest = Manifest {
        generator: "face-synth".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        config: config.clone(),
        subjects,
        faces,
        sequence,
        chessboards: boards,
        files,
    };
    write_json(&out.join("manifest.json"), &manifest)?;
    Ok(manifest)
}

fn background(config: &DatabaseConfig, name: &str) -> Background {
    match config.background {
        BackgroundChoice::Plain => Background::default(),
        BackgroundChoice::Textured => {
            // One wall pattern per database (cached), placed and coloured per item.
            let mut rng = Rng::derive(config.seed, &format!("background/{name}"), 0);
            let g = rng.range(0.3, 0.5) as f32;
            Background::Textured {
                distance: rng.range(900.0, 1300.0),
                rgb: [
                    g,
                    g * rng.range(0.95, 1.05) as f32,
                    g * rng.range(0.9, 1.1) as f32,
                ],
                contrast: rng.range(0.15, 0.3) as f32,
                scale_mm: 60.0,
                seed: config.seed,
                offset_mm: [rng.range(-300.0, 300.0), rng.range(-300.0, 300.0)],
            }
        }
    }
}

/// The vertex of each of a scheme's landmarks (`names`) on each head; an error naming
/// the head and the landmarks it lacks.
pub fn landmark_ids(
    heads: &[Box<dyn Head>],
    names: &[String],
    scheme: &str,
) -> Result<Vec<Vec<u32>>, SynthError> {
    heads
        .iter()
        .map(|h| {
            let missing = crate::head::missing_landmarks(h.as_ref(), names);
            if !missing.is_empty() {
                return Err(SynthError::Invalid(format!(
                    "the {} head lacks landmarks of scheme '{scheme}': {}",
                    h.kind(),
                    missing.join(", ")
                )));
            }
            Ok(names.iter().filter_map(|n| h.landmark(n)).collect())
        })
        .collect()
}

/// Builds one head per subject.
pub fn build_heads(
    head: &HeadChoice,
    subjects: &[Subject],
) -> Result<Vec<Box<dyn Head>>, SynthError> {
    match head {
        HeadChoice::Procedural => Ok(subjects
            .par_iter()
            .map(|s| Box::new(ProceduralFace::new(s)) as Box<dyn Head>)
            .collect()),
        HeadChoice::Ict { dir } => {
            let model = std::sync::Arc::new(crate::ict::IctModel::load(dir)?);
            Ok(subjects
                .par_iter()
                .map(|s| Box::new(crate::ict::IctFace::new(model.clone(), s)) as Box<dyn Head>)
                .collect())
        }
    }
}

/// Where and how a database's face pictures and their ground truth are written.
struct FaceWriter<'a> {
    out: &'a Path,
    info: &'a [facecap_core::shape::PointInfo],
    scheme: &'a str,
    colour: bool,
}

impl FaceWriter<'_> {
    /// A stereo face in folder `dir`: both pictures, the left annotation, the training
    /// shape and the ground truth.
    fn face(
        &self,
        dir: &str,
        item: &FaceItem,
        shot: &scene::Shot,
        rig: &StereoRig,
        rect: Option<&facecap_camera::rectify::Rectification>,
    ) -> Result<(), SynthError> {
        let base = self.out.join(dir);
        let left = format!("{}.left.png", item.name);
        let right = format!("{}.right.png", item.name);
        write_png(&base.join(&left), &shot.frames[0], self.colour)?;
        write_png(&base.join(&right), &shot.frames[1], self.colour)?;
        let (w, h) = (rig.image_size.width, rig.image_size.height);
        let ann = annotation(&shot.truth.pixels[0], self.info, Some(&left));
        write_asf(&base.join(format!("{}.asf", item.name)), &ann, w, h)?;
        let ts = training_shape(&ann, &shot.truth.points_mm, w, h)?;
        write_asf3d(&base.join(format!("{}.asf3d", item.name)), &ts)?;
        let rectified = match rect {
            Some(r)
                if !(rig.rotation == nalgebra::Matrix3::identity()
                    && rig.left.distortion.is_zero()) =>
            {
                Some(
                    shot.truth
                        .points_mm
                        .iter()
                        .map(|p| {
                            let q = r.r1 * nalgebra::Vector3::from(*p);
                            [q.x, q.y, q.z]
                        })
                        .collect(),
                )
            }
            _ => None,
        };
        let truth = self.truth("face", item, vec![left, right], shot, rectified);
        write_json(&base.join(format!("{}.gt.json", item.name)), &truth)
    }

    /// A webcam frame of the sequence: its picture, annotation and ground truth.
    fn frame(&self, item: &FaceItem, shot: &scene::Shot) -> Result<(), SynthError> {
        let base = self.out.join("sequence");
        let img = format!("{}.png", item.name);
        write_png(&base.join(&img), &shot.frames[0], self.colour)?;
        let ann = annotation(&shot.truth.pixels[0], self.info, Some(&img));
        let (w, h) = (shot.frames[0].width, shot.frames[0].height);
        write_asf(&base.join(format!("{}.asf", item.name)), &ann, w, h)?;
        let truth = self.truth("frame", item, vec![img], shot, None);
        write_json(&base.join(format!("{}.gt.json", item.name)), &truth)
    }

    /// The ground truth file of a `kind` ("face" or "frame") of pictures `images`.
    fn truth(
        &self,
        kind: &str,
        item: &FaceItem,
        images: Vec<String>,
        shot: &scene::Shot,
        points_rectified_left_mm: Option<Vec<[f64; 3]>>,
    ) -> FaceTruthFile {
        FaceTruthFile {
            format: format!("facecap-synth {kind} ground truth 1"),
            conventions: CONVENTIONS.into(),
            scheme: self.scheme.into(),
            item: item.clone(),
            images,
            landmarks: shot.truth.clone(),
            points_rectified_left_mm,
        }
    }
}
