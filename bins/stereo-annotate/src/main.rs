//! `stereo-annotate`: argument parsing and wiring; the algorithms are in `facecap-stereo`.

mod args;

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Parser;
use facecap_camera::read_calibration;
use facecap_capture::NamingRule;
use facecap_core::aspect::aspect_test;
use facecap_stereo::annotate::{AnnotateOptions, StereoAnnotator};
use facecap_stereo::batch::{PairReport, complete_from_prior, run_pair};
use facecap_stereo::matching::{MatchCost, MatchParams};

use facecap_cli::{Outcome, Stdout};

use args::{BatchArgs, Cli, Command, Cost, GuiArgs, PairsArgs};

fn main() -> ExitCode {
    facecap_cli::main("stereo-annotate", || match Cli::parse().command {
        Command::Batch(a) => batch(&a),
        Command::AspectTest(a) => aspect(&a),
        Command::Gui(a) => gui(&a).map(|()| Outcome::Done),
    })
}

fn gui(a: &GuiArgs) -> Result<()> {
    let scheme = facecap_core::scheme::Scheme::builtin_or_file(&a.scheme)
        .with_context(|| format!("--scheme {}", a.scheme))?;
    let calib_path = match &a.calib {
        Some(c) => c.clone(),
        None => stereo_annotate::folder::find_calibration(&a.folder).with_context(|| {
            format!(
                "no calibration in {} or above it (rig.ini, rig.yml, calib.ini, ...): give --calib",
                a.folder.display()
            )
        })?,
    };
    let calib =
        read_calibration(&calib_path).with_context(|| format!("{}", calib_path.display()))?;
    if !(3..=101).contains(&a.window) || a.window.is_multiple_of(2) {
        bail!("--window must be odd, from 3 to 101, got {}", a.window);
    }
    let (near, far) = facecap_cli::parse_range(&a.depth_range, "--depth-range", "mm")?;
    if near <= 0.0 {
        bail!("--depth-range needs 0 < NEAR < FAR, got {}", a.depth_range);
    }
    let mut options = AnnotateOptions::for_depths(near, far);
    options.matching.window = a.window;
    let ann = StereoAnnotator::new(calib.rig, calib.rectification, options)?;
    let rules = if a.naming.is_empty() {
        NamingRule::defaults()
    } else {
        a.naming
            .iter()
            .map(|s| NamingRule::parse(s).map_err(anyhow::Error::from))
            .collect::<Result<_>>()?
    };
    let out = a.out.clone().unwrap_or_else(|| a.folder.clone());
    let folder = stereo_annotate::folder::AnnotationFolder::open(&a.folder, &out, &rules)?;
    let model = match &a.model {
        Some(m) => {
            let model = facecap_aam::AamModel::load(m)?;
            if model.shape.n_points != scheme.points() {
                bail!(
                    "--model {}: {} landmarks, the scheme {} has {}",
                    m.display(),
                    model.shape.n_points,
                    scheme.name(),
                    scheme.points()
                );
            }
            Some(model)
        }
        None => None,
    };
    let (ww, wh) = facecap_cli::parse_size(&a.size, "--size")?;
    facecap_gui::check_display("stereo-annotate gui")?;
    let spec = facecap_gui::Spec {
        name: "stereo-annotate",
        title: format!("stereo-annotate: {}", a.folder.display()),
        size: (ww, wh),
        renderer: a.renderer,
        bench_frames: a.bench_frames,
    };
    let mut model = model;
    facecap_gui::run(spec, || {
        // The model is loaded again only for the fallback's second window.
        let model = match model.take() {
            Some(m) => Some(m),
            None => match &a.model {
                Some(m) => Some(facecap_aam::AamModel::load(m)?),
                None => None,
            },
        };
        Ok(Window(stereo_annotate::gui::App::new(
            folder.clone(),
            ann.clone(),
            scheme.clone(),
            model,
        )))
    })
}

struct Window(stereo_annotate::gui::App);

impl facecap_gui::Window for Window {
    fn show(&mut self, ui: &mut eframe::egui::Ui) {
        self.0.show(ui);
    }
    fn set_cleared_background(&mut self, on: bool) {
        self.0.cleared_background = on;
    }
    fn bench_step(&mut self) {
        self.0.yaw += 1.0;
    }
}

/// Expands files, globs and folders ([`facecap_capture::inputs`]) into left-image
/// landmark files (`.asf`, `.pts`), in the inputs' order, without repeats.
fn expand_inputs(inputs: &[String]) -> Result<Vec<PathBuf>> {
    let out = facecap_capture::expand(inputs, &facecap_capture::FileKind::LANDMARKS_2D)?;
    if out.is_empty() {
        bail!("no landmark files");
    }
    Ok(out)
}

fn annotator(a: &PairsArgs) -> Result<StereoAnnotator> {
    let calib = read_calibration(&a.calib).with_context(|| format!("{}", a.calib.display()))?;
    // A window over 101 pixels is no longer a local match (and 999999 took 7.9 GB).
    if !(3..=101).contains(&a.window) || a.window.is_multiple_of(2) {
        bail!("--window must be odd, from 3 to 101, got {}", a.window);
    }
    if !(0.0..=1.0).contains(&a.min_confidence) {
        bail!("--min-confidence must be in 0..1");
    }
    let defaults = MatchParams::default();
    let matching = MatchParams {
        window: a.window,
        min_disparity: a.min_disparity.unwrap_or(defaults.min_disparity),
        max_disparity: a.max_disparity.unwrap_or(defaults.max_disparity),
        min_confidence: a.min_confidence,
        cost: match a.cost {
            Cost::Gradient => MatchCost::GradientSsd,
            Cost::Grey => MatchCost::GreySsd,
            Cost::Zncc => MatchCost::GradientZncc,
        },
        ..defaults
    };
    let depth_range = match &a.depth_range {
        None if a.min_disparity.is_none() && a.max_disparity.is_none() => Some((300.0, 900.0)),
        None => None,
        Some(s) => {
            let (n, f) = facecap_cli::parse_range(s, "--depth-range", "mm")?;
            if n <= 0.0 {
                bail!("--depth-range needs 0 < NEAR < FAR, got {s}");
            }
            Some((n, f))
        }
    };
    let options = AnnotateOptions {
        matching,
        depth_range,
        use_low_confidence: a.use_low_confidence,
        ..Default::default()
    };
    if options.depth_range.is_none() && matching.max_disparity < matching.min_disparity + 2 {
        bail!(
            "the disparity range {}..{} is too small",
            matching.min_disparity,
            matching.max_disparity
        );
    }
    let rect = if a.recompute_rectification {
        None
    } else {
        calib.rectification
    };
    Ok(StereoAnnotator::new(calib.rig, rect, options)?)
}

fn rules(a: &PairsArgs) -> Result<Vec<NamingRule>> {
    if a.naming.is_empty() {
        return Ok(NamingRule::defaults());
    }
    a.naming
        .iter()
        .map(|s| NamingRule::parse(s).map_err(anyhow::Error::from))
        .collect()
}

/// Runs every pair, with a progress bar that names the folder being worked on.
fn run_all(a: &PairsArgs, out: Option<&Path>, write: bool) -> Result<Vec<PairReport>> {
    let files = expand_inputs(&a.left_landmarks)?;
    let ann = annotator(a)?;
    let rules = rules(a)?;
    if let Some(o) = out {
        std::fs::create_dir_all(o).with_context(|| format!("cannot create {}", o.display()))?;
    }
    let mut by_folder: BTreeMap<PathBuf, Vec<PathBuf>> = BTreeMap::new();
    for f in files {
        by_folder
            .entry(f.parent().unwrap_or(Path::new("")).to_path_buf())
            .or_default()
            .push(f);
    }
    let total: usize = by_folder.values().map(Vec::len).sum();
    let bar = facecap_cli::progress(total as u64, false);
    let nfolders = by_folder.len();
    let mut reports = Vec::with_capacity(total);
    for (k, (folder, files)) in by_folder.iter().enumerate() {
        bar.set_message(format!(
            "pairs, folder {}/{nfolders} {}",
            k + 1,
            folder.display()
        ));
        for f in files {
            reports.push(run_pair(&ann, f, &rules, out, write));
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    Ok(reports)
}

fn fmt_opt2(v: Option<[f64; 2]>) -> String {
    v.map_or("-".into(), |v| format!("{:.3} {:.3}", v[0], v[1]))
}

fn batch(a: &BatchArgs) -> Result<Outcome> {
    let mut out = Stdout::lock();
    if a.fill_from_prior && !(a.prior_outlier_mm.is_finite() && a.prior_outlier_mm > 0.0) {
        anyhow::bail!(
            "--prior-outlier-mm {} must be a positive number",
            a.prior_outlier_mm
        );
    }
    let mut reports = run_all(&a.pairs, a.out.as_deref(), !a.fill_from_prior)?;
    if a.fill_from_prior {
        let ann = annotator(&a.pairs)?;
        let s = complete_from_prior(
            &ann,
            &mut reports,
            a.out.as_deref(),
            true,
            a.prior_outlier_mm,
        )
        .context("--fill-from-prior")?;
        writeln!(
            out,
            "shape prior from {} completely matched pairs: {} landmarks filled, {} replaced as outliers",
            s.prior_shapes, s.filled, s.dropped
        )?;
    }
    if let Some(j) = &a.json {
        let text = serde_json::to_string_pretty(&reports)?;
        facecap_core::fsutil::write_atomic(j, text.as_bytes())
            .with_context(|| format!("{}", j.display()))?;
    } else if !a.quiet {
        for r in &reports {
            writeln!(out, "# {}", r.landmarks.display())?;
            if let Some(o) = &r.output {
                writeln!(out, "# wrote {}", o.display())?;
            }
            if !r.points.is_empty() {
                writeln!(
                    out,
                    "# point  left_x left_y  disparity  confidence  status  right_x right_y  X Y Z (mm)"
                )?;
            }
            for p in &r.points {
                let xyz = p.xyz_mm.map_or("-".into(), |v| {
                    format!("{:.3} {:.3} {:.3}", v[0], v[1], v[2])
                });
                writeln!(
                    out,
                    "{:3}  {:.3} {:.3}  {:.3}  {:.3}  {:?}  {}  {}{}",
                    p.index,
                    p.left[0],
                    p.left[1],
                    p.disparity,
                    p.confidence,
                    p.status,
                    fmt_opt2(p.right),
                    xyz,
                    if p.from_prior {
                        "  (depth from the prior)"
                    } else {
                        ""
                    }
                )?;
            }
        }
    }
    let n_warnings: usize = reports.iter().map(|r| r.warnings.len()).sum();
    if a.quiet && n_warnings > 0 {
        eprintln!("{n_warnings} landmark warning(s) (listed without -q, and in --json)");
    } else {
        for r in &reports {
            for w in &r.warnings {
                eprintln!("warning: {}: {w}", r.landmarks.display());
            }
        }
    }
    let failed: Vec<&PairReport> = reports.iter().filter(|r| !r.ok()).collect();
    for r in &failed {
        eprintln!(
            "failed: {}: {}",
            r.landmarks.display(),
            r.error.as_deref().unwrap_or("")
        );
    }
    writeln!(
        out,
        "{} of {} pairs written, {} failed",
        reports.len() - failed.len(),
        reports.len(),
        failed.len()
    )?;
    Ok(if failed.is_empty() {
        Outcome::Done
    } else {
        Outcome::Partial
    })
}

fn aspect(a: &PairsArgs) -> Result<Outcome> {
    let mut out = Stdout::lock();
    let reports = run_all(a, None, false)?;
    let mut s3 = Vec::new();
    let mut s2 = Vec::new();
    let mut failed = 0;
    for r in &reports {
        match r.points_mm() {
            Some(p) if r.ok() => {
                s3.push(p);
                let name = r
                    .landmarks
                    .file_stem()
                    .unwrap_or_default()
                    .to_string_lossy()
                    .into_owned();
                s2.push((
                    name,
                    r.points
                        .iter()
                        .map(|p| nalgebra::Vector2::new(p.left[0], p.left[1]))
                        .collect(),
                ));
            }
            _ => {
                failed += 1;
                eprintln!(
                    "failed: {}: {}",
                    r.landmarks.display(),
                    r.error.as_deref().unwrap_or("no 3D points")
                );
            }
        }
    }
    let t = aspect_test(&s3, &s2)?;
    write!(out, "{t}")?;
    Ok(if failed == 0 {
        Outcome::Done
    } else {
        Outcome::Partial
    })
}
