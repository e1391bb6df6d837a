//! Tiles PNG images at half size: `montage OUT.png COLS IMG...` (for looking at renders).
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let cols: u32 = a[2].parse().unwrap();
    let imgs: Vec<image::RgbImage> = a[3..]
        .iter()
        .map(|p| {
            let i = image::open(p).unwrap().to_rgb8();
            image::imageops::resize(
                &i,
                i.width() / 2,
                i.height() / 2,
                image::imageops::FilterType::Triangle,
            )
        })
        .collect();
    let (w, h) = (imgs[0].width(), imgs[0].height());
    let rows = (imgs.len() as u32).div_ceil(cols);
    let mut m = image::RgbImage::new(w * cols, h * rows);
    for (i, t) in imgs.iter().enumerate() {
        image::imageops::replace(
            &mut m,
            t,
            (i as u32 % cols * w) as i64,
            (i as u32 / cols * h) as i64,
        );
    }
    m.save(&a[1]).unwrap();
}
