use std::process::Command;

use facecap_cli::testing::ran;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_contact-sheet"))
}

#[test]
fn writes_a_grid_and_names_missing_files() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.png");
    let b = dir.path().join("b.png");
    image::RgbImage::from_pixel(32, 24, image::Rgb([255, 0, 0]))
        .save(&a)
        .unwrap();
    image::RgbImage::from_pixel(32, 24, image::Rgb([0, 0, 255]))
        .save(&b)
        .unwrap();
    let out = dir.path().join("sheet.png");
    ran(bin()
        .args([
            "--columns",
            "2",
            "--cell",
            "32x24",
            "--captions",
            "red,blue",
            "-o",
        ])
        .arg(&out)
        .arg(&a)
        .arg(&b))
    .ok();
    let sheet = image::open(&out).unwrap().to_rgb8();
    // Default gap 6: the first cell starts at (6, 6), the second at (44, 6).
    assert_eq!(sheet.get_pixel(10, 10).0, [255, 0, 0]);
    assert_eq!(sheet.get_pixel(50, 10).0, [0, 0, 255]);

    let missing = dir.path().join("missing.png");
    ran(bin().arg("-o").arg(dir.path().join("x.png")).arg(&missing)).fails_with(2, "missing.png");
    assert!(!dir.path().join("x.png").exists());
}
