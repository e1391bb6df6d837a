//! `stereo-calibrate`: argument parsing and wiring only; the work is `facecap-calib`'s.

mod args;

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;
use facecap_calib::pipeline::{
    ImagePair, RigOptions, calibrate_detections, check_sizes, detect_pairs, rectified_pair_image,
};
use facecap_calib::subpix::SubPixMethod;
use facecap_camera::{CalibrationFile, write_calibration};
use facecap_capture::StereoFiles;
use facecap_core::fsutil::write_atomic;
use rayon::prelude::*;

use args::Args;

fn bar(n: usize, msg: &'static str, quiet: bool) -> facecap_cli::ProgressBar {
    let b = facecap_cli::progress(n as u64, quiet);
    b.set_message(msg);
    b
}

fn run(args: Args) -> Result<()> {
    let mut out = facecap_cli::Stdout::lock();
    // Left and right images paired in sorted order, loaded in parallel.
    let files = StereoFiles::sorted(&args.left, &args.right)?;
    let pb = bar(files.len(), "loading", args.quiet);
    let pairs: Vec<ImagePair> = (0..files.len())
        .into_par_iter()
        .map(|i| {
            let (l, r) = files.pair(i).context("a pair index")?;
            let p = files.load(i).context("a pair index")??;
            let pair = ImagePair {
                left_name: l.display().to_string(),
                right_name: r.display().to_string(),
                left: p.left.image.into_grey(),
                right: p.right.image.into_grey(),
            };
            pb.inc(1);
            Ok(pair)
        })
        .collect::<Result<_>>()?;
    pb.finish_and_clear();
    let size = check_sizes(&pairs)?;

    let mut opts = RigOptions::new(args.board, args.square);
    opts.detector.subpix.half_window = args.subpix_window.max(1);
    opts.detector.subpix.method = match args.subpix {
        args::SubPix::Opencv => SubPixMethod::OpenCv,
        args::SubPix::Direct => SubPixMethod::Direct,
    };
    opts.stereo.fix_intrinsics = !args.refine_intrinsics;
    opts.stereo.mono.fit_skew = args.skew;
    opts.stereo.mono.fit_k3 = !args.no_k3;
    opts.stereo.mono.fit_tangential = !args.no_tangential;

    let pb = bar(pairs.len(), "detecting", args.quiet);
    let detections = detect_pairs(&pairs, args.board, &opts.detector, &|| pb.inc(1));
    pb.finish_and_clear();
    for d in &detections {
        for (name, r) in [(&d.left_name, &d.left), (&d.right_name, &d.right)] {
            if let Err(e) = r {
                eprintln!("rejected {name}: {e}");
            }
        }
    }
    let calib = calibrate_detections(detections, size, &opts)?;
    write!(out, "{}", calib.text_report())?;

    let file = CalibrationFile {
        rig: *calib.rig(),
        rectification: Some(calib.rectification),
    };
    write_calibration(&args.out, &file)
        .with_context(|| format!("writing `{}`", args.out.display()))?;
    writeln!(out, "wrote {}", args.out.display())?;
    if let Some(y) = &args.yaml {
        write_calibration(y, &file).with_context(|| format!("writing `{}`", y.display()))?;
        writeln!(out, "wrote {}", y.display())?;
    }
    if let Some(j) = &args.json {
        let text = serde_json::to_string_pretty(&calib.report())?;
        write_atomic(j, (text + "\n").as_bytes())
            .with_context(|| format!("writing `{}`", j.display()))?;
        writeln!(out, "wrote {}", j.display())?;
    }
    if let Some(dir) = &args.rectify_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("creating `{}`", dir.display()))?;
        let pb = bar(calib.used.len(), "rectifying", args.quiet);
        calib.used.par_iter().try_for_each(|&i| -> Result<()> {
            let img = rectified_pair_image(&calib, &pairs[i].left, &pairs[i].right, 32);
            let stem = Path::new(&pairs[i].left_name)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned());
            let out = dir.join(format!(
                "{}_rectified.png",
                stem.unwrap_or_else(|| format!("pair{i:03}"))
            ));
            let mut png = std::io::Cursor::new(Vec::new());
            img.write_to(&mut png, image::ImageFormat::Png)?;
            write_atomic(&out, png.get_ref())
                .with_context(|| format!("writing `{}`", out.display()))?;
            pb.inc(1);
            Ok(())
        })?;
        pb.finish_and_clear();
        writeln!(
            out,
            "wrote {} rectified pairs to {}",
            calib.used.len(),
            dir.display()
        )?;
    }
    Ok(())
}

fn main() -> ExitCode {
    facecap_cli::main("stereo-calibrate", || run(Args::parse()))
}
