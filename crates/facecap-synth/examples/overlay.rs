//! Draws a face pair's ground-truth landmarks on its left image:
//! `overlay NAME.gt.json OUT.png` (for looking at the ground truth).
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let gt: facecap_synth::database::FaceTruthFile =
        serde_json::from_str(&std::fs::read_to_string(&a[1]).unwrap()).unwrap();
    let dir = std::path::Path::new(&a[1]).parent().unwrap();
    let mut img = image::open(dir.join(&gt.images[0])).unwrap().to_rgb8();
    for (p, v) in gt.landmarks.pixels[0].iter().zip(&gt.landmarks.visible[0]) {
        let (x, y) = (p[0].round() as i64, p[1].round() as i64);
        for (dx, dy) in [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)] {
            let (xx, yy) = (x + dx, y + dy);
            if xx >= 0 && yy >= 0 && (xx as u32) < img.width() && (yy as u32) < img.height() {
                img.put_pixel(
                    xx as u32,
                    yy as u32,
                    if *v {
                        image::Rgb([255, 0, 0])
                    } else {
                        image::Rgb([0, 0, 255])
                    },
                );
            }
        }
    }
    let crop = image::imageops::crop_imm(&img, 180, 60, 320, 320).to_image();
    image::imageops::resize(&crop, 640, 640, image::imageops::FilterType::Nearest)
        .save(&a[2])
        .unwrap();
}
