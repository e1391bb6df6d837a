//! `contact-sheet`: lay images out in a labelled grid.
//!
//! ```text
//! contact-sheet --out sheet.png --columns 3 --captions input,fitted,puppet a.png b.png c.png ...
//! ```
//!
//! Images fill the grid row by row. A cell's caption is its column's caption (from
//! `--captions`, comma-separated) followed by the image's file stem when
//! `--name-captions` is given.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Parser;
use facecap_core::montage::{Montage, MontageLayout};

/// Lay images out in a labelled grid and write it as one PNG.
#[derive(Debug, Parser)]
#[command(name = "contact-sheet", version, about)]
struct Args {
    /// The PNG to write.
    #[arg(long, short)]
    out: PathBuf,
    /// Number of columns.
    #[arg(long, default_value_t = 3)]
    columns: u32,
    /// Size of each cell's picture, WxH.
    #[arg(long, default_value = "320x240")]
    cell: String,
    /// Title over the sheet.
    #[arg(long, default_value = "")]
    title: String,
    /// Column captions, comma-separated.
    #[arg(long, value_delimiter = ',')]
    captions: Vec<String>,
    /// Append each image's file stem to its caption.
    #[arg(long)]
    name_captions: bool,
    /// The images, row by row.
    #[arg(required = true)]
    images: Vec<PathBuf>,
}

fn run(args: Args) -> Result<()> {
    if args.columns == 0 {
        bail!("--columns must be at least 1");
    }
    let (cell_width, cell_height) = facecap_cli::parse_size(&args.cell, "--cell")?;
    let mut sheet = Montage::new(args.title.clone());
    for (i, path) in args.images.iter().enumerate() {
        let img = facecap_core::imageops::load_rgb(path)?;
        let col = i % args.columns as usize;
        let mut caption = args.captions.get(col).cloned().unwrap_or_default();
        if args.name_captions {
            let stem = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            if !caption.is_empty() {
                caption.push(' ');
            }
            caption.push_str(&stem);
        }
        sheet.push(img, caption);
    }
    let layout = MontageLayout {
        columns: args.columns,
        cell_width,
        cell_height,
        ..Default::default()
    };
    let img = sheet.render(&layout)?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .context("cannot encode the sheet as PNG")?;
    facecap_core::fsutil::write_atomic(&args.out, &bytes)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    Ok(())
}

fn main() -> std::process::ExitCode {
    facecap_cli::main("contact-sheet", || run(Args::parse()))
}
