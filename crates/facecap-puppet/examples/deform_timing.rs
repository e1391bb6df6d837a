//! Per-frame deformation cost on the ICT mesh, as wall time and as this thread's CPU time
//! (from /proc/thread-self/schedstat, so that a loaded machine does not inflate it):
//! `cargo run --release -p facecap-puppet --example deform_timing [ICT_DIR]`.

mod common;

use facecap_core::scheme::Scheme;
use facecap_puppet::{DeformKind, IdwOptions, Puppet, RbfOptions, ict};
use nalgebra::Vector3;
use std::time::Instant;

fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = common::ict_dir();
    let (mesh, strings) = ict::read_neutral(&dir)?;
    let scheme = Scheme::builtin("ibug-68")?;
    let frames: Vec<Vec<Vector3<f64>>> = (0..64)
        .map(|f| {
            (0..68)
                .map(|i| {
                    Vector3::new(
                        ((i + f) as f64 * 0.37).sin(),
                        ((i * f) as f64 * 0.11).cos(),
                        0.1,
                    ) * 0.3
                })
                .collect()
        })
        .collect();
    for (name, kind) in [
        ("IDW", DeformKind::Idw(IdwOptions::default())),
        (
            "RBF (default, pruned)",
            DeformKind::Rbf(RbfOptions::default()),
        ),
        (
            "RBF dense",
            DeformKind::Rbf(RbfOptions {
                prune: 0.0,
                ..Default::default()
            }),
        ),
    ] {
        let p = Puppet::bind(mesh.clone(), strings.clone(), Some(&scheme), kind)?;
        let mut out = Vec::new();
        for f in &frames {
            p.pose_into(f, &mut out)?;
        }
        let reps = 2000;
        let c0 = thread_cpu_ns();
        let t0 = Instant::now();
        for r in 0..reps {
            p.pose_into(&frames[r % frames.len()], &mut out)?;
            std::hint::black_box(&out);
        }
        let wall = t0.elapsed().as_secs_f64() / reps as f64;
        let cpu = match (c0, thread_cpu_ns()) {
            (Some(a), Some(b)) => format!("{:.1} µs", (b - a) as f64 / 1e3 / reps as f64),
            _ => "n/a".into(),
        };
        println!(
            "{name}: wall {:.1} µs/frame, thread CPU {cpu}/frame ({} vertices)",
            wall * 1e6,
            p.mesh.vertex_count()
        );
    }
    Ok(())
}
