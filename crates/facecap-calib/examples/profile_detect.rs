//! Times the chessboard detector on one image: `profile_detect IMAGE [COLSxROWS]`.
use facecap_calib::chessboard::*;
use facecap_core::imageops::ImageF32;
fn main() {
    let n = std::env::args().nth(1).expect("image");
    let size: BoardSize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(BoardSize::new(9, 6));
    let img = ImageF32::from_dynamic(&image::open(&n).unwrap());
    let o = DetectorOptions::default();
    let t = std::time::Instant::now();
    let r = find_chessboard(&img, size, &o);
    println!(
        "{:?}: {}",
        t.elapsed(),
        match r {
            Ok(_) => "found".to_string(),
            Err(e) => e.to_string(),
        }
    );
}
