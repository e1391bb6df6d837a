//! The fitters side by side on IMM, leave one person out: every held-out image fitted
//! from AAM-API's eight perturbed starts and from the truth, by each fitter kind; mean and
//! median point-to-point error (pixels of the original images) and milliseconds a fit.
//!
//! `cargo run --release -p facecap-aam --example fitters -- [CACHE_DIR] [KIND,...] [PRIOR]`
//! (reads `../shared/data/imm-frontal`; fold models are kept in `CACHE_DIR`, default
//! `target/fitters-folds`, and reused when present).

use facecap_aam::eval::{Folds, Start, fold_key, perturbed_state, point_to_point, stats};
use facecap_aam::settings::BuildSettings;
use facecap_aam::training::{TrainingExample, TrainingSet, expand_inputs};
use facecap_aam::{AamModel, FitSettings, Fitter, FitterKind};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cache = std::path::PathBuf::from(
        args.get(1)
            .cloned()
            .unwrap_or_else(|| "target/fitters-folds".into()),
    );
    let kinds: Vec<FitterKind> = match args.get(2) {
        Some(s) => s
            .split(',')
            .map(|n| FitterKind::from_name(n).unwrap_or_else(|| panic!("unknown fitter {n}")))
            .collect(),
        None => FitterKind::ALL.to_vec(),
    };
    let prior: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let dir = facecap_core::shared::data_dir().join("imm-frontal");
    if !dir.is_dir() {
        eprintln!("{} is missing", dir.display());
        return;
    }
    std::fs::create_dir_all(&cache).expect("cache folder");
    let files = expand_inputs(&[dir.to_string_lossy().into_owned()]).expect("inputs");
    let build = BuildSettings {
        loss_folds: 0,
        detector_calibration: false,
        ..BuildSettings::default()
    };
    let set = TrainingSet::load_for(&files, &build, None, &mut |_, _| {}).expect("set");
    let folds = Folds::GroupsBefore("_".into());
    let mut keys: Vec<String> = set.examples.iter().map(|e| fold_key(e, &folds)).collect();
    keys.sort();
    keys.dedup();
    let starts = Start::aam_api_set();
    let n_k = kinds.len();
    let mut pert = vec![Vec::new(); n_k];
    let mut truth_fits = vec![Vec::new(); n_k];
    let mut ms = vec![Vec::new(); n_k];
    for key in &keys {
        let (test, train): (Vec<&TrainingExample>, Vec<&TrainingExample>) = set
            .examples
            .iter()
            .partition(|e| &fold_key(e, &folds) == key);
        let path = cache.join(format!("fold_{key}.amf"));
        let model = match AamModel::load(&path) {
            Ok(m) => m,
            Err(_) => {
                let m = AamModel::build_from(&train, &build, &mut |_, _, _| {}).expect("build");
                m.save(&path).expect("save");
                m
            }
        };
        for (ki, &kind) in kinds.iter().enumerate() {
            let mut fitter = Fitter::new(
                &model,
                FitSettings {
                    fitter: kind,
                    shape_prior: prior,
                    ..FitSettings::default()
                },
            );
            for e in &test {
                let truth = e.shape.xy();
                for s in &starts {
                    let st = perturbed_state(&fitter, &truth, s, true).expect("start");
                    let r = fitter.fit(&e.pyramid, &st).expect("fit");
                    pert[ki].push(point_to_point(&r.shape.xy(), &truth).expect("pt") / e.scale);
                    ms[ki].push(1e3 * r.seconds);
                }
                let z = Start::Perturbed {
                    dx: 0.0,
                    dy: 0.0,
                    rot_deg: 0.0,
                    scale: 1.0,
                };
                let st = perturbed_state(&fitter, &truth, &z, false).expect("start");
                let r = fitter.fit(&e.pyramid, &st).expect("fit");
                truth_fits[ki].push(point_to_point(&r.shape.xy(), &truth).expect("pt") / e.scale);
            }
        }
        eprint!("{key} ");
    }
    eprintln!();
    println!("| fitter | perturbed mean | median | from truth mean | ms a fit (median) |");
    println!("|---|---|---|---|---|");
    for (ki, kind) in kinds.iter().enumerate() {
        let p = stats(&pert[ki]);
        let t = stats(&truth_fits[ki]);
        let m = stats(&ms[ki]);
        println!(
            "| {} | {:.3} | {:.3} | {:.3} | {:.2} |",
            kind.name(),
            p.mean,
            p.median,
            t.mean,
            m.median
        );
    }
}
