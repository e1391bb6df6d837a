//! Where the IMM leave-one-person-out error comes from: per held-out image, the
//! shape-model floor (the truth projected onto the shape model), the combined-model floor
//! (the combined parameters estimated from the truth's texture, no search), the search
//! started at the truth and from the mean shape aligned to the truth, and the pose part
//! of the fit-from-truth error.
//!
//! `cargo run --release -p facecap-aam --example imm_error_budget -- [grey|rgb] [SHAPE_VARIANCE]`
//! (reads `../shared/data/imm-frontal`).

use facecap_aam::eval::{Folds, Start, fold_key, perturbed_state, point_to_point, stats};
use facecap_aam::settings::BuildSettings;
use facecap_aam::training::{TrainingExample, TrainingSet, expand_inputs};
use facecap_aam::{AamModel, FitSettings, Fitter, TextureChannels};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ch = if args.get(1).map(|s| s.as_str()) == Some("rgb") {
        TextureChannels::Rgb
    } else {
        TextureChannels::Grey
    };
    let sv: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.95);
    let dir = facecap_core::shared::data_dir().join("imm-frontal");
    if !dir.is_dir() {
        eprintln!("{} is missing", dir.display());
        return;
    }
    let files = expand_inputs(&[dir.to_string_lossy().into_owned()]).unwrap();
    let build = BuildSettings {
        channels: ch,
        shape_variance: sv,
        ..BuildSettings::default()
    };
    let set = TrainingSet::load(&files, build.levels, build.channels, None).unwrap();
    let folds = Folds::GroupsBefore("_".into());
    let mut keys: Vec<String> = set.examples.iter().map(|e| fold_key(e, &folds)).collect();
    keys.sort();
    keys.dedup();
    let (mut aligned, mut scale_err, mut trans) = (vec![], vec![], vec![]);
    let (mut from_truth, mut from_mean, mut comb_floor, mut shape_floor) =
        (vec![], vec![], vec![], vec![]);
    for key in &keys {
        let (test, train): (Vec<&TrainingExample>, Vec<&TrainingExample>) = set
            .examples
            .iter()
            .partition(|e| &fold_key(e, &folds) == key);
        let model = AamModel::build_from(&train, &build, &mut |_, _, _| {}).unwrap();
        let mut fitter = Fitter::new(&model, FitSettings::default());
        for e in test {
            let truth = e.shape.xy();
            shape_floor.push(facecap_aam::eval::shape_model_floor(&model, &truth).unwrap());
            let z = Start::Perturbed {
                dx: 0.0,
                dy: 0.0,
                rot_deg: 0.0,
                scale: 1.0,
            };
            let st = perturbed_state(&fitter, &truth, &z, false).unwrap();
            // combined floor: c from truth at level 0, no search
            let mut f0 = fitter.clone();
            f0.settings.max_iterations = 0;
            f0.settings.start_level = Some(0);
            let r0 = f0.fit(&e.pyramid, &st).unwrap();
            comb_floor.push(point_to_point(&r0.shape.xy(), &truth).unwrap());
            let r = fitter.fit(&e.pyramid, &st).unwrap();
            from_truth.push(point_to_point(&r.shape.xy(), &truth).unwrap());
            let fp = r.shape.xy().points;
            let al = facecap_core::procrustes::align_points(
                &fp,
                &truth.points,
                facecap_core::procrustes::FitKind::Similarity,
            )
            .unwrap();
            let moved: Vec<_> = fp.iter().map(|p| al.transform.apply_point(p)).collect();
            aligned.push(point_to_point(&truth.with_points(moved).unwrap(), &truth).unwrap());
            scale_err.push((al.transform.scale - 1.0).abs());
            let c1 = fp.iter().fold(nalgebra::Vector2::zeros(), |a, p| a + p) / fp.len() as f64;
            let c2 = truth
                .points
                .iter()
                .fold(nalgebra::Vector2::zeros(), |a, p| a + p)
                / fp.len() as f64;
            trans.push((c1 - c2).norm());
            let st = perturbed_state(&fitter, &truth, &z, true).unwrap();
            let r = fitter.fit(&e.pyramid, &st).unwrap();
            from_mean.push(point_to_point(&r.shape.xy(), &truth).unwrap());
        }
    }
    for (n, v) in [
        ("shape floor", &shape_floor),
        ("combined floor (c from truth texture)", &comb_floor),
        ("fit from truth", &from_truth),
        ("fit from mean aligned", &from_mean),
        ("from truth, after similarity alignment", &aligned),
        ("|scale-1|", &scale_err),
        ("centroid offset px", &trans),
    ] {
        let s = stats(v);
        println!("{n}: mean {:.3} median {:.3}", s.mean, s.median);
    }
}
