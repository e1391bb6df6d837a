//! The IMM leave-one-person-out evaluation (slow: opt-in with `--ignored`, in release).
//!
//! `cargo test --release -p facecap-aam --test imm_eval -- --ignored --nocapture`

use std::path::PathBuf;

use facecap_aam::eval::{EvalOptions, Folds, Start, evaluate, stats};
use facecap_aam::settings::BuildSettings;
use facecap_aam::training::expand_inputs;
use facecap_aam::{FitSettings, TrainingSet};
use facecap_core::scheme::Scheme;

fn shared() -> PathBuf {
    std::env::var_os("FACECAP_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        })
}

#[test]
#[ignore = "slow: the full IMM leave-one-person-out evaluation"]
fn imm_leave_one_person_out_meets_the_targets() {
    let dir = shared().join("imm-frontal");
    if !dir.is_dir() {
        eprintln!("skipping: {} is missing", dir.display());
        return;
    }
    let files = expand_inputs(&[dir.to_string_lossy().into_owned()]).unwrap();
    let scheme = Scheme::builtin("imm-73").unwrap();
    let build = BuildSettings {
        shape_variance: 0.98,
        texture_variance: 0.98,
        combined_variance: 0.98,
        ..BuildSettings::default()
    };
    let set = TrainingSet::load(&files, build.levels, Some(&scheme)).unwrap();
    assert_eq!(set.len(), 100);
    let options = EvalOptions {
        folds: Folds::GroupsBefore("_".into()),
        starts: Start::aam_api_set(),
        build,
        fit: FitSettings::default(),
        auto: Default::default(),
        scheme: Some(scheme),
    };
    let report = evaluate(&set, &options, &mut |_, _, _| {}).unwrap();
    println!("{}", report.table("IMM leave one person out"));
    let pt: Vec<f64> = report.records.iter().map(|r| r.pt_pt).collect();
    let init: Vec<f64> = report.records.iter().map(|r| r.initial_pt_pt).collect();
    let s = stats(&pt);
    assert_eq!(s.n, 800);
    assert!(
        stats(&init).mean > 14.0,
        "the starts are as far as menpofit's (~14.5 px)"
    );
    assert!(s.mean < 5.0, "mean {:.3} px", s.mean);
    assert!(s.median < 4.0, "median {:.3} px", s.median);
}

#[test]
#[ignore = "slow: leave-one-out on icaam-cootes"]
fn cootes_leave_one_out() {
    let dir = shared().join("icaam-cootes");
    if !dir.is_dir() {
        eprintln!("skipping: {} is missing", dir.display());
        return;
    }
    let files = expand_inputs(&[dir.to_string_lossy().into_owned()]).unwrap();
    let scheme = Scheme::builtin("cootes-58").unwrap();
    let build = BuildSettings {
        triangulation: Some(dir.join("triangulation.txt")),
        ..BuildSettings::default()
    };
    let set = TrainingSet::load(&files, build.levels, Some(&scheme)).unwrap();
    let options = EvalOptions {
        folds: Folds::LeaveOneOut,
        starts: Start::aam_api_set(),
        build,
        fit: FitSettings::default(),
        auto: Default::default(),
        scheme: Some(scheme),
    };
    let report = evaluate(&set, &options, &mut |_, _, _| {}).unwrap();
    println!("{}", report.table("icaam-cootes leave one out"));
    let s = stats(&report.records.iter().map(|r| r.pt_pt).collect::<Vec<_>>());
    assert!(s.mean < 5.0 && s.max < 10.0, "{s:?}");
}
