//! Timed report: a 100-pair database (procedural head, or the ICT head with `ict`) on
//! 2 threads, with peak memory. `cargo run --release -p facecap-synth --example synth_timing [ict]`
use facecap_synth::database::{DatabaseConfig, HeadChoice, generate};

fn main() {
    let ict = std::env::args().any(|a| a == "ict");
    let ss: u32 = std::env::var("SS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2);
    let cfg = DatabaseConfig {
        seed: 3,
        head: if ict {
            HeadChoice::Ict {
                dir: facecap_core::shared::data_dir().join("ict-facekit"),
            }
        } else {
            HeadChoice::Procedural
        },
        subjects: 10,
        mixtures: 3, // 10 subjects x (7 expressions + 3 mixtures) = 100 pairs
        supersampling: ss,
        ..Default::default()
    };
    let dir = std::env::temp_dir().join("facecap-synth-timing");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let t = std::time::Instant::now();
    let m = pool
        .install(|| generate(&cfg, &dir, &|_, _, _| {}))
        .unwrap();
    let secs = t.elapsed().as_secs_f64();
    let hwm = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM"))
                .map(|l| l.to_string())
        })
        .unwrap_or_default();
    println!(
        "{} pairs ({} head, supersampling {ss}) on 2 threads: {secs:.1} s ({:.0} ms per pair); peak memory {hwm}",
        m.faces.len(),
        if ict { "ICT" } else { "procedural" },
        secs * 1000.0 / m.faces.len() as f64
    );
    let _ = std::fs::remove_dir_all(&dir);
}
