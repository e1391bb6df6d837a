//! Per-operation timings of the benchmark workloads, as wall-clock and as this process's
//! CPU time (from /proc/self/stat where available), which is steadier than wall-clock time
//! on a loaded machine. `cargo run --release -p facecap-stereo --example stereo_timing`.

#[path = "../benches/common/mod.rs"]
mod common;

use common::Workload;
use facecap_stereo::matching::Matcher;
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
    let w = Workload::new();
    let m = Matcher::new(&w.rectified_left, &w.rectified_right, w.params);
    let only_match = std::env::args().any(|a| a == "match");
    time(
        "match 34 landmarks, 21x21, 64 px (rectified images)",
        if only_match { 20 } else { 300 },
        || m.match_points(&w.rectified_landmarks),
    );
    if only_match {
        return;
    }
    let (lv, rv) = w.views();
    let m2 = Matcher::new(&lv, &rv, w.params);
    time(
        "match 34 landmarks, 21x21, 64 px (through rectification)",
        300,
        || m2.match_points(&w.rectified_landmarks),
    );
    let ann = w.annotator();
    let shape = w.shape();
    time("whole pair (images decoded)", 300, || {
        ann.training_shape(&w.left, &w.right, &shape).unwrap()
    });
    time("full rectification of both images", 20, || w.rectify_both());
}
