//! Closed-form tests of the piecewise-affine warp, with the triangulation and image
//! helpers it stands on.

use facecap_core::imageops::ImageF32;
use facecap_core::shape::{Coordinates, Shape2};
use facecap_core::triangulation::{Triangulation, delaunay};
use facecap_core::warp::{
    PiecewiseAffine, ReferenceFrame, WarpError, locate_point, paint_texture, sample_texture,
    sample_texture_vec, texture_to_image, texture_to_rgb_image,
};
use image::{GrayImage, Luma, Rgb, RgbImage};
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;

/// A face-like reference shape: an irregular ring of 12 points around 3 inner points,
/// at non-integer positions so the affine coefficients are not exact.
fn reference_points() -> Vec<Vector2<f64>> {
    let mut pts = Vec::new();
    for k in 0..12 {
        let a = k as f64 * std::f64::consts::TAU / 12.0;
        let r = 30.0 + 6.0 * (3.0 * a).sin();
        pts.push(Vector2::new(40.3 + r * a.cos(), 38.7 + 1.2 * r * a.sin()));
    }
    pts.push(Vector2::new(30.1, 30.2));
    pts.push(Vector2::new(50.6, 31.4));
    pts.push(Vector2::new(41.0, 50.9));
    // Keep the whole shape at positive coordinates, a few pixels from the origin.
    pts.iter().map(|p| p + Vector2::new(4.0, 9.0)).collect()
}

fn reference_frame() -> ReferenceFrame {
    let pts = reference_points();
    let tri = delaunay(&pts).unwrap();
    ReferenceFrame::new(&Shape2::from_points(pts, Coordinates::Pixels), tri).unwrap()
}

fn pixels(points: Vec<Vector2<f64>>) -> Shape2 {
    Shape2::from_points(points, Coordinates::Pixels)
}

/// A deterministic noise-like 8-bit image.
fn noise_gray(w: u32, h: u32) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| {
        Luma([((x.wrapping_mul(2654435761) ^ y.wrapping_mul(40503)) >> 7) as u8])
    })
}

#[test]
fn identity_warp_reproduces_pixels_exactly() {
    let frame = reference_frame();
    assert!(frame.num_samples() > 3000);
    let img = noise_gray(120, 110);
    let target = pixels(frame.shape().to_vec());
    let tex = sample_texture_vec(&frame, &target, &img).unwrap();
    for (p, v) in frame.pixels().iter().zip(&tex) {
        assert_eq!(*v, img.get_pixel(p.x, p.y).0[0] as f32, "at {p:?}");
    }
    // An integer translation is exact too.
    let shifted: Vec<_> = frame
        .shape()
        .iter()
        .map(|p| p + Vector2::new(7.0, -3.0))
        .collect();
    let tex = sample_texture_vec(&frame, &pixels(shifted), &img).unwrap();
    for (p, v) in frame.pixels().iter().zip(&tex) {
        assert_eq!(*v, img.get_pixel(p.x + 7, p.y - 3).0[0] as f32);
    }
    // And RGB: three interleaved values per sample.
    let rgb = RgbImage::from_fn(120, 110, |x, y| {
        Rgb([x as u8, y as u8, img.get_pixel(x, y).0[0]])
    });
    let tex = sample_texture_vec(&frame, &target, &rgb).unwrap();
    assert_eq!(tex.len(), 3 * frame.num_samples());
    for (p, v) in frame.pixels().iter().zip(tex.chunks_exact(3)) {
        let e = rgb.get_pixel(p.x, p.y).0;
        assert_eq!(v, &[e[0] as f32, e[1] as f32, e[2] as f32]);
    }
}

/// A smooth analytic image and its second-derivative bounds.
fn smooth(x: f64, y: f64) -> f64 {
    100.0 + 50.0 * (0.05 * x + 0.03 * y).sin() + 30.0 * (0.04 * y - 0.02 * x).cos()
}
// |I_xx| <= 50·0.05² + 30·0.02², |I_yy| <= 50·0.03² + 30·0.04².
const IXX: f64 = 50.0 * 0.0025 + 30.0 * 0.0004;
const IYY: f64 = 50.0 * 0.0009 + 30.0 * 0.0016;

#[test]
fn global_affine_warp_matches_analytic_image() {
    let frame = reference_frame();
    let img = ImageF32::from_fn(640, 480, |x, y| smooth(x as f64, y as f64) as f32);
    // Rotation by 0.3 rad, scale 2.1, shear, translation into the image interior.
    let (c, s) = (0.3f64.cos(), 0.3f64.sin());
    let a = Matrix2::new(c, -s, s, c) * Matrix2::new(2.1, 0.2, 0.0, 1.8);
    let t = Vector2::new(300.5, 150.25);
    let affine = |p: &Vector2<f64>| a * p + t;
    let target = pixels(frame.shape().iter().map(affine).collect());
    let tex = sample_texture_vec(&frame, &target, &img).unwrap();
    // Bilinear interpolation of a C² function on unit cells errs by at most
    // (max|I_xx| + max|I_yy|) / 8; the f32 image adds at most ~1e-5 of rounding.
    let bound = (IXX + IYY) / 8.0 + 1e-4;
    let mut max_err: f64 = 0.0;
    for (p, v) in frame.pixels().iter().zip(&tex) {
        let q = affine(&Vector2::new(p.x as f64, p.y as f64));
        let err = (*v as f64 - smooth(q.x, q.y)).abs();
        max_err = max_err.max(err);
    }
    assert!(max_err <= bound, "max error {max_err} > bound {bound}");
    assert!(max_err > 1e-4, "the test should exercise interpolation");

    // The warp coefficients are the global affine map in every triangle.
    let w = PiecewiseAffine::new(&frame, &target.points).unwrap();
    for k in 0..frame.num_triangles() {
        let c = w.coefficients(k).unwrap();
        let expect = [t.x, a[(0, 0)], a[(0, 1)], t.y, a[(1, 0)], a[(1, 1)]];
        for (got, e) in c.iter().zip(expect) {
            assert!((got - e).abs() < 1e-9, "triangle {k}: {c:?}");
        }
    }
}

#[test]
fn outside_the_image_clamps_to_the_edge() {
    let frame = reference_frame();
    // A linear ramp, which bilinear interpolation reproduces exactly inside the image.
    let (w, h) = (60usize, 50usize);
    let img = ImageF32::from_fn(w, h, |x, y| 2.0 * x as f32 + 3.0 * y as f32);
    let offset = Vector2::new(-25.0, 4.5);
    let target = pixels(frame.shape().iter().map(|p| p + offset).collect());
    let mut tex = vec![0.0; frame.num_samples()];
    let outside = sample_texture(&frame, &target, &img, &mut tex).unwrap();
    let mut expect_outside = 0;
    for (p, v) in frame.pixels().iter().zip(&tex) {
        let q = Vector2::new(p.x as f64, p.y as f64) + offset;
        let cx = q.x.clamp(0.0, (w - 1) as f64);
        let cy = q.y.clamp(0.0, (h - 1) as f64);
        if cx != q.x || cy != q.y {
            expect_outside += 1;
        }
        let expect = 2.0 * cx + 3.0 * cy;
        assert!(
            (*v as f64 - expect).abs() < 1e-3,
            "at {q:?}: {v} vs {expect}"
        );
    }
    assert!(expect_outside > 100);
    assert_eq!(outside, expect_outside);
    // Entirely outside: every sample is counted and takes an edge value.
    let far = pixels(
        frame
            .shape()
            .iter()
            .map(|p| p + Vector2::new(-500.0, -900.0))
            .collect(),
    );
    let n = sample_texture(&frame, &far, &img, &mut tex).unwrap();
    assert_eq!(n, frame.num_samples());
    assert!(tex.iter().all(|&v| v == 0.0));
}

#[test]
fn size_and_shape_errors() {
    let frame = reference_frame();
    let img = noise_gray(100, 100);
    let target = pixels(frame.shape().to_vec());
    let mut short = vec![0.0; frame.num_samples() - 1];
    assert!(matches!(
        sample_texture(&frame, &target, &img, &mut short),
        Err(WarpError::TextureSize { .. })
    ));
    let mut tex = vec![0.0; frame.num_samples()];
    let fewer = pixels(frame.shape()[1..].to_vec());
    assert!(matches!(
        sample_texture(&frame, &fewer, &img, &mut tex),
        Err(WarpError::Shape(_))
    ));
    let mut nan = frame.shape().to_vec();
    nan[3].y = f64::NAN;
    assert!(sample_texture(&frame, &pixels(nan), &img, &mut tex).is_err());
    let relative = Shape2::from_points(frame.shape().to_vec(), Coordinates::Relative);
    assert!(sample_texture(&frame, &relative, &img, &mut tex).is_err());
    assert!(sample_texture(&frame, &target, &GrayImage::new(0, 0), &mut tex).is_err());
    // A triangulation index beyond the shape.
    let pts = reference_points();
    let bad = Triangulation::new(vec![[0, 1, 99]]);
    assert!(ReferenceFrame::new(&pixels(pts), bad).is_err());
    // Paint with a texture of the wrong length.
    let mut out = ImageF32::new(10, 10);
    assert!(paint_texture(&frame, &target, &[1.0, 2.0], &mut out).is_err());
    assert!(texture_to_image(&frame, &[1.0], 0.0).is_err());
}

#[test]
fn paint_then_sample_round_trip() {
    let frame = reference_frame();
    // A smooth texture over the frame.
    let tex: Vec<f32> = frame
        .pixels()
        .iter()
        .map(|p| smooth(3.0 * p.x as f64, 2.0 * p.y as f64) as f32)
        .collect();
    // Magnify by 1.5 with a rotation, into a 200x200 image.
    let (c, s) = (0.2f64.cos(), 0.2f64.sin());
    let a = Matrix2::new(c, -s, s, c) * 1.5;
    let t = Vector2::new(30.0, 20.0);
    let target = pixels(frame.shape().iter().map(|p| a * p + t).collect());
    let mut out = ImageF32::new(200, 200);
    let painted = paint_texture(&frame, &target, &tex, &mut out).unwrap();
    // Painted area ≈ 1.5² × frame area.
    let ratio = painted as f64 / frame.num_samples() as f64;
    assert!((ratio - 2.25).abs() < 0.1, "ratio {ratio}");
    let back = sample_texture_vec(&frame, &target, &out).unwrap();
    // Compare away from the outline (neighbourhood of radius 2 inside the mask):
    // two bilinear interpolations of a smooth texture, error well under 1 grey level.
    let mut compared = 0;
    for (i, p) in frame.pixels().iter().enumerate() {
        let (x, y) = (p.x as usize, p.y as usize);
        let interior = (x.saturating_sub(2)..=x + 2)
            .all(|xx| (y.saturating_sub(2)..=y + 2).all(|yy| frame.sample_index(xx, yy).is_some()));
        if !interior {
            continue;
        }
        compared += 1;
        assert!(
            (back[i] - tex[i]).abs() < 1.0,
            "sample {i}: {} vs {}",
            back[i],
            tex[i]
        );
    }
    assert!(compared > frame.num_samples() / 2);

    // RGB painting into an 8-bit image.
    let rgb_tex: Vec<f32> = tex.iter().flat_map(|&v| [v, 255.0 - v, 7.0]).collect();
    let mut rgb = RgbImage::new(200, 200);
    paint_texture(&frame, &target, &rgb_tex, &mut rgb).unwrap();
    let q = a * frame.shape()[12] + t;
    let px = rgb.get_pixel(q.x.round() as u32, q.y.round() as u32).0;
    assert_eq!(px[2], 7);
    assert!(px[0] > 0 && px[1] > 0);
}

#[test]
fn texture_images() {
    let frame = reference_frame();
    let tex: Vec<f32> = (0..frame.num_samples()).map(|i| (i % 200) as f32).collect();
    let img = texture_to_image(&frame, &tex, -1.0).unwrap();
    assert_eq!((img.width(), img.height()), (frame.width(), frame.height()));
    for (p, v) in frame.pixels().iter().zip(&tex) {
        assert_eq!(img.get(p.x as usize, p.y as usize), Some(*v));
    }
    assert_eq!(img.get(0, 0), Some(-1.0));
    // Sampling the texture image through the identity gives the texture back.
    let target = pixels(frame.shape().to_vec());
    assert_eq!(sample_texture_vec(&frame, &target, &img).unwrap(), tex);
    let rgb: Vec<f32> = tex.iter().flat_map(|&v| [v, 1.0, 300.0]).collect();
    let rimg = texture_to_rgb_image(&frame, &rgb, [9, 9, 9]).unwrap();
    let p = frame.pixels()[5];
    assert_eq!(rimg.get_pixel(p.x, p.y).0, [tex[5] as u8, 1, 255]);
    assert_eq!(rimg.get_pixel(0, 0).0, [9, 9, 9]);
    assert_eq!(frame.mask_image().get_pixel(p.x, p.y).0[0], 255);
}

#[test]
fn degenerate_triangles_give_no_nan() {
    // Reference: a square with a zero-area triangle along its top edge (point 4 lies on
    // the segment 0-1).
    let pts = vec![
        Vector2::new(0.0, 0.0),
        Vector2::new(20.0, 0.0),
        Vector2::new(20.0, 20.0),
        Vector2::new(0.0, 20.0),
        Vector2::new(10.0, 0.0),
    ];
    let tri = Triangulation::new(vec![[0, 4, 1], [0, 1, 2], [0, 2, 3]]);
    let frame = ReferenceFrame::new(&pixels(pts.clone()), tri.clone()).unwrap();
    assert_eq!(frame.num_samples(), 21 * 21);
    assert!(frame.pixels().iter().all(|p| p.triangle != 0));
    assert!(
        frame
            .pixels()
            .iter()
            .all(|p| p.bary.iter().all(|b| b.is_finite()))
    );
    assert_ne!(
        frame.locate(&Vector2::new(5.0, 0.0)).map(|l| l.triangle),
        Some(0)
    );
    // Target: collapse triangle 1 (0, 1, 2) onto a line.
    let mut target = pts.clone();
    target[2] = Vector2::new(40.0, 0.0);
    target[3] = Vector2::new(0.0, 30.0);
    let img = noise_gray(64, 64);
    let tex = sample_texture_vec(&frame, &pixels(target.clone()), &img).unwrap();
    assert!(tex.iter().all(|v| v.is_finite()));
    let mut out = ImageF32::filled(64, 64, 5.0);
    let tex = vec![100.0; frame.num_samples()];
    paint_texture(&frame, &pixels(target.clone()), &tex, &mut out).unwrap();
    assert!(out.data().iter().all(|v| v.is_finite()));
    assert!(out.data().iter().all(|&v| v == 5.0 || v == 100.0));
    assert!(locate_point(&target, &tri, &Vector2::new(10.0, 0.0)).is_some_and(|l| l.triangle == 2));
    // All triangles degenerate: no frame.
    let line = vec![
        Vector2::new(0.0, 0.0),
        Vector2::new(5.0, 5.0),
        Vector2::new(10.0, 10.0),
    ];
    assert!(matches!(
        ReferenceFrame::new(&pixels(line), Triangulation::new(vec![[0, 1, 2]])),
        Err(WarpError::EmptyFrame)
    ));
}

proptest! {
    /// A point of the frame, warped onto a random affine image of the reference shape,
    /// is located back in the same triangle with the same barycentric coordinates.
    #[test]
    fn warp_point_round_trip(
        px in 15.0f64..65.0, py in 15.0f64..60.0,
        a00 in 0.5f64..2.0, a01 in -0.4f64..0.4, a10 in -0.4f64..0.4, a11 in 0.5f64..2.0,
        tx in -50.0f64..50.0, ty in -50.0f64..50.0,
    ) {
        let frame = reference_frame();
        let p = Vector2::new(px, py);
        prop_assume!(frame.locate(&p).is_some());
        let m = Matrix2::new(a00, a01, a10, a11);
        prop_assume!(m.determinant() > 0.1);
        let target: Vec<_> = frame.shape().iter().map(|q| m * q + Vector2::new(tx, ty)).collect();
        let q = frame.warp_point(&target, &p).unwrap();
        prop_assert!((q - (m * p + Vector2::new(tx, ty))).norm() < 1e-9);
        let loc = frame.locate(&p).unwrap();
        let back = locate_point(&target, frame.triangulation(), &q).unwrap();
        // On a shared edge the first containing triangle is reported by both.
        prop_assert_eq!(back.triangle, loc.triangle);
        for k in 0..3 {
            prop_assert!((back.bary[k] - loc.bary[k]).abs() < 1e-9);
        }
    }
}

#[test]
fn interior_and_border_runs_agree_with_direct_sampling() {
    // A rotated, magnified target partly beyond the right and bottom edges, over a
    // noise image: runs inside the image take the fixed-point path, the others the
    // clamping path. Both must equal bilinear sampling at the warped positions.
    let frame = reference_frame();
    let gray = noise_gray(150, 120);
    let img = ImageF32::from_gray(&gray);
    let (c, s) = (0.4f64.cos(), 0.4f64.sin());
    let a = Matrix2::new(c, -s, s, c) * 1.6;
    let t = Vector2::new(60.0, 10.0);
    let target: Vec<_> = frame.shape().iter().map(|p| a * p + t).collect();
    let warp = PiecewiseAffine::new(&frame, &target).unwrap();
    for (name, tex) in [
        (
            "f32",
            sample_texture_vec(&frame, &pixels(target.clone()), &img).unwrap(),
        ),
        (
            "u8",
            sample_texture_vec(&frame, &pixels(target.clone()), &gray).unwrap(),
        ),
    ] {
        let mut outside = 0;
        for (p, v) in frame.pixels().iter().zip(&tex) {
            let q = warp
                .map(p.triangle as usize, &Vector2::new(p.x as f64, p.y as f64))
                .unwrap();
            if q.x > 149.0 || q.y > 119.0 {
                outside += 1;
            }
            let expect = img.sample(q.x, q.y);
            assert!(
                (v - expect).abs() < 1e-3,
                "{name} at {q:?}: {v} vs {expect}"
            );
        }
        assert!(
            outside > 100 && outside < frame.num_samples() / 2,
            "{outside}"
        );
    }
}

/// The 58 landmark positions (relative) of an `.asf` file: the lines with 7 fields.
fn asf_points(text: &str) -> Vec<Vector2<f64>> {
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .map(|l| l.split_whitespace().collect::<Vec<_>>())
        .filter(|f| f.len() == 7)
        .map(|f| Vector2::new(f[2].parse().unwrap(), f[3].parse().unwrap()))
        .collect()
}

#[test]
fn real_face_sample_and_paint() {
    let dir = facecap_core::shared::data_dir().join("icaam-cootes");
    let (asf, png, tri_path) = (
        dir.join("107_0764.asf"),
        dir.join("107_0764.png"),
        dir.join("triangulation.txt"),
    );
    for p in [&asf, &png, &tri_path] {
        if !p.exists() {
            eprintln!("skipping: {} not present", p.display());
            return;
        }
    }
    let rgb = facecap_core::imageops::load_rgb(&png).unwrap();
    let gray = facecap_core::imageops::load_gray8(&png).unwrap();
    let (w, h) = rgb.dimensions();
    let rel = asf_points(&std::fs::read_to_string(&asf).unwrap());
    assert_eq!(rel.len(), 58);
    let shape = Shape2::from_points(rel, Coordinates::Relative)
        .to_pixels(w, h)
        .unwrap();
    let mut tri = facecap_core::triangulation::read_triangulation(&tri_path, Some(58)).unwrap();
    tri.orient(&shape.points).unwrap();
    // Delaunay of the real points works too and covers at least as many triangles.
    assert!(delaunay(&shape.points).unwrap().len() >= tri.len());

    // A frame of about the face's own size, so the round trip neither magnifies nor
    // shrinks much.
    let (lo, hi) = shape.bounds().unwrap();
    let width = (hi.x - lo.x).round() as usize + 5;
    let frame = ReferenceFrame::fit(&shape, tri, width, 2.0).unwrap();
    assert!(frame.num_samples() > 10_000);
    let mut tex = vec![0.0; frame.num_samples()];
    assert_eq!(sample_texture(&frame, &shape, &gray, &mut tex).unwrap(), 0);
    let mut tex3 = vec![0.0; 3 * frame.num_samples()];
    assert_eq!(sample_texture(&frame, &shape, &rgb, &mut tex3).unwrap(), 0);
    // Grey texture vs the luma of the RGB texture: same positions, same weights.
    for (g, c) in tex.iter().zip(tex3.chunks_exact(3)) {
        let y = 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2];
        assert!((g - y).abs() <= 1.0, "{g} vs {y}");
    }
    // Paint back into the picture's geometry and compare with the original pixels.
    let mut painted = GrayImage::new(w, h);
    let n = paint_texture(&frame, &shape, &tex, &mut painted).unwrap();
    assert!(n > 10_000);
    let mut sum = 0.0;
    let mut count = 0;
    for y in 0..h {
        for x in 0..w {
            let p = Vector2::new(x as f64, y as f64);
            if locate_point(&shape.points, frame.triangulation(), &p).is_some() {
                sum +=
                    (painted.get_pixel(x, y).0[0] as f64 - gray.get_pixel(x, y).0[0] as f64).abs();
                count += 1;
            }
        }
    }
    let mean_abs = sum / count as f64;
    assert!(count as f64 > 0.9 * n as f64);
    assert!(mean_abs < 3.0, "mean absolute round-trip error {mean_abs}");
    eprintln!(
        "real face: {} samples, round-trip mean |error| {mean_abs:.2}",
        frame.num_samples()
    );
}
