use facecap_calib::chessboard::*;
use facecap_calib::gray::GrayF32;
fn main() {
    let n = std::env::args().nth(1).unwrap();
    let img = GrayF32::from_dynamic(&image::open(&n).unwrap());
    let o = DetectorOptions::default();
    let t = std::time::Instant::now();
    for _ in 0..20 { std::hint::black_box(saddle_response(&img, &o.scales)); }
    let a = t.elapsed() / 20;
    let t = std::time::Instant::now();
    for _ in 0..20 { std::hint::black_box(find_candidates(&img, &o)); }
    let b = t.elapsed() / 20;
    let mut o2 = o.clone(); o2.refine = false;
    let t = std::time::Instant::now();
    for _ in 0..20 { std::hint::black_box(find_chessboard(&img, BoardSize::new(9,6), &o2).unwrap()); }
    let c = t.elapsed() / 20;
    let t = std::time::Instant::now();
    for _ in 0..20 { std::hint::black_box(find_chessboard(&img, BoardSize::new(9,6), &o).unwrap()); }
    let d = t.elapsed() / 20;
    println!("response {a:?} candidates {b:?} grid(no refine) {c:?} full {d:?}");
}
