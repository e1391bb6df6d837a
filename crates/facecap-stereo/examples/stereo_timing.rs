//! Per-operation timings of the benchmark workloads, as wall-clock and as this process's
//! CPU time (from /proc/self/stat where available), which is steadier than wall-clock time
//! on a loaded machine. `cargo run --release -p facecap-stereo --example stereo_timing`.

use facecap_camera::synthetic::{Scene, unrectified_rig};
use facecap_camera::{Rectification, RectifyOptions};
use facecap_core::shape::{Coordinates, Shape2};
use facecap_stereo::annotate::{AnnotateOptions, StereoAnnotator};
use facecap_stereo::matching::{MatchParams, Matcher, RectifiedView};
use nalgebra::Vector2;
use std::hint::black_box;
use std::time::Instant;

fn cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

fn time<T>(name: &str, iters: usize, mut f: impl FnMut() -> T) {
    black_box(f());
    let c0 = cpu_seconds();
    let t0 = Instant::now();
    for _ in 0..iters {
        black_box(f());
    }
    let wall = t0.elapsed().as_secs_f64() / iters as f64;
    let cpu = match (c0, cpu_seconds()) {
        (Some(a), Some(b)) => format!("{:.3} ms", (b - a) / iters as f64 * 1e3),
        _ => "n/a".into(),
    };
    println!(
        "{name}: wall {:.3} ms, cpu {cpu} per iteration ({iters} iterations)",
        wall * 1e3
    );
}

fn main() {
    let rig = unrectified_rig();
    let (l, r) = Scene::sphere_on_wall(550.0).render_pair(&rig);
    let rect = Rectification::compute(&rig, &RectifyOptions::default()).unwrap();
    let pts: Vec<Vector2<f64>> = (0..34)
        .map(|k| {
            let t = k as f64 * 0.9;
            Vector2::new(320.0 + 60.0 * t.sin(), 240.0 + 70.0 * (1.7 * t).cos())
        })
        .collect();
    let rl = rect.rectify_left_image(&rig, &l, 0.0);
    let rr = rect.rectify_right_image(&rig, &r, 0.0);
    let rpts: Vec<Vector2<f64>> = pts
        .iter()
        .map(|&p| rect.rectify_left_point(&rig, p))
        .collect();
    let params = MatchParams {
        window: 21,
        min_disparity: 70,
        max_disparity: 134,
        ..Default::default()
    };
    let m = Matcher::new(&rl, &rr, params);
    let only_match = std::env::args().any(|a| a == "match");
    time(
        "match 34 landmarks, 21x21, 64 px (rectified images)",
        if only_match { 20 } else { 300 },
        || m.match_points(&rpts),
    );
    if only_match {
        return;
    }
    let lv = RectifiedView::left(&rig, &rect, &l);
    let rv = RectifiedView::right(&rig, &rect, &r);
    let m2 = Matcher::new(&lv, &rv, params);
    time(
        "match 34 landmarks, 21x21, 64 px (through rectification)",
        300,
        || m2.match_points(&rpts),
    );
    let opts = AnnotateOptions {
        matching: params,
        ..Default::default()
    };
    let ann = StereoAnnotator::new(rig, Some(rect), opts).unwrap();
    let shape = Shape2::from_points(pts, Coordinates::Pixels);
    time("whole pair (images decoded)", 300, || {
        ann.training_shape(&l, &r, &shape).unwrap()
    });
    time("full rectification of both images", 20, || {
        (
            rect.rectify_left_image(&rig, &l, 0.0),
            rect.rectify_right_image(&rig, &r, 0.0),
        )
    });
}
