//! The detector on faces with known landmarks: face-synth's procedural head rendered at
//! several sizes and places (always), and the IMM frontal photographs from `../shared`
//! (skipped with a message when absent).

use facecap_core::fsutil::files_with_extension;
use facecap_core::imageops::ImageF32;
use facecap_detect::{DetectorSettings, FaceBox, FaceDetector, Region};
use facecap_synth::expression::Expression;
use facecap_synth::head::{Head, ProceduralFace, Subject};
use facecap_synth::raster::{Background, RenderOptions};
use facecap_synth::rig::videre_rectified;
use facecap_synth::scene::{HeadPose, Look, render_shot, stereo_views};

/// A face-synth face (grey image) and its landmark pixels.
fn render(subject: usize, x_mm: f64, distance: f64, e: Expression) -> (ImageF32, Vec<[f64; 2]>) {
    let face = ProceduralFace::new(&Subject::generate(1, subject));
    let names: Vec<String> = [
        "right_eye_outer",
        "left_eye_outer",
        "mouth_right_corner",
        "mouth_left_corner",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let ids: Vec<u32> = names.iter().map(|n| face.landmark(n).unwrap()).collect();
    let rig = videre_rectified();
    let look = Look {
        light: Default::default(),
        background: Background::Textured {
            distance: 1500.0,
            rgb: [0.4, 0.42, 0.45],
            contrast: 0.8,
            scale_mm: 60.0,
            seed: 7,
            offset_mm: [0.0, 0.0],
        },
        options: RenderOptions {
            supersampling: 1,
            band_rows: 16,
        },
    };
    let shot = render_shot(
        &face,
        &names,
        &ids,
        &e.weights(1.0),
        &HeadPose::facing(x_mm, 10.0, distance),
        &stereo_views(&rig)[..1],
        &look,
    );
    let f = &shot.frames[0];
    let grey = f.to_gray8();
    let img = ImageF32::from_fn(f.width as usize, f.height as usize, |x, y| {
        grey[y * f.width as usize + x] as f32
    });
    (img, shot.truth.pixels[0].clone())
}

/// Whether a box holds the four landmarks and is about the face's size.
fn holds(b: &FaceBox, pts: &[[f64; 2]]) -> bool {
    let inside = pts
        .iter()
        .all(|p| p[0] > b.x && p[0] < b.x + b.width && p[1] > b.y && p[1] < b.y + b.height);
    let eyes = ((pts[0][0] - pts[1][0]).powi(2) + (pts[0][1] - pts[1][1]).powi(2)).sqrt();
    inside && b.width > 1.2 * eyes && b.width < 3.5 * eyes
}

#[test]
fn synthetic_faces_are_found_at_their_landmarks_and_regions_agree() {
    let mut det = FaceDetector::new(DetectorSettings::default()).unwrap();
    let cases = [
        (0, 0.0, 450.0, Expression::Neutral),
        (1, -60.0, 500.0, Expression::Happiness),
        (2, 50.0, 800.0, Expression::Surprise),
        (3, 20.0, 1400.0, Expression::Disgust),
    ];
    for (subject, x, d, e) in cases {
        let (img, pts) = render(subject, x, d, e);
        let faces = det.detect(&img);
        assert!(
            !faces.is_empty() && holds(&faces[0], &pts),
            "subject {subject} at {d} mm: {faces:?}, landmarks {pts:?}"
        );
        // A region around the face finds the same face (boxes agree closely).
        let b = faces[0];
        let r = Region {
            x: b.x - b.width,
            y: b.y - b.height,
            width: 3.0 * b.width,
            height: 3.0 * b.height,
        };
        let again = det.detect_region(&img, r, 0.6 * b.width, Some(1.6 * b.width));
        assert!(
            again.first().is_some_and(|a| a.iou(&b) > 0.6),
            "region detection of subject {subject}: {again:?} vs {b:?}"
        );
    }
    // With a minimum face larger than the face, nothing is found.
    let (img, _) = render(0, 0.0, 1400.0, Expression::Neutral);
    let mut big = FaceDetector::new(DetectorSettings {
        min_face: 200.0,
        ..DetectorSettings::default()
    })
    .unwrap();
    assert!(big.detect(&img).is_empty());
}

#[test]
fn imm_faces_are_all_found() {
    let Some(dir) = facecap_core::shared::shared_path("imm-frontal") else {
        return;
    };
    let mut det = FaceDetector::new(DetectorSettings::default()).unwrap();
    let files = files_with_extension(&dir, "asf").unwrap();
    assert_eq!(files.len(), 100);
    let mut missed = Vec::new();
    for f in files.iter().step_by(5) {
        let shape = facecap_core::formats::read_shape(f).unwrap();
        let img = facecap_core::imageops::load_gray(&f.with_extension("jpg")).unwrap();
        let shape = shape
            .to_pixels(img.width() as u32, img.height() as u32)
            .unwrap();
        // Outer eye corners 16, 24; mouth corners 46, 52 (imm-73).
        let pts: Vec<[f64; 2]> = [16, 24, 46, 52]
            .iter()
            .map(|&i| [shape.points[i].x, shape.points[i].y])
            .collect();
        let faces = det.detect(&img);
        if !faces.first().is_some_and(|b| holds(b, &pts)) {
            missed.push(f.display().to_string());
        }
    }
    assert!(missed.is_empty(), "missed: {missed:?}");
}
