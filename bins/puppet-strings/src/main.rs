//! `puppet-strings`: attach a puppet mesh's strings by clicking on it (thesis chapter 11).
//!
//! ```text
//! puppet-strings --mesh head.obj [--scheme facecap-sparse] [--strings head.strings] [-o out.strings]
//!                [--preview FRAMES...]
//! puppet-strings --mesh head.obj --scheme imm-73 --carry head.strings --template model.amf \
//!                -o head-imm.strings [--no-window]
//! ```
//!
//! Opens a window (X11; under Xvfb on a headless machine) with the mesh and the scheme's
//! landmarks; see the `puppet_strings` library for the mouse and keys. `--strings` starts
//! from an existing file (and is where Save writes unless `-o` says otherwise).
//! `--carry` ties the landmarks another scheme's strings share by name, `--template`
//! places the rest where a frontal picture of the scheme's points (a model's mean shape)
//! puts them; `--no-window` saves that and exits.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Parser;
use eframe::egui;
use facecap_core::scheme::Scheme;
use facecap_mesh::TriMesh;
use facecap_puppet::Strings;
use facecap_puppet::editor::StringEditor;

/// Attach a puppet mesh's strings to a landmark scheme by clicking on the mesh.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// The puppet mesh (.obj).
    #[arg(long)]
    mesh: PathBuf,
    /// Landmark scheme (built-in name or .toml) [default: the one --strings names, else
    /// facecap-sparse].
    #[arg(long)]
    scheme: Option<String>,
    /// A strings file to start from (when it exists) and to save to.
    #[arg(long)]
    strings: Option<PathBuf>,
    /// Where Save writes [default: --strings, else the mesh's name with .strings].
    #[arg(short, long)]
    out: Option<PathBuf>,
    /// Strings of another scheme for the same mesh: each landmark of --scheme with the
    /// same name (eye and mouth corners, brow ends...) gets the same vertex.
    #[arg(long, value_name = "STRINGS")]
    carry: Option<PathBuf>,
    /// A frontal picture of the scheme's points (an .amf model's mean shape, or a shape
    /// file: .asf, .asf3d, .pts): the landmarks without a string are placed where it puts
    /// them, aligned on those that have one (at least three).
    #[arg(long, value_name = "AMF|SHAPE")]
    template: Option<PathBuf>,
    /// Save the strings --carry and --template make (all landmarks must have one) and
    /// exit without a window.
    #[arg(long, requires = "template")]
    no_window: bool,
    /// Control shapes (.asf3d) to preview on the puppet with the current strings (the
    /// first is the neutral).
    #[arg(long, num_args = 1..)]
    preview: Vec<PathBuf>,
    /// Synthetic expressions to preview on the puppet with the current strings (comma
    /// separated: anger, disgust, fear, happiness, sadness, surprise; face-synth's
    /// procedural head at the scheme's landmarks, posed from its neutral).
    #[arg(long, value_delimiter = ',', conflicts_with = "preview")]
    preview_expression: Vec<String>,
    /// Image size the preview shapes' relative coordinates refer to, WxH.
    #[arg(long, default_value = "640x480")]
    image_size: String,
    /// Window size, WxH.
    #[arg(long, default_value = "1200x800")]
    size: String,
    /// What draws the window: wgpu on a GPU, OpenGL (Mesa's llvmpipe) without one
    /// (auto), or as chosen.
    #[arg(long, default_value = "auto", value_name = "auto|wgpu|gl")]
    renderer: facecap_render::WindowRenderer,
    /// Benchmark: redraw this many frames as fast as possible (the mesh turning), print
    /// the time a frame took and close (BENCHMARKS.md).
    #[arg(long, value_name = "N", hide = true)]
    bench_frames: Option<u32>,
}

fn main() -> std::process::ExitCode {
    facecap_cli::main("puppet-strings", || run(Cli::parse()))
}

fn run(cli: Cli) -> Result<()> {
    let (iw, ih) = facecap_cli::parse_size(&cli.image_size, "--image-size")?;
    let (ww, wh) = facecap_cli::parse_size(&cli.size, "--size")?;
    let mut mesh = TriMesh::load_obj(&cli.mesh).context("--mesh")?;
    // The ICT head's see-through eye shells hide its eyes (as puppet-render draws it).
    facecap_puppet::arkit::hide_ict_shells(&mut mesh);
    let existing = match &cli.strings {
        Some(p) if p.exists() => Some(Strings::read(p).context("--strings")?),
        _ => None,
    };
    let scheme_name = cli
        .scheme
        .clone()
        .or_else(|| existing.as_ref().map(|s| s.scheme.clone()))
        .unwrap_or_else(|| "facecap-sparse".to_string());
    let scheme = Scheme::builtin_or_file(&scheme_name)
        .with_context(|| format!("the scheme '{scheme_name}'"))?;
    let mut editor = match &existing {
        Some(s) => StringEditor::with_strings(mesh, scheme, s).with_context(|| {
            format!(
                "{} does not fit {}",
                cli.strings
                    .as_ref()
                    .map_or(String::new(), |p| p.display().to_string()),
                cli.mesh.display()
            )
        })?,
        None => StringEditor::new(mesh, scheme),
    };
    editor.skip_eyes_and_teeth();
    if let Some(p) = &cli.carry {
        let other = Strings::read(p).context("--carry")?;
        let other_scheme = Scheme::builtin_or_file(&other.scheme)
            .with_context(|| format!("--carry {}: the scheme '{}'", p.display(), other.scheme))?;
        let n = editor
            .tie_by_name(&other, &other_scheme)
            .with_context(|| format!("--carry {}", p.display()))?;
        eprintln!(
            "puppet-strings: {n} landmarks carried over by name from {} ({})",
            p.display(),
            other.scheme
        );
    }
    if let Some(p) = &cli.template {
        let template = read_template(p, (iw, ih))?;
        let n = editor
            .place_from_template(&template)
            .with_context(|| format!("--template {}", p.display()))?;
        eprintln!(
            "puppet-strings: {n} landmarks placed from {}; {} of {} have a string",
            p.display(),
            editor.done(),
            editor.scheme().points()
        );
    }
    let out = cli
        .out
        .clone()
        .or_else(|| cli.strings.clone())
        .unwrap_or_else(|| cli.mesh.with_extension("strings"));
    let mut preview = Vec::new();
    for p in &cli.preview {
        let shape = facecap_core::formats::read_shape(p)
            .with_context(|| format!("--preview {}", p.display()))?;
        let name = p.file_stem().map_or_else(
            || p.display().to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        preview.push((name, shape, (iw as f64, ih as f64)));
    }
    if preview.len() == 1 {
        bail!("--preview needs at least two frames: the first is the neutral");
    }
    if !cli.preview_expression.is_empty() {
        let exprs = cli
            .preview_expression
            .iter()
            .map(|n| {
                facecap_synth::expression::Expression::from_name(n).with_context(|| {
                    format!(
                        "--preview-expression: unknown expression '{n}' (anger, disgust, fear, happiness, neutral, sadness, surprise)"
                    )
                })
            })
            .collect::<Result<Vec<_>>>()?;
        preview = puppet_strings::synthetic_frames(editor.scheme(), &exprs)?;
    }
    let mesh_name = cli
        .mesh
        .file_name()
        .map(|n| n.to_string_lossy().into_owned());
    if cli.no_window {
        editor
            .save(&out, mesh_name.as_deref())
            .with_context(|| format!("cannot save {}", out.display()))?;
        eprintln!("puppet-strings: wrote {}", out.display());
        return Ok(());
    }
    facecap_gui::check_display("puppet-strings")?;
    let spec = facecap_gui::Spec {
        name: "puppet-strings",
        title: format!("puppet-strings: {}", cli.mesh.display()),
        size: (ww, wh),
        renderer: cli.renderer,
        bench_frames: cli.bench_frames,
    };
    facecap_gui::run(spec, || {
        Ok(Window(puppet_strings::App::new(
            editor.clone(),
            out.clone(),
            mesh_name.clone(),
            preview.clone(),
        )))
    })
}

/// The template's points in pixels (image coordinates, y down): an `.amf` model's mean
/// shape, or a shape file (relative coordinates taken as a `size` picture's).
fn read_template(path: &std::path::Path, size: (u32, u32)) -> Result<Vec<nalgebra::Vector2<f64>>> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("amf"))
    {
        let model = facecap_aam::AamModel::load(path).context("--template")?;
        return Ok(model.shape.mean_xy());
    }
    let shape = facecap_core::formats::read_shape(path)
        .with_context(|| format!("--template {}", path.display()))?;
    let shape = shape
        .to_pixels(size.0, size.1)
        .with_context(|| format!("--template {}", path.display()))?;
    Ok(shape
        .points
        .iter()
        .map(|p| nalgebra::Vector2::new(p.x, p.y))
        .collect())
}

struct Window(puppet_strings::App);

impl facecap_gui::Window for Window {
    fn show(&mut self, ui: &mut egui::Ui) {
        self.0.show(ui);
    }
    fn set_cleared_background(&mut self, on: bool) {
        self.0.cleared_background = on;
    }
    fn bench_step(&mut self) {
        // The mesh turns a degree a frame: every frame is rendered anew, as while
        // orbiting.
        self.0.orbit(1.0, 0.0);
    }
}
