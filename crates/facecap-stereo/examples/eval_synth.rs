//! Evaluates matching settings on a facecap-synth database (generated into the given
//! folder if it has none): `cargo run --release -p facecap-stereo --example eval_synth -- DIR [rectified|unrectified]`.

#[path = "../tests/common/mod.rs"]
mod common;

use common::{generate_faces, landmark_errors, load_face};

use facecap_camera::read_calibration;
use facecap_core::fsutil::files_with_extension;
use facecap_stereo::annotate::{AnnotateOptions, StereoAnnotator};
use facecap_stereo::matching::MatchCost;
use facecap_synth::rig::RigKind;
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
        generate_faces(&dir, kind);
    }
    let calib = read_calibration(&dir.join("rig.ini")).unwrap();
    let faces = dir.join("faces");
    let names = files_with_extension(&faces, "asf").unwrap();
    let data: Vec<_> = names.iter().map(|asf| load_face(&faces, asf)).collect();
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
                for face in &data {
                    let res = ann.annotate(&face.left, &face.right, &face.shape.points);
                    for (i, errors) in landmark_errors(&rect, &face.truth, &res) {
                        n += 1;
                        let Some((e, e_3d)) = errors else {
                            continue;
                        };
                        ok += 1;
                        if e < 0.5 {
                            within += 1;
                        }
                        let name = face.truth.landmarks.names[i].clone();
                        let pe = per_name.entry(name).or_default();
                        pe.0 += 1;
                        pe.1 += e;
                        e3.push(e_3d);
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
