//! Piecewise-affine texture sampling: a 10,000-pixel reference frame (100 × 100 pixels,
//! 8 × 8 landmark grid, 98 triangles) sampled from a 640 × 480 image through a
//! perturbed, rotated and scaled target shape.
//!
//! Every case is measured twice: in wall time (criterion's default) and, on Linux, in
//! the benchmark thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`), which leaves out the
//! time the thread waits for a core on a shared machine (names starting `cpu/`).

use criterion::{Criterion, criterion_group, criterion_main};
use facecap_core::imageops::ImageF32;
use facecap_core::shape::{Coordinates, Shape2};
use facecap_core::triangulation::delaunay;
use facecap_core::warp::{PiecewiseAffine, ReferenceFrame, sample_texture};
use image::{GrayImage, Luma, Rgb, RgbImage};
use nalgebra::{Matrix2, Vector2};
use std::hint::black_box;

fn setup() -> (ReferenceFrame, Shape2) {
    let n = 8;
    let mut pts = Vec::new();
    for j in 0..n {
        for i in 0..n {
            pts.push(Vector2::new(
                i as f64 * 99.0 / (n - 1) as f64,
                j as f64 * 99.0 / (n - 1) as f64,
            ));
        }
    }
    let tri = delaunay(&pts).expect("grid triangulates");
    let frame = ReferenceFrame::new(&Shape2::from_points(pts, Coordinates::Pixels), tri)
        .expect("frame builds");
    assert_eq!(frame.num_samples(), 10_000);
    let (c, s) = (0.25f64.cos(), 0.25f64.sin());
    let a = Matrix2::new(c, -s, s, c) * 1.7;
    let target: Vec<_> = frame
        .shape()
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let jitter = Vector2::new((k as f64 * 1.3).sin(), (k as f64 * 0.7).cos()) * 3.0;
            a * p + Vector2::new(260.0, 120.0) + jitter
        })
        .collect();
    (frame, Shape2::from_points(target, Coordinates::Pixels))
}

#[cfg(target_os = "linux")]
mod cpu_time {
    use criterion::measurement::{Measurement, ValueFormatter, WallTime};

    #[repr(C)]
    struct Timespec {
        tv_sec: i64,
        tv_nsec: i64,
    }

    unsafe extern "C" {
        fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
    }

    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;

    fn now_ns() -> u64 {
        let mut ts = Timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `ts` is a valid, writable timespec with the C layout of 64-bit Linux.
        let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        if rc != 0 {
            return 0;
        }
        ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
    }

    static WALL: WallTime = WallTime;

    /// CPU time of the calling thread, in nanoseconds.
    pub struct CpuTime;

    impl Measurement for CpuTime {
        type Intermediate = u64;
        type Value = u64;
        fn start(&self) -> u64 {
            now_ns()
        }
        fn end(&self, start: u64) -> u64 {
            now_ns().saturating_sub(start)
        }
        fn add(&self, a: &u64, b: &u64) -> u64 {
            a + b
        }
        fn zero(&self) -> u64 {
            0
        }
        fn to_f64(&self, v: &u64) -> f64 {
            *v as f64
        }
        fn formatter(&self) -> &dyn ValueFormatter {
            WALL.formatter()
        }
    }
}

/// `ImageF32::scaled_region`'s shrink as it was before 2026-12-25: every grid point
/// sampled on its own (the comparison for the separable version).
fn shrink_point_by_point(img: &ImageF32, rect: [f64; 4], factor: f64) -> ImageF32 {
    let [x, y, w, h] = rect;
    let (ow, oh) = ((w * factor).round() as usize, (h * factor).round() as usize);
    let inv = 1.0 / factor;
    let n = inv.ceil() as usize;
    let step = inv / n as f64;
    let norm = 1.0 / (n * n) as f32;
    ImageF32::from_fn(ow, oh, |i, j| {
        let x0 = x + i as f64 * inv + 0.5 * step - 0.5;
        let y0 = y + j as f64 * inv + 0.5 * step - 0.5;
        let mut acc = 0.0f32;
        for b in 0..n {
            for a in 0..n {
                acc += img.sample(x0 + a as f64 * step, y0 + b as f64 * step);
            }
        }
        acc * norm
    })
}

fn bench_warp(c: &mut Criterion) {
    bench_cases(c, "wall");
}

fn bench_cases<M: criterion::measurement::Measurement + 'static>(
    c: &mut Criterion<M>,
    clock: &str,
) {
    let (frame, target) = setup();
    let gray = GrayImage::from_fn(640, 480, |x, y| Luma([((x * 7 + y * 13) % 251) as u8]));
    let rgb = RgbImage::from_fn(640, 480, |x, y| {
        Rgb([(x % 256) as u8, (y % 256) as u8, ((x + y) % 256) as u8])
    });
    let grayf = ImageF32::from_gray(&gray);
    let mut tex1 = vec![0.0f32; frame.num_samples()];
    let mut tex3 = vec![0.0f32; 3 * frame.num_samples()];

    c.bench_function(
        &format!("{clock}/sample_texture gray u8 10k px from 640x480"),
        |b| {
            b.iter(|| {
                sample_texture(&frame, black_box(&target), black_box(&gray), &mut tex1)
                    .expect("samples")
            })
        },
    );
    c.bench_function(
        &format!("{clock}/sample_texture gray f32 10k px from 640x480"),
        |b| {
            b.iter(|| {
                sample_texture(&frame, black_box(&target), black_box(&grayf), &mut tex1)
                    .expect("samples")
            })
        },
    );
    c.bench_function(
        &format!("{clock}/sample_texture rgb u8 10k px from 640x480"),
        |b| {
            b.iter(|| {
                sample_texture(&frame, black_box(&target), black_box(&rgb), &mut tex3)
                    .expect("samples")
            })
        },
    );
    let mut warp = PiecewiseAffine::new(&frame, &target.points).expect("warp");
    c.bench_function(
        "PiecewiseAffine set_target + sample gray u8 (reused)",
        |b| {
            b.iter(|| {
                warp.set_target(&frame, black_box(&target.points))
                    .expect("target");
                warp.sample(&frame, black_box(&gray), &mut tex1)
                    .expect("samples")
            })
        },
    );
    // The tracker's view of a large face (aam-track --rescale-beyond): a 640-pixel
    // square around a 214-pixel face shrunk to the model's 90 pixels.
    c.bench_function(
        &format!("{clock}/scaled_region 640x640 by 0.42 (separable)"),
        |b| b.iter(|| grayf.scaled_region(black_box([0.0, -80.0, 640.0, 640.0]), 0.42)),
    );
    c.bench_function(
        &format!("{clock}/scaled_region 640x640 by 0.42 (point by point, before)"),
        |b| b.iter(|| shrink_point_by_point(&grayf, black_box([0.0, -80.0, 640.0, 640.0]), 0.42)),
    );
    c.bench_function(&format!("{clock}/ReferenceFrame::new 10k px"), |b| {
        let shape = frame.reference_shape();
        b.iter(|| {
            ReferenceFrame::new(black_box(&shape), frame.triangulation().clone()).expect("frame")
        })
    });
}

criterion_group!(benches, bench_warp);

#[cfg(target_os = "linux")]
criterion_group! {
    name = cpu_benches;
    config = Criterion::default().with_measurement(cpu_time::CpuTime);
    targets = bench_warp_cpu
}

#[cfg(target_os = "linux")]
fn bench_warp_cpu(c: &mut Criterion<cpu_time::CpuTime>) {
    bench_cases(c, "cpu");
}

#[cfg(target_os = "linux")]
criterion_main!(benches, cpu_benches);
#[cfg(not(target_os = "linux"))]
criterion_main!(benches);
