//! Shape formats against real files and random input.

use std::path::{Path, PathBuf};

use facecap_core::formats::{self, asf, pts};
use facecap_core::shape::{Coordinates, PointInfo, PointType, Shape2, Shape3};
use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;

fn shared_data() -> PathBuf {
    facecap_core::shared::data_dir()
}

fn files_with_ext(dir: &Path, ext: &str) -> Option<Vec<PathBuf>> {
    let rd = std::fs::read_dir(dir).ok()?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    v.sort();
    Some(v)
}

/// The numbers of each point line of an AAM-API file, as parsed from the text itself.
fn numeric_point_rows(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .skip(1)
        .filter(|l| l.split_whitespace().count() > 1)
        .map(|l| l.split_whitespace().map(|t| t.parse().unwrap()).collect())
        .collect()
}

fn check_real_folder(name: &str, points: usize, width: u32, height: u32) {
    let dir = shared_data().join(name);
    let Some(files) = files_with_ext(&dir, "asf") else {
        eprintln!("skipping: {} is missing", dir.display());
        return;
    };
    assert!(!files.is_empty(), "no .asf files in {}", dir.display());
    for f in &files {
        let s = asf::read_asf(f).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.len(), points, "{}", f.display());
        let host = formats::host_image_path(f, &s).expect("host image line");
        assert!(host.is_file(), "host image {} missing", host.display());
        for p in &s.points {
            assert!((-0.01..=1.01).contains(&p[0]) && (-0.01..=1.01).contains(&p[1]));
        }
        // Read then write gives equivalent text: the same numbers on every point line
        // (point numbers and user columns included) and the same host image.
        let original = std::fs::read_to_string(f).unwrap();
        let written = asf::format_asf(&s).unwrap();
        let (a, b) = (numeric_point_rows(&original), numeric_point_rows(&written));
        assert_eq!(a, b, "{}", f.display());
        assert_eq!(asf::parse_asf(&written).unwrap(), s);
        // And relative/pixel conversion is consistent with the host image size.
        let px = s.to_pixels(width, height).unwrap();
        assert!(px.points.iter().all(|p| p[0] <= width as f64 * 1.01));
    }
}

#[test]
fn every_imm_frontal_file_loads_and_round_trips() {
    check_real_folder("imm-frontal", 73, 800, 600);
}

#[test]
fn every_icaam_cootes_file_loads_and_round_trips() {
    check_real_folder("icaam-cootes", 58, 640, 480);
}

#[test]
fn read_shape_dispatches_and_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let s3 = Shape3 {
        points: vec![Vector3::new(0.1, 0.2, 3.5), Vector3::new(0.4, 0.5, -1.25)],
        info: vec![
            PointInfo {
                path: 0,
                point_type: PointType(PointType::OPEN_PATH),
                connects_from: 0,
                connects_to: 1,
                user: None,
            };
            2
        ],
        coordinates: Coordinates::Relative,
        host_image: Some("face.png".into()),
    };
    let p = dir.path().join("a.asf3d");
    formats::write_shape(&p, &s3).unwrap();
    assert_eq!(formats::read_shape(&p).unwrap(), s3);
    let p2 = dir.path().join("a.asf");
    formats::write_shape(&p2, &s3).unwrap();
    let flat = formats::read_shape(&p2).unwrap();
    assert_eq!(flat.z(), vec![0.0, 0.0]);
    assert_eq!(flat.xy(), s3.xy());
    // .pts needs pixels.
    let p3 = dir.path().join("a.pts");
    let e = formats::write_shape(&p3, &s3).unwrap_err();
    assert!(e.to_string().contains(".pts needs pixels"), "{e}");
    assert!(!p3.exists(), "failed write left a file");
    let px = s3.to_pixels(640, 480).unwrap();
    formats::write_shape(&p3, &px).unwrap();
    let back = formats::read_shape2(&p3).unwrap();
    for (a, b) in back.points.iter().zip(&px.points) {
        assert!((a - Vector2::new(b[0], b[1])).norm() < 1e-12);
    }
    // Missing file and broken file errors name the file.
    let missing = dir.path().join("nope.asf");
    let e = formats::read_shape(&missing).unwrap_err().to_string();
    assert!(e.starts_with(&missing.display().to_string()), "{e}");
    let broken = dir.path().join("broken.asf");
    std::fs::write(
        &broken,
        "2\n0 0 0.1 0.2 0 1 1\n0 0 0.1 0.2 1 0 0 7 8\nimg.png\n",
    )
    .unwrap();
    let e = formats::read_shape(&broken).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "{}: line 3: expected 7 or 10 columns, found 9",
            broken.display()
        )
    );
}

fn arb_shape<const D: usize>() -> impl Strategy<Value = facecap_core::Shape<D>> {
    (1usize..40).prop_flat_map(|n| {
        (
            prop::collection::vec(prop::array::uniform::<_, D>(-1e6f64..1e6), n),
            prop::collection::vec((0u32..5, 0u32..16, 0..n, 0..n), n),
            prop::bool::ANY,
            prop::option::of("[a-z]{1,8}\\.png"),
        )
            .prop_map(|(pts, infos, user, host)| facecap_core::Shape {
                points: pts.into_iter().map(nalgebra::SVector::from).collect(),
                info: infos
                    .into_iter()
                    .map(|(path, t, f, to)| PointInfo {
                        path,
                        point_type: PointType(t),
                        connects_from: f,
                        connects_to: to,
                        user: user.then_some([1.5, -2.0, 0.125]),
                    })
                    .collect(),
                coordinates: Coordinates::Relative,
                host_image: host.map(Into::into),
            })
    })
}

proptest! {
    #[test]
    fn asf_round_trip_is_exact(s in arb_shape::<2>()) {
        let text = asf::format_asf(&s).unwrap();
        prop_assert_eq!(asf::parse_asf(&text).unwrap(), s);
    }

    #[test]
    fn asf3d_round_trip_is_exact(s in arb_shape::<3>()) {
        let text = asf::format_asf3d(&s).unwrap();
        prop_assert_eq!(asf::parse_asf3d(&text).unwrap(), s);
    }

    #[test]
    fn pts_round_trip(pts in prop::collection::vec((-1e4f64..1e4, -1e4f64..1e4), 0..80)) {
        let s = Shape2::from_points(
            pts.iter().map(|&(x, y)| Vector2::new(x, y)).collect(),
            Coordinates::Pixels,
        );
        let back = pts::parse_pts(&pts::format_pts(&s).unwrap()).unwrap();
        for (a, b) in back.points.iter().zip(&s.points) {
            // Adding and subtracting the 1-pixel origin may round in the last bit.
            prop_assert!((a - b).norm() <= 1e-9 * (1.0 + b.norm()));
        }
        prop_assert_eq!(back.len(), s.len());
    }

    #[test]
    fn parsers_never_panic_on_random_bytes(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = asf::parse_asf(&text);
        let _ = asf::parse_asf3d(&text);
        let _ = pts::parse_pts(&text);
    }

    #[test]
    fn parsers_never_panic_on_near_valid_text(
        lines in prop::collection::vec(
            prop::sample::select(vec![
                "3", "#c", "", "0 0 0.1 0.2 0 1 2", "0 0 0.1 0.2 0.5 0 1 2", "1 4 nan 1 1 1 1",
                "0 0 0.1 0.2 0 9 2", "img.png", "version: 1", "n_points: 2", "{", "}", "1 2",
                "1e309 2", "-1 0 0 0 0 0 0", "18446744073709551616 0 0 0 0 0 0",
            ]),
            0..12,
        )
    ) {
        let text = lines.join("\n");
        let _ = asf::parse_asf(&text);
        let _ = asf::parse_asf3d(&text);
        let _ = pts::parse_pts(&text);
    }
}

proptest! {
    #[test]
    fn scheme_and_triangulation_parsers_never_panic(
        bytes in prop::collection::vec(any::<u8>(), 0..400),
        lines in prop::collection::vec(
            prop::sample::select(vec![
                "name = \"x\"", "points = 3", "points = -1", "normalisation = [0, 1]",
                "normalisation = [0, 0]", "[groups]", "jaw = [0, 1, 2]", "jaw = [9]",
                "names = [\"a\"]", "0 1 2", "0 1", "5 6 7", "-1 0 1", "x y z", "",
            ]),
            0..10,
        ),
    ) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = facecap_core::scheme::Scheme::from_toml_str(&text, "random");
        let _ = facecap_core::triangulation::parse_triangulation(&text, Path::new("random.txt"), Some(3));
        let joined = lines.join("\n");
        let _ = facecap_core::scheme::Scheme::from_toml_str(&joined, "near-valid");
        let _ = facecap_core::triangulation::parse_triangulation(&joined, Path::new("near.txt"), Some(3));
    }
}

/// A failed write says it could not write (it said "cannot read file").
#[test]
fn a_failed_write_says_write() {
    let shape = Shape3::from_points(
        vec![Vector3::new(0.1, 0.2, 0.0), Vector3::new(0.3, 0.4, 1.0)],
        Coordinates::Relative,
    );
    let p = Path::new("/nonexistent/folder/x.asf3d");
    let e = formats::write_shape(p, &shape).unwrap_err().to_string();
    assert!(
        e.contains("cannot write file") && e.contains("x.asf3d"),
        "{e}"
    );
}
