//! `face-synth`: argument parsing and wiring; the generator is `facecap_synth::database`.

mod args;

use std::collections::BTreeMap;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Parser;
use facecap_synth::clutter::{ClutterConfig, generate_clutter, generate_empty};
use facecap_synth::database::{BackgroundChoice, DatabaseConfig, HeadChoice, generate};
use facecap_synth::expression::Expression;
use facecap_synth::head::Subject;
use facecap_synth::procedural::ProceduralHead;
use facecap_synth::rig::RigKind;

use args::{Args, BackgroundArg, HeadArg, RigArg};

fn config(a: &Args) -> Result<DatabaseConfig> {
    let mut expressions = Vec::new();
    for e in &a.expressions {
        let e = e.trim();
        if e == "all" {
            expressions.extend(Expression::ALL);
        } else {
            match Expression::from_name(e) {
                Some(x) => expressions.push(x),
                None => bail!(
                    "unknown expression '{e}' (expected neutral, happiness, sadness, fear, anger, surprise, disgust or all)"
                ),
            }
        }
    }
    if !(a.pose_spread.is_finite() && (0.0..=5.0).contains(&a.pose_spread)) {
        bail!("--pose-spread {} must be a number in 0..=5", a.pose_spread);
    }
    if !(a.strength.is_finite() && a.strength >= 0.0) {
        bail!("--strength {} must be a non-negative number", a.strength);
    }
    let head = match a.head {
        HeadArg::Procedural => HeadChoice::Procedural,
        HeadArg::Ict => {
            let dir = a
                .ict_dir
                .clone()
                .unwrap_or_else(|| facecap_core::shared::data_dir().join("ict-facekit"));
            let obj = dir.join("generic_neutral_mesh.obj");
            if !obj.is_file() {
                bail!(
                    "--head ict: {} not found; point --ict-dir at the ICT-FaceKit folder, or {} at the shared data folder that holds ict-facekit/",
                    obj.display(),
                    facecap_core::shared::SHARED_ENV
                );
            }
            HeadChoice::Ict { dir }
        }
    };
    Ok(DatabaseConfig {
        seed: a.seed,
        head,
        subjects: a.subjects,
        expressions,
        strength: a.strength,
        mixtures: a.mixtures,
        rig: match a.rig {
            RigArg::Rectified => RigKind::Rectified,
            RigArg::Unrectified => RigKind::Unrectified,
        },
        supersampling: a.supersampling,
        colour: a.colour,
        background: match a.background {
            BackgroundArg::Plain => BackgroundChoice::Plain,
            BackgroundArg::Textured => BackgroundChoice::Textured,
        },
        sequence_frames: a.sequence,
        chessboards: a.chessboards,
        corner_target: a.corner_target,
        board_supersampling: a.board_supersampling,
        no_faces: a.no_faces,
        scheme: a.scheme.clone(),
        pose_spread: a.pose_spread,
    })
}

fn run(a: Args) -> Result<()> {
    if let Some(n) = a.threads {
        rayon_threads(n)?;
    }
    let cfg = config(&a)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    if let Some(path) = &a.export_obj {
        let head = ProceduralHead::new(Subject::generate(a.seed, 0).shape);
        let mesh = head.to_trimesh(&BTreeMap::new())?;
        mesh.write_obj(path)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let bar = facecap_cli::progress(0, a.quiet);
    let progress = |stage: &str, done: usize, total: usize| {
        bar.set_message(stage.to_string());
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let clutter_only = !a.clutter_sizes.is_empty() && a.subjects == 0;
    if !clutter_only {
        let m = generate(&cfg, &a.out, &progress)?;
        if !a.quiet {
            bar.suspend(|| {
                eprintln!(
                    "face-synth: {} face pairs, {} sequence frames, {} chessboard scenes, {} files in {}",
                    m.faces.len(),
                    m.sequence.len(),
                    m.chessboards.len(),
                    m.files.len() + 1,
                    a.out.display()
                )
            });
        }
    }
    if !a.clutter_sizes.is_empty() {
        let (first, count) = a
            .clutter_subjects
            .split_once(':')
            .and_then(|(f, c)| {
                Some((
                    f.trim().parse::<usize>().ok()?,
                    c.trim().parse::<usize>().ok()?,
                ))
            })
            .with_context(|| {
                format!(
                    "--clutter-subjects '{}': expected FIRST:COUNT, e.g. 10:8",
                    a.clutter_subjects
                )
            })?;
        let cc = ClutterConfig {
            seed: a.seed,
            head: cfg.head.clone(),
            first_subject: first,
            subjects: count,
            face_widths: a.clutter_sizes.clone(),
            frames: a.clutter_frames,
            backgrounds: a.backgrounds.clone(),
            colour: a.colour,
            supersampling: a.supersampling,
            scheme: a.scheme.clone(),
        };
        let dir = a.out.join("clutter");
        let m = generate_clutter(&cc, &dir, &progress)?;
        if !a.quiet {
            bar.suspend(|| {
                eprintln!(
                    "face-synth: {} clutter frames in {}",
                    m.frames.len(),
                    dir.display()
                )
            });
        }
        if a.clutter_empty > 0 {
            let dir = a.out.join("clutter-empty");
            let files = generate_empty(&cc, a.clutter_empty, &dir)?;
            if !a.quiet {
                bar.suspend(|| {
                    eprintln!(
                        "face-synth: {} frames without a face in {}",
                        files.len(),
                        dir.display()
                    )
                });
            }
        }
    }
    bar.finish_and_clear();
    Ok(())
}

fn rayon_threads(n: usize) -> Result<()> {
    if n == 0 {
        bail!("--threads must be at least 1");
    }
    facecap_synth::set_threads(n).with_context(|| format!("{n} threads"))
}

fn main() -> ExitCode {
    facecap_cli::main("face-synth", || run(Args::parse()))
}
