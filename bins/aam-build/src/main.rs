//! `aam-build`: argument parsing and wiring; the algorithms are in `facecap-aam`.
//!
//! ```text
//! aam-build [OPTIONS] <TRAINING>... -o model.amf
//! aam-build describe model.amf
//! aam-build eval [OPTIONS] <TRAINING>... --out DIR [--groups-before _ | --leave-one-out]
//! ```

mod args;

use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;
use facecap_aam::eval::{EvalOptions, Folds, Start, evaluate};
use facecap_aam::settings::{BuildSettings, PredictionMethod, TextureChannels, TextureRegion};
use facecap_aam::texture::TextureNormalisation;
use facecap_aam::training::expand_inputs;
use facecap_aam::{AamModel, FitSettings, TrainingSet};
use facecap_cli::{Stdout, progress as bar};
use facecap_core::fsutil::write_atomic;
use facecap_core::scheme::Scheme;

use args::{
    BuildCli, BuildOpts, Channels, DescribeCli, EvalCli, Normalisation, Prediction, Region,
};

fn main() -> ExitCode {
    facecap_cli::main("aam-build", run)
}

fn run() -> Result<()> {
    // Arguments as the system gives them (a file name need not be UTF-8: clap says so
    // in one line where an argument must be text).
    let argv: Vec<std::ffi::OsString> = std::env::args_os().collect();
    let sub = |name: &str| std::iter::once(name.into()).chain(argv[2..].iter().cloned());
    match argv.get(1).and_then(|a| a.to_str()) {
        Some("describe") => describe(&DescribeCli::parse_from(sub("aam-build describe"))),
        Some("eval") => eval(&EvalCli::parse_from(sub("aam-build eval"))),
        _ => build(&BuildCli::parse()),
    }
}

/// `From` a command-line choice to the library's setting: the variant of the same name.
macro_rules! same_variants {
    ($from:ident => $to:ident { $($name:ident),+ }) => {
        impl From<$from> for $to {
            fn from(v: $from) -> $to {
                match v {
                    $($from::$name => $to::$name,)+
                }
            }
        }
    };
}

same_variants!(Prediction => PredictionMethod { Jacobian, Regression });
same_variants!(Region => TextureRegion { Shape, ConvexHull });
same_variants!(Normalisation => TextureNormalisation { Standardise, AlignToMean });
same_variants!(Channels => TextureChannels { Grey, Rgb, Edge });

/// Sets `field` to the value given on the command line, if one was.
fn set<T>(field: &mut T, value: Option<T>) {
    if let Some(v) = value {
        *field = v;
    }
}

fn settings(o: &BuildOpts) -> Result<BuildSettings> {
    let mut s = match &o.config {
        Some(p) => BuildSettings::from_file(p)?,
        None => BuildSettings::default(),
    };
    set(&mut s.levels, o.levels);
    set(&mut s.reference_width, o.reference_width);
    set(&mut s.shape_variance, o.shape_variance);
    set(&mut s.texture_variance, o.texture_variance);
    set(&mut s.combined_variance, o.combined_variance);
    set(&mut s.prediction, o.prediction.map(Into::into));
    set(&mut s.region, o.region.map(Into::into));
    set(&mut s.normalisation, o.normalisation.map(Into::into));
    set(&mut s.channels, o.channels.map(Into::into));
    set(&mut s.triangulation, o.triangulation.clone().map(Some));
    set(&mut s.scheme, o.scheme.clone().map(Some));
    set(&mut s.max_experiment_images, o.max_experiment_images);
    if o.mirror {
        s.mirror = facecap_aam::settings::Mirror::Always;
    }
    if o.no_mirror {
        s.mirror = facecap_aam::settings::Mirror::Never;
    }
    set(&mut s.face_width, o.face_width);
    set(&mut s.loss_folds, o.loss_folds);
    set(&mut s.person_separator, o.person_separator.clone());
    if o.no_detector_calibration {
        s.detector_calibration = false;
    }
    s.validate()?;
    Ok(s)
}

fn load_set(
    inputs: &[String],
    s: &BuildSettings,
    quiet: bool,
) -> Result<(TrainingSet, Option<Scheme>)> {
    let scheme = s
        .scheme
        .as_deref()
        .map(Scheme::builtin_or_file)
        .transpose()?;
    let files = expand_inputs(inputs)?;
    if files.len() < 2 && inputs.len() > files.len() {
        anyhow::bail!(
            "the {} inputs name {} distinct training file(s) (a file given more than once counts once); a model needs at least 2",
            inputs.len(),
            files.len()
        );
    }
    let b = bar(files.len() as u64, quiet);
    b.set_message("loading training images");
    let set = TrainingSet::load_for(&files, s, scheme.as_ref(), &mut |done, _| {
        b.set_position(done as u64)
    })?;
    b.finish_and_clear();
    Ok((set, scheme))
}

fn build(cli: &BuildCli) -> Result<()> {
    let s = settings(&cli.build)?;
    if cli.print_config {
        Stdout::lock().print(&s.to_toml())?;
        return Ok(());
    }
    let out = cli.output.clone().context("-o model.amf is required")?;
    let (set, _) = load_set(&cli.training, &s, cli.quiet)?;
    let b = bar(s.levels as u64, cli.quiet);
    let t0 = std::time::Instant::now();
    let model = AamModel::build(&set, &s, &mut |msg, done, _| {
        b.set_position(done as u64);
        b.set_message(msg.to_string());
    })?;
    b.finish_and_clear();
    model.save(&out)?;
    if !cli.quiet {
        eprintln!(
            "aam-build: {} images -> {} in {:.1} s ({} shape modes; level 0: {} samples, {} combined modes)",
            set.len(),
            out.display(),
            t0.elapsed().as_secs_f64(),
            model.shape.n_modes(),
            model.levels[0].n_samples(),
            model.levels[0].n_c()
        );
    }
    Ok(())
}

fn describe(cli: &DescribeCli) -> Result<()> {
    let m = AamModel::load(&cli.model)?;
    Stdout::lock().line(&format!("{}: {}", cli.model.display(), m.describe()))?;
    Ok(())
}

fn eval(cli: &EvalCli) -> Result<()> {
    let s = settings(&cli.build)?;
    let (set, scheme) = load_set(&cli.training, &s, cli.quiet)?;
    let mut starts = Vec::new();
    if !cli.no_perturbed {
        starts.extend(Start::aam_api_set());
    }
    if cli.auto {
        starts.push(Start::Automatic);
    }
    if cli.loss_test {
        starts.extend(Start::wrong_set());
    }
    let folds = match &cli.groups_before {
        Some(sep) => Folds::GroupsBefore(sep.clone()),
        None => Folds::LeaveOneOut,
    };
    let options = EvalOptions {
        folds,
        starts,
        build: s,
        fit: FitSettings {
            max_iterations: cli.max_iterations,
            tolerance: cli.tolerance,
            robust: cli.robust,
            fitter: cli.fitter,
            shape_prior: cli.shape_prior,
            ..FitSettings::default()
        },
        auto: Default::default(),
        scheme,
        loss_test: cli.loss_test,
        track: Default::default(),
    };
    let b = bar(1, cli.quiet);
    let report = evaluate(&set, &options, &mut |msg, done, total| {
        b.set_length(total as u64);
        b.set_position(done as u64);
        b.set_message(msg.to_string());
    })?;
    b.finish_and_clear();
    std::fs::create_dir_all(&cli.out).with_context(|| format!("{}", cli.out.display()))?;
    let table = report.table(&cli.title);
    let w = |name: &str, text: &str| -> Result<()> {
        let p = cli.out.join(name);
        write_atomic(&p, text.as_bytes()).with_context(|| format!("{}", p.display()))
    };
    w("table.md", &table)?;
    let loss = report.loss_table();
    if !loss.is_empty() {
        w("loss.md", &loss)?;
    }
    w("fits.csv", &report.csv())?;
    w("ced.svg", &report.ced_svg(false))?;
    if options.scheme.is_some() {
        w("ced-normalised.svg", &report.ced_svg(true))?;
    }
    let mut out = Stdout::lock();
    out.print(&table)?;
    if !loss.is_empty() {
        out.print(&format!("\nloss test:\n{loss}"))?;
    }
    Ok(())
}
