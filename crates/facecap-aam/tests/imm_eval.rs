//! The IMM leave-one-person-out evaluation (slow: opt-in with `--ignored`, in release).
//!
//! `cargo test --release -p facecap-aam --test imm_eval -- --ignored --nocapture`

use std::path::PathBuf;

use facecap_aam::eval::{EvalOptions, Folds, LossTally, Start, evaluate, stats};
use facecap_aam::settings::BuildSettings;
use facecap_aam::training::expand_inputs;
use facecap_aam::{FitSettings, TrainingSet};
use facecap_core::scheme::Scheme;

fn shared() -> PathBuf {
    facecap_core::shared::data_dir()
}

/// Leave one person out on IMM from AAM-API's perturbed starts; returns the mean and
/// median point-to-point error in pixels and the mean shape-model floor.
fn imm_leave_one_person_out(
    build: BuildSettings,
    title: &str,
    loss_test: bool,
) -> Option<(f64, f64, f64, Option<LossTally>)> {
    let dir = shared().join("imm-frontal");
    if !dir.is_dir() {
        eprintln!("skipping: {} is missing", dir.display());
        return None;
    }
    let files = expand_inputs(&[dir.to_string_lossy().into_owned()]).unwrap();
    let scheme = Scheme::builtin("imm-73").unwrap();
    let set = TrainingSet::load_for(&files, &build, Some(&scheme), &mut |_, _| {}).unwrap();
    assert_eq!(set.len(), 100);
    let options = EvalOptions {
        folds: Folds::GroupsBefore("_".into()),
        starts: if loss_test {
            let mut starts = Start::aam_api_set();
            starts.extend(Start::wrong_set());
            starts
        } else {
            Start::aam_api_set()
        },
        build,
        fit: FitSettings::default(),
        auto: Default::default(),
        scheme: Some(scheme),
        loss_test,
        track: Default::default(),
    };
    let report = evaluate(&set, &options, &mut |_, _, _| {}).unwrap();
    println!("{}", report.table(title));
    let perturbed: Vec<_> = report
        .records
        .iter()
        .filter(|r| r.kind == "perturbed")
        .collect();
    let pt: Vec<f64> = perturbed.iter().map(|r| r.pt_pt).collect();
    let init: Vec<f64> = perturbed.iter().map(|r| r.initial_pt_pt).collect();
    let s = stats(&pt);
    assert_eq!(s.n, 800);
    assert!(
        stats(&init).mean > 14.0,
        "the starts are as far as menpofit's (~14.5 px)"
    );
    let tally = loss_test.then(|| {
        println!("{}", report.loss_table());
        LossTally::of(&report.records)
    });
    Some((s.mean, s.median, stats(&report.shape_floor).mean, tally))
}

/// The target (mean under 5 px, median under 4 px), with RGB textures and 98%
/// of the variance kept in each model (menpofit's AAM, the reference, keeps all of it).
#[test]
#[ignore = "slow: the full IMM leave-one-person-out evaluation"]
fn imm_leave_one_person_out_meets_the_targets() {
    let build = BuildSettings {
        channels: facecap_aam::TextureChannels::Rgb,
        shape_variance: 0.98,
        texture_variance: 0.98,
        combined_variance: 0.98,
        ..BuildSettings::default()
    };
    let Some((mean, median, _, _)) =
        imm_leave_one_person_out(build, "IMM, RGB, 98% variance", false)
    else {
        return;
    };
    assert!(mean < 5.0, "mean {mean:.3} px");
    assert!(median < 4.0, "median {median:.3} px");
}

/// With the defaults (edge features, 4 levels, mirrored training images, faces at 90 px)
/// both targets hold with 95% of the variance; and the loss test, calibrated when the
/// model is built, keeps the right fits and flags the wrong ones (deliberately wrong
/// starts: shifted by a face width, a quarter turn, half or double the size, the
/// background).
#[test]
#[ignore = "slow: the full IMM leave-one-person-out evaluation"]
fn imm_leave_one_person_out_with_the_defaults() {
    let Some((mean, median, floor, tally)) =
        imm_leave_one_person_out(BuildSettings::default(), "IMM, defaults", true)
    else {
        return;
    };
    assert!(mean < 4.0, "mean {mean:.3} px");
    assert!(median < 4.0, "median {median:.3} px");
    assert!(floor < median, "floor {floor:.3} px");
    let t = tally.expect("the loss test ran");
    let kept_right = t.kept_right as f64 / t.kept.max(1) as f64;
    let flagged = t.wrong_flagged as f64 / t.wrong.max(1) as f64;
    let right_lost = t.right_lost as f64 / t.right.max(1) as f64;
    assert!(t.wrong > 500, "{t:?}");
    assert!(
        kept_right > 0.99,
        "kept fits that are right: {kept_right:.4} ({t:?})"
    );
    assert!(flagged > 0.99, "wrong fits flagged: {flagged:.4} ({t:?})");
    assert!(
        right_lost < 0.01,
        "right fits lost: {right_lost:.4} ({t:?})"
    );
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
    let set = TrainingSet::load_for(&files, &build, Some(&scheme), &mut |_, _| {}).unwrap();
    let options = EvalOptions {
        folds: Folds::LeaveOneOut,
        starts: Start::aam_api_set(),
        build,
        fit: FitSettings::default(),
        auto: Default::default(),
        scheme: Some(scheme),
        loss_test: false,
        track: Default::default(),
    };
    let report = evaluate(&set, &options, &mut |_, _, _| {}).unwrap();
    println!("{}", report.table("icaam-cootes leave one out"));
    let s = stats(&report.records.iter().map(|r| r.pt_pt).collect::<Vec<_>>());
    assert!(s.mean < 5.0 && s.max < 10.0, "{s:?}");
}
