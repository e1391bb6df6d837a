//! The same seed gives byte-identical files whatever the number of threads, and a small
//! render matches a committed checksum (so a change of any pixel on any machine shows).

use std::collections::BTreeMap;
use std::path::Path;

use facecap_synth::database::{DatabaseConfig, generate};
use facecap_synth::expression::Expression;
use facecap_synth::rig::RigKind;

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for sub in ["", "faces", "sequence", "chessboards"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                out.insert(
                    p.strip_prefix(dir).unwrap().to_string_lossy().into_owned(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

/// FNV-1a, 64 bits.
fn fnv(bytes: &[u8]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    h
}

fn config() -> DatabaseConfig {
    DatabaseConfig {
        seed: 42,
        subjects: 2,
        expressions: vec![Expression::Neutral, Expression::Happiness],
        mixtures: 1,
        rig: RigKind::Unrectified,
        supersampling: 2,
        sequence_frames: 2,
        chessboards: 1,
        board_supersampling: 1,
        ..Default::default()
    }
}

#[test]
fn same_seed_same_bytes_on_one_and_two_threads() {
    let run = |threads: usize| {
        let dir = tempfile::tempdir().unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| generate(&config(), dir.path(), &|_, _, _| {}))
            .unwrap();
        (files(dir.path()), dir)
    };
    let (a, _da) = run(1);
    let (b, _db) = run(2);
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (k, v) in &a {
        assert!(v == &b[k], "{k} differs between 1 and 2 threads");
    }
    assert!(a.len() > 20, "{} files", a.len());
    // Another seed gives other pictures.
    let dir = tempfile::tempdir().unwrap();
    let mut c = config();
    c.seed = 43;
    generate(&c, dir.path(), &|_, _, _| {}).unwrap();
    let other = files(dir.path());
    assert_ne!(
        other["faces/s01_happiness.left.png"],
        a["faces/s01_happiness.left.png"]
    );
    // Subject 0 is the default head for every seed: only pose, light and background change.
    assert_ne!(
        other["faces/s00_neutral.left.png"],
        a["faces/s00_neutral.left.png"]
    );
}

#[test]
fn golden_checksums() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = DatabaseConfig {
        seed: 1,
        subjects: 1,
        expressions: vec![Expression::Surprise],
        supersampling: 1,
        ..Default::default()
    };
    generate(&cfg, dir.path(), &|_, _, _| {}).unwrap();
    let f = files(dir.path());
    let got: Vec<(String, String)> = [
        "faces/s00_surprise.left.png",
        "faces/s00_surprise.gt.json",
        "rig.ini",
    ]
    .iter()
    .map(|k| (k.to_string(), format!("{:016x}", fnv(&f[*k]))))
    .collect();
    eprintln!("{got:?}");
    let expected = [
        ("faces/s00_surprise.left.png", "8f4270a3673375b7"),
        ("faces/s00_surprise.gt.json", "a957309db3ac7c73"),
        ("rig.ini", "59e505e9c4ebf261"),
    ];
    for ((k, g), (ek, e)) in got.iter().zip(expected) {
        assert_eq!(k, ek);
        assert_eq!(
            g, e,
            "{k}: checksum changed (if the change is intended, update the golden value)"
        );
    }
}
