//! Faces over clutter: heads of subjects no model was built from, rendered at chosen face
//! sizes and places over cluttered backgrounds, with the landmark truth, for testing
//! whether a tracker finds and fits a face on any background.
//!
//! Backgrounds are either photographs from a folder (any PNG/JPEG, cropped to the frame's
//! aspect and resized; choose pictures without faces) or procedural clutter
//! ([`clutter_picture`]): a wall gradient with shelves, frames, books, stripes and
//! gratings, cables, text-like rows, noisy texture patches and *distractors*: shaded
//! skin-toned ovals and discs (the colour and outline of a face without its features).
//! Faces are placed anywhere in the frame (the whole head inside), turned towards the
//! camera and then by up to 15° of yaw and 10° of pitch and roll (the pose recorded is
//! the head's, including the turn towards the camera), with a random expression and
//! light.
//!
//! Face width is `2.25` times the outer-eye-corner distance (about cheek to cheek; the
//! ratio on the IMM photographs): the sizes of a set are given in those pixels. Frames
//! are 640x480 for faces up to 300 pixels wide and 1280x960 above.
//!
//! # Files (in the output folder)
//! ```text
//! clutter.json              every parameter and every frame (ClutterManifest)
//! wWWW_NNN.png              the frame (grey, or RGB with colour)
//! wWWW_NNN.asf              the landmark truth (AAM-API, relative coordinates)
//! ```

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rayon::prelude::*;

use crate::SynthError;
use crate::camera::{Camera, Distortion, Intrinsics, Pose};
use crate::database::{HeadChoice, build_heads, landmark_ids};
use crate::expression::Expression;
use crate::head::Subject;
use crate::output::{annotation, scheme_point_info, write_asf, write_json, write_png};
use crate::raster::{Background, Light, RenderOptions, Texture};
use crate::rng::fbm2;
use crate::scene::{HeadPose, Look, mono_view, random_light, render_shot};
use facecap_core::rng::Rng;

/// Face width over the outer-eye-corner distance.
pub const FACE_WIDTH_PER_EYE_DISTANCE: f64 = 2.25;

facecap_core::with_defaults! {
    /// What to generate.
    #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
    pub struct ClutterConfig {
        pub seed: u64 = 1,
        pub head: HeadChoice = HeadChoice::Procedural,
        /// The subjects drawn from (subject indices of the seed; choose ones a model was not
        /// built from).
        pub first_subject: usize = 10,
        pub subjects: usize = 8,
        /// Face widths, pixels.
        pub face_widths: Vec<f64> = vec![40.0, 80.0, 160.0, 320.0, 600.0],
        /// Frames per face width.
        pub frames: usize = 20,
        /// A folder of background photographs (used in turn); `None`: procedural clutter.
        pub backgrounds: Option<PathBuf> = None,
        pub colour: bool = false,
        pub supersampling: u32 = 2,
        pub scheme: String = "facecap-sparse".into(),
    }
}

/// One frame of a clutter set.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClutterFrame {
    pub name: String,
    pub width: u32,
    pub height: u32,
    /// The face width asked for, pixels.
    pub face_width: f64,
    /// The rendered outer-eye-corner distance, pixels.
    pub eye_distance_px: f64,
    pub subject: usize,
    pub expression: String,
    pub pose: HeadPose,
    pub light: Light,
    /// The background: a photograph's file name or `clutter SEED`.
    pub background: String,
}

/// The record of a clutter set (`clutter.json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClutterManifest {
    pub generator: String,
    pub config: ClutterConfig,
    pub frames: Vec<ClutterFrame>,
}

fn camera_for(width: u32) -> Camera {
    let k = width as f64 / 640.0;
    Camera::new(
        Intrinsics::new(
            620.0 * k,
            620.0 * k,
            319.5 * k + 0.5 * (k - 1.0),
            239.5 * k + 0.5 * (k - 1.0),
        ),
        Distortion::default(),
    )
}

/// Pictures of a folder (PNG, JPEG), sorted.
fn picture_files(dir: &Path) -> Result<Vec<PathBuf>, SynthError> {
    let rd = std::fs::read_dir(dir).map_err(|source| SynthError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .map(|e| e.to_string_lossy().to_ascii_lowercase())
                .is_some_and(|e| matches!(e.as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    v.sort();
    if v.is_empty() {
        return Err(SynthError::Invalid(format!(
            "{}: no PNG or JPEG pictures for backgrounds",
            dir.display()
        )));
    }
    Ok(v)
}

/// A photograph as a background texture of `width × height`: the largest centred crop
/// of the frame's aspect, resized (values on the 8-bit scale over 255, as written back).
pub fn load_picture(path: &Path, width: u32, height: u32) -> Result<Texture, SynthError> {
    let img =
        facecap_core::imageops::load_rgb(path).map_err(|e| SynthError::Format(e.to_string()))?;
    let (iw, ih) = img.dimensions();
    if iw == 0 || ih == 0 {
        return Err(SynthError::Invalid(format!(
            "{}: empty picture",
            path.display()
        )));
    }
    let aspect = width as f64 / height as f64;
    let (cw, ch) = if iw as f64 / ih as f64 > aspect {
        (((ih as f64) * aspect).round().max(1.0) as u32, ih)
    } else {
        (iw, ((iw as f64) / aspect).round().max(1.0) as u32)
    };
    let crop = image::imageops::crop_imm(&img, (iw - cw) / 2, (ih - ch) / 2, cw, ch).to_image();
    let resized =
        image::imageops::resize(&crop, width, height, image::imageops::FilterType::Triangle);
    Ok(Texture {
        width: width as usize,
        height: height as usize,
        data: resized
            .pixels()
            .map(|p| {
                [
                    p.0[0] as f32 / 255.0,
                    p.0[1] as f32 / 255.0,
                    p.0[2] as f32 / 255.0,
                ]
            })
            .collect(),
    })
}

/// Procedural clutter of `width × height` (see the module documentation); the same seed
/// gives the same picture.
pub fn clutter_picture(seed: u64, width: usize, height: usize) -> Texture {
    let mut rng = Rng::derive(seed, "clutter", (width * 7919 + height) as u64);
    let (w, h) = (width as f64, height as f64);
    let mut img = vec![[0.0f32; 3]; width * height];
    // The wall: a vertical gradient of a random colour.
    let top = rand_colour(&mut rng, 0.25, 0.8);
    let bottom = rand_colour(&mut rng, 0.2, 0.7);
    for y in 0..height {
        let t = (y as f32 + 0.5) / height as f32;
        for x in 0..width {
            img[y * width + x] = mix(top, bottom, t);
        }
    }
    let n = 30 + rng.below(30) as usize;
    for _ in 0..n {
        let kind = rng.below(9);
        let (cx, cy) = (rng.range(0.0, w), rng.range(0.0, h));
        let (rw, rh) = (rng.range(0.02, 0.3) * w, rng.range(0.02, 0.3) * h);
        let c = rand_colour(&mut rng, 0.05, 0.95);
        let c2 = rand_colour(&mut rng, 0.05, 0.95);
        let angle = rng.range(-0.6, 0.6);
        let period = rng.range(3.0, 25.0);
        let noise_seed = rng.next_u64();
        let (cs, sn) = (angle.cos(), angle.sin());
        paint(&mut img, width, height, cx, cy, rw.max(rh) * 1.5, |x, y| {
            let (dx, dy) = (x - cx, y - cy);
            let (u, v) = (cs * dx + sn * dy, -sn * dx + cs * dy);
            let inside_rect = u.abs() <= rw && v.abs() <= rh;
            let inside_ell = (u / rw).powi(2) + (v / rh).powi(2) <= 1.0;
            match kind {
                // A plain box (shelf, frame, furniture).
                0 | 1 => inside_rect.then_some(c),
                // A frame: the border of a box.
                2 => (inside_rect && (u.abs() > rw * 0.85 || v.abs() > rh * 0.85)).then_some(c),
                // Books: stripes of two colours.
                3 => inside_rect.then(|| {
                    if ((u / period).floor() as i64) % 2 == 0 {
                        c
                    } else {
                        c2
                    }
                }),
                // A grating.
                4 => inside_ell.then(|| {
                    mix(
                        c,
                        c2,
                        0.5 + 0.5 * (u * std::f64::consts::TAU / period).sin() as f32,
                    )
                }),
                // A textured patch (foliage, fabric).
                5 => inside_ell.then(|| {
                    mix(
                        c,
                        c2,
                        (0.5 + fbm2(x / period, y / period, 4, noise_seed)) as f32,
                    )
                }),
                // Text-like rows of small dark blocks.
                6 => (inside_rect
                    && (v / 9.0).rem_euclid(1.0) < 0.55
                    && fbm2(x / 3.0, (v / 9.0).floor(), 1, noise_seed) > -0.1)
                    .then_some(mix(c, [0.05; 3], 0.8)),
                // A cable: a thin line.
                7 => (v.abs() < 1.5 && u.abs() <= rw * 2.0).then_some(mix(c, [0.1; 3], 0.6)),
                // A disc.
                _ => inside_ell.then_some(c),
            }
        });
    }
    // Distractors: skin-toned ovals and discs with a soft texture (hands, arms, a
    // bald head from behind): the colour and outline of a face without its features.
    let m = 2 + rng.below(4) as usize;
    for _ in 0..m {
        let s = rng.range(0.04, 0.2) * h;
        let (cx, cy) = (rng.range(s, w - s), rng.range(s, h - s));
        let skin = [
            rng.range(0.55, 0.85) as f32,
            rng.range(0.4, 0.65) as f32,
            rng.range(0.3, 0.55) as f32,
        ];
        let aspect = rng.range(0.6, 1.0);
        let tex = rng.next_u64();
        paint(&mut img, width, height, cx, cy, 1.1 * s, |x, y| {
            let (u, v) = ((x - cx) / (aspect * s), (y - cy) / s);
            let r2 = u * u + v * v;
            if r2 > 1.0 {
                return None;
            }
            // Shaded like a convex surface, with a faint mottle.
            let k = (1.0 - 0.35 * r2 + 0.08 * fbm2(x / 6.0, y / 6.0, 3, tex)) as f32;
            Some([skin[0] * k, skin[1] * k, skin[2] * k])
        });
    }
    // A little sensor noise over everything.
    let noise = rng.next_u64();
    for (i, p) in img.iter_mut().enumerate() {
        let e = 0.015 * crate::rng::hash2(i as i64, 17, noise) as f32;
        for c in p.iter_mut() {
            *c = (*c + e).clamp(0.0, 1.0);
        }
    }
    Texture {
        width,
        height,
        data: img,
    }
}

fn rand_colour(rng: &mut Rng, lo: f64, hi: f64) -> [f32; 3] {
    let g = rng.range(lo, hi);
    [
        (g * rng.range(0.8, 1.2)).clamp(0.0, 1.0) as f32,
        (g * rng.range(0.8, 1.2)).clamp(0.0, 1.0) as f32,
        (g * rng.range(0.8, 1.2)).clamp(0.0, 1.0) as f32,
    ]
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// Paints `f(x, y)` (pixel centres) over the square of half-side `r` around `(cx, cy)`.
fn paint(
    img: &mut [[f32; 3]],
    w: usize,
    h: usize,
    cx: f64,
    cy: f64,
    r: f64,
    f: impl Fn(f64, f64) -> Option<[f32; 3]>,
) {
    let x0 = (cx - r).floor().max(0.0) as usize;
    let y0 = (cy - r).floor().max(0.0) as usize;
    let x1 = ((cx + r).ceil().max(0.0) as usize).min(w);
    let y1 = ((cy + r).ceil().max(0.0) as usize).min(h);
    for y in y0..y1 {
        for x in x0..x1 {
            if let Some(c) = f(x as f64, y as f64) {
                img[y * w + x] = c;
            }
        }
    }
}

/// Every frame's parameters (deterministic in the seed): size, subject, expression, pose
/// (facing the camera, then a random turn), light and background. `eye_mm`: each subject's
/// outer-eye-corner distance at neutral, mm.
fn plan_frames(
    config: &ClutterConfig,
    eye_mm: &[f64],
    pictures: Option<&[PathBuf]>,
) -> Vec<ClutterFrame> {
    let mut jobs: Vec<ClutterFrame> = Vec::new();
    for &fw in &config.face_widths {
        for k in 0..config.frames {
            let name = format!("w{:03}_{k:03}", fw.round() as u32);
            let mut rng = Rng::derive(config.seed, &format!("clutter/{name}"), 0);
            let (width, height) = if fw <= 300.0 { (640, 480) } else { (1280, 960) };
            let cam = camera_for(width);
            let f = cam.intrinsics.fx;
            let subject = rng.below(config.subjects as u64) as usize;
            let expression = Expression::ALL[rng.below(Expression::ALL.len() as u64) as usize];
            let distance = f * eye_mm[subject] * FACE_WIDTH_PER_EYE_DISTANCE / fw;
            // The face centre anywhere the whole head stays inside the frame.
            let margin = (0.75 * fw).min(0.45 * height as f64);
            let u = rng.range(margin, width as f64 - margin);
            let v = rng.range(margin, height as f64 - margin);
            let mut pose = HeadPose::facing(
                (u - cam.intrinsics.cx) * distance / f,
                (v - cam.intrinsics.cy) * distance / f,
                distance,
            );
            // Rotations relative to the line of sight: a head facing the camera wherever it
            // is in the frame, then a random turn.
            let (yaw, pitch) = facing_camera(pose.position_mm);
            pose.yaw_deg = rng.range(-15.0, 15.0) + yaw;
            pose.pitch_deg = rng.range(-10.0, 10.0) + pitch;
            pose.roll_deg = rng.range(-10.0, 10.0);
            let light = random_light(&mut rng);
            let background = match pictures {
                Some(p) => p[(jobs.len() + rng.below(p.len() as u64) as usize) % p.len()]
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                None => format!("clutter {}", rng.next_u64() % 1_000_000),
            };
            jobs.push(ClutterFrame {
                name,
                width,
                height,
                face_width: fw,
                eye_distance_px: f64::NAN,
                subject: config.first_subject + subject,
                expression: expression.name().into(),
                pose,
                light,
                background,
            });
        }
    }
    jobs
}

/// Creates the output folder and lists the background photographs, if any.
fn prepare(config: &ClutterConfig, out: &Path) -> Result<Option<Vec<PathBuf>>, SynthError> {
    std::fs::create_dir_all(out).map_err(|source| SynthError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    config.backgrounds.as_deref().map(picture_files).transpose()
}

/// Generates a clutter set into `out` (created if needed).
pub fn generate_clutter(
    config: &ClutterConfig,
    out: &Path,
    progress: crate::database::Progress,
) -> Result<ClutterManifest, SynthError> {
    if config.supersampling == 0 || config.supersampling > 8 {
        return Err(SynthError::Invalid(format!(
            "supersampling {} is not in 1..=8",
            config.supersampling
        )));
    }
    if config.subjects == 0 || config.frames == 0 || config.face_widths.is_empty() {
        return Err(SynthError::Invalid(
            "a clutter set needs at least one subject, frame and face width".into(),
        ));
    }
    if let Some(w) = config
        .face_widths
        .iter()
        .find(|w| !(w.is_finite() && **w >= 10.0 && **w <= 1000.0))
    {
        return Err(SynthError::Invalid(format!(
            "face width {w} is not in 10..=1000 pixels"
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
    let [ni, nj] = scheme.normalisation();
    let info = scheme_point_info(&scheme);
    let pictures = prepare(config, out)?;
    let subjects: Vec<Subject> = (0..config.subjects)
        .map(|i| Subject::generate(config.seed, config.first_subject + i))
        .collect();
    let heads = build_heads(&config.head, &subjects)?;
    let ids = landmark_ids(&heads, &names, &config.scheme)?;
    // Each head's outer-eye-corner distance (mm) at neutral, for the distance to put it at.
    let eye_mm: Vec<f64> = heads
        .iter()
        .zip(&ids)
        .map(|(h, id)| {
            let m = h.render_mesh(&Expression::Neutral.weights(1.0), &Pose::identity());
            let (a, b) = (m.positions[id[ni] as usize], m.positions[id[nj] as usize]);
            (a - b).norm()
        })
        .collect();
    // Every frame's parameters first (deterministic), then render in parallel.
    let jobs = plan_frames(config, &eye_mm, pictures.as_deref());
    let done = std::sync::atomic::AtomicUsize::new(0);
    progress("clutter", 0, jobs.len());
    let results: Vec<Result<ClutterFrame, SynthError>> = jobs
        .into_par_iter()
        .map(|mut job| {
            let texture = match &config.backgrounds {
                Some(dir) => load_picture(&dir.join(&job.background), job.width, job.height)?,
                None => {
                    let seed: u64 = job
                        .background
                        .trim_start_matches("clutter ")
                        .parse()
                        .unwrap_or(0);
                    clutter_picture(seed, job.width as usize, job.height as usize)
                }
            };
            let s = job.subject - config.first_subject;
            let look = Look {
                light: job.light,
                background: Background::Picture {
                    name: job.background.clone(),
                    texture: Some(Arc::new(texture)),
                },
                options: RenderOptions {
                    supersampling: config.supersampling,
                    band_rows: 8,
                },
            };
            let expression = Expression::from_name(&job.expression).unwrap_or(Expression::Neutral);
            let view = mono_view(camera_for(job.width), job.width, job.height);
            let shot = render_shot(
                heads[s].as_ref(),
                &names,
                &ids[s],
                &expression.weights(1.0),
                &job.pose,
                std::slice::from_ref(&view),
                &look,
            );
            let px = &shot.truth.pixels[0];
            job.eye_distance_px =
                ((px[ni][0] - px[nj][0]).powi(2) + (px[ni][1] - px[nj][1]).powi(2)).sqrt();
            let img = format!("{}.png", job.name);
            write_png(&out.join(&img), &shot.frames[0], config.colour)?;
            let ann = annotation(px, &info, Some(&img));
            write_asf(
                &out.join(format!("{}.asf", job.name)),
                &ann,
                job.width,
                job.height,
            )?;
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress("clutter", n, config.face_widths.len() * config.frames);
            Ok(job)
        })
        .collect();
    let frames = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let manifest = ClutterManifest {
        generator: format!("facecap-synth {}", env!("CARGO_PKG_VERSION")),
        config: config.clone(),
        frames,
    };
    write_json(&out.join("clutter.json"), &manifest)?;
    Ok(manifest)
}

/// Renders `count` frames of the clutter set's backgrounds with no face in them
/// (`empty_NNN.png`, 640x480, into `out`, created if needed): procedural clutter of
/// `config.seed`, or `config.backgrounds`' photographs in turn. They test that a tracker
/// finds no face where there is none (`aam-track` should report every one lost). Returns
/// the files written.
pub fn generate_empty(
    config: &ClutterConfig,
    count: usize,
    out: &Path,
) -> Result<Vec<PathBuf>, SynthError> {
    let pictures = prepare(config, out)?;
    let (width, height) = (640u32, 480u32);
    (0..count)
        .into_par_iter()
        .map(|k| {
            let texture = match &pictures {
                Some(p) => load_picture(&p[k % p.len()], width, height)?,
                None => {
                    let mut rng = Rng::derive(config.seed, "clutter/empty", k as u64);
                    clutter_picture(rng.next_u64() % 1_000_000, width as usize, height as usize)
                }
            };
            let view = mono_view(camera_for(width), width, height);
            let background = Background::Picture {
                name: String::new(),
                texture: Some(Arc::new(texture)),
            };
            let rgb = (0..height as usize * width as usize)
                .map(|i| {
                    let (x, y) = ((i % width as usize) as f64, (i / width as usize) as f64);
                    crate::raster::background_colour(&background, &view, x, y)
                })
                .collect();
            let frame = crate::raster::Frame {
                width,
                height,
                rgb,
                depth: Vec::new(),
            };
            let path = out.join(format!("empty_{k:03}.png"));
            write_png(&path, &frame, config.colour)?;
            Ok(path)
        })
        .collect()
}

/// The yaw and pitch (degrees, [`HeadPose`]'s conventions: positive yaw turns the face to
/// the image's right, positive pitch tilts it down) that turn a head at `position_mm` (its
/// frame's origin, camera coordinates) to face the camera: its face axis then points
/// exactly at the camera centre. With `R = diag(1, -1, -1) Rx(pitch) Ry(yaw)` the face
/// axis is `(sin yaw, sin pitch cos yaw, -cos pitch cos yaw)`, which is `-p / |p|` for
/// `sin yaw = -x / |p|` and `tan pitch = -y / z`.
pub fn facing_camera(position_mm: [f64; 3]) -> (f64, f64) {
    let [x, y, z] = position_mm;
    let yaw = (-x).atan2((y * y + z * z).sqrt());
    let pitch = (-y).atan2(z);
    (yaw.to_degrees(), pitch.to_degrees())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The angle (degrees) between a head's face axis and its line of sight to the camera.
    fn off_line_of_sight(pose: &HeadPose) -> f64 {
        let r = pose.pose().rotation;
        let axis = r * nalgebra::Vector3::new(0.0, 0.0, 1.0);
        let to_camera = -nalgebra::Vector3::from(pose.position_mm).normalize();
        axis.dot(&to_camera).clamp(-1.0, 1.0).acos().to_degrees()
    }

    #[test]
    fn facing_camera_points_the_face_at_the_camera_anywhere_in_the_frame() {
        for (x, y) in [
            (0.0, 0.0),
            (400.0, 0.0),
            (0.0, -300.0),
            (-500.0, 350.0),
            (300.0, 300.0),
        ] {
            let mut pose = HeadPose::facing(x, y, 900.0);
            let (yaw, pitch) = facing_camera(pose.position_mm);
            (pose.yaw_deg, pose.pitch_deg) = (yaw, pitch);
            assert!(off_line_of_sight(&pose) < 1e-9, "({x}, {y}): {pose:?}");
            // Without the turn the head off the axis is seen obliquely.
            if x != 0.0 || y != 0.0 {
                assert!(off_line_of_sight(&HeadPose::facing(x, y, 900.0)) > 10.0);
            }
        }
    }

    /// The frames' heads are turned from the line of sight by no more than the random
    /// turn (15° of yaw, 10° of pitch and roll: at most about 18° in all), wherever they
    /// are in the frame. (A sign error once doubled the pitch towards the frame's top
    /// and bottom edges instead of cancelling it: 34° from the line of sight.)
    #[test]
    fn clutter_heads_turn_at_most_the_random_turn_from_the_line_of_sight() {
        let config = ClutterConfig {
            frames: 40,
            subjects: 2,
            ..ClutterConfig::default()
        };
        let frames = plan_frames(&config, &[62.0, 66.0], None);
        assert_eq!(frames.len(), 200);
        let mut worst: f64 = 0.0;
        for f in &frames {
            worst = worst.max(off_line_of_sight(&f.pose));
        }
        assert!(
            worst < 19.0,
            "a head {worst:.1} degrees off its line of sight"
        );
        assert!(
            worst > 8.0,
            "the turns are random: worst {worst:.1} degrees"
        );
    }

    #[test]
    fn clutter_is_deterministic_and_varied() {
        let a = clutter_picture(5, 64, 48);
        let b = clutter_picture(5, 64, 48);
        assert_eq!(a, b);
        let c = clutter_picture(6, 64, 48);
        assert_ne!(a, c);
        // Not flat: a spread of values.
        let g: Vec<f32> = a.data.iter().map(|p| p[1]).collect();
        let mean = g.iter().sum::<f32>() / g.len() as f32;
        let sd = (g.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / g.len() as f32).sqrt();
        assert!(sd > 0.05, "sd {sd}");
        assert!(
            a.data
                .iter()
                .all(|p| p.iter().all(|v| (0.0..=1.0).contains(v)))
        );
    }

    #[test]
    fn empty_scenes_are_the_backgrounds_alone_and_deterministic() {
        let d = tempfile::tempdir().unwrap();
        let config = ClutterConfig::default();
        let files = generate_empty(&config, 2, &d.path().join("a")).unwrap();
        let again = generate_empty(&config, 2, &d.path().join("b")).unwrap();
        assert_eq!(files.len(), 2);
        let read = |p: &Path| image::open(p).unwrap().to_luma8();
        let (a0, a1) = (read(&files[0]), read(&files[1]));
        assert_eq!(a0.dimensions(), (640, 480));
        assert_eq!(a0, read(&again[0]));
        assert_ne!(a0, a1);
        // The first scene is its seed's clutter picture, pixel for pixel (grey, 8 bits).
        let mut rng = Rng::derive(config.seed, "clutter/empty", 0);
        let t = clutter_picture(rng.next_u64() % 1_000_000, 640, 480);
        let px = t.data[240 * 640 + 320];
        let want = crate::raster::quantize(0.299 * px[0] + 0.587 * px[1] + 0.114 * px[2]);
        assert_eq!(a0.get_pixel(320, 240)[0], want);
    }
}
