//! Evaluates matching settings on a facecap-synth database (generated into the given
//! folder if it has none): `cargo run --release -p facecap-stereo --example eval_synth -- DIR [rectified|unrectified]`.

use facecap_camera::read_calibration;
use facecap_core::formats::read_shape2;
use facecap_core::imageops::load_gray;
use facecap_stereo::annotate::{AnnotateOptions, StereoAnnotator};
use facecap_stereo::matching::MatchCost;
use facecap_synth::database::{DatabaseConfig, FaceTruthFile, generate};
use facecap_synth::expression::Expression;
use facecap_synth::rig::RigKind;
use nalgebra::Vector3;
use std::collections::BTreeMap;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(&args[1]);
    let kind = if args.get(2).map(String::as_str) == Some("unrectified") {
        RigKind::Unrectified
    } else {
        RigKind::Rectified
    };
    if !dir.join("rig.ini").exists() {
        let config = DatabaseConfig {
            subjects: 2,
            expressions: Expression::ALL.to_vec(),
            rig: kind,
            supersampling: 2,
            ..Default::default()
        };
        generate(&config, &dir, &|_, _, _| {}).unwrap();
    }
    let calib = read_calibration(&dir.join("rig.ini")).unwrap();
    let faces = dir.join("faces");
    let mut names: Vec<_> = std::fs::read_dir(&faces)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "asf"))
        .collect();
    names.sort();
    let data: Vec<_> = names
        .iter()
        .map(|asf| {
            let truth: FaceTruthFile = serde_json::from_str(
                &std::fs::read_to_string(asf.with_extension("gt.json")).unwrap(),
            )
            .unwrap();
            let shape = read_shape2(asf).unwrap().to_pixels(640, 480).unwrap();
            (
                truth.clone(),
                shape,
                load_gray(&faces.join(&truth.images[0])).unwrap(),
                load_gray(&faces.join(&truth.images[1])).unwrap(),
            )
        })
        .collect();
    let verbose = std::env::var("VERBOSE").is_ok();
    let only = std::env::var("ONLY").is_ok();
    for cost in [
        MatchCost::GradientSsd,
        MatchCost::GreySsd,
        MatchCost::GradientZncc,
    ] {
        if only && cost != MatchCost::GradientSsd {
            continue;
        }
        for window in [11usize, 15, 21, 31] {
            if only && window != 21 {
                continue;
            }
            for sigma in [0.0, 3.0, 5.0, 7.0] {
                let mut opts = AnnotateOptions::for_depths(300.0, 900.0);
                opts.matching.cost = cost;
                opts.matching.window = window;
                opts.matching.weight_sigma = sigma;
                opts.matching.shifted_windows = std::env::var("SHIFT").is_ok();
                let ann = StereoAnnotator::new(calib.rig, None, opts).unwrap();
                let rect = ann.rectification;
                let (mut n, mut ok, mut within) = (0, 0, 0);
                let mut e3 = Vec::new();
                let mut per_name: BTreeMap<String, (usize, f64)> = BTreeMap::new();
                for (truth, shape, l, r) in &data {
                    let res = ann.annotate(l, r, &shape.points);
                    for (i, p) in res.points.iter().enumerate() {
                        let lm = &truth.landmarks;
                        if !(lm.visible[0][i] && lm.visible[1][i]) {
                            continue;
                        }
                        n += 1;
                        let x = Vector3::from(lm.points_mm[i]);
                        let (_, d) = rect.project(&(rect.r1 * x)).unwrap();
                        if !p.is_usable() {
                            continue;
                        }
                        ok += 1;
                        let e = (p.matched.disparity - d).abs();
                        if e < 0.5 {
                            within += 1;
                        }
                        let pe = per_name.entry(lm.names[i].clone()).or_default();
                        pe.0 += 1;
                        pe.1 += e;
                        e3.push((rect.r1.transpose() * p.point_mm.unwrap() - x).norm());
                    }
                }
                e3.sort_by(f64::total_cmp);
                println!(
                    "{cost:?} w{window} s{sigma}: {n} pts, {ok} ok, within {:.3}, 3D mean {:.3} median {:.3}",
                    within as f64 / n as f64,
                    e3.iter().sum::<f64>() / e3.len() as f64,
                    e3[e3.len() / 2]
                );
                if verbose {
                    for (k, (c, s)) in &per_name {
                        println!("   {k}: {:.3}", s / *c as f64);
                    }
                }
            }
        }
    }
}
