//! Contact sheets: images laid out in a labelled grid, for looking at results.
//!
//! The pipeline demo shows, frame by frame, the input, the fitted landmarks and the
//! puppet side by side; the thesis's emotion-conveyance figures (section 12.3) show each
//! expression's tracked input and the puppet from two views. Both are a [`Montage`]: cells
//! of equal size in rows and columns, each image scaled to fit its cell (aspect kept,
//! bilinear), with an optional caption under it and an optional title over the sheet.
//!
//! Captions use a built-in 5x7 pixel font (ASCII letters, digits and common
//! punctuation; lower case is drawn as upper case), so sheets are byte-identical on every
//! machine and need no font files.

use image::{Rgb, RgbImage};

/// Errors of building a contact sheet.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MontageError {
    #[error("a contact sheet needs at least one image")]
    Empty,
    #[error("cell size {0}x{1} is too small")]
    CellTooSmall(u32, u32),
    #[error("columns must be at least 1")]
    NoColumns,
    #[error("the sheet would be {0}x{1} pixels, larger than the 16384x16384 limit")]
    TooLarge(u64, u64),
}

/// Layout of a contact sheet.
#[derive(Debug, Clone, PartialEq)]
pub struct MontageLayout {
    /// Number of columns.
    pub columns: u32,
    /// Size of each cell's picture area, in pixels.
    pub cell_width: u32,
    /// Height of each cell's picture area, in pixels.
    pub cell_height: u32,
    /// Gap between cells and around the sheet, in pixels.
    pub gap: u32,
    /// Text scale (1 = 5x7 pixel glyphs).
    pub text_scale: u32,
    /// Background colour.
    pub background: [u8; 3],
    /// Text colour.
    pub text: [u8; 3],
}

impl Default for MontageLayout {
    fn default() -> Self {
        MontageLayout {
            columns: 3,
            cell_width: 320,
            cell_height: 240,
            gap: 6,
            text_scale: 2,
            background: [24, 24, 28],
            text: [235, 235, 235],
        }
    }
}

/// One cell of a sheet: an image and its caption.
#[derive(Debug, Clone)]
pub struct MontageCell {
    /// The picture (scaled to fit the cell).
    pub image: RgbImage,
    /// Text under the picture (may be empty).
    pub caption: String,
}

/// A contact sheet being assembled.
#[derive(Debug, Clone, Default)]
pub struct Montage {
    /// Title over the sheet (may be empty).
    pub title: String,
    /// Cells, filled row by row.
    pub cells: Vec<MontageCell>,
}

const GLYPH_W: u32 = 5;
const GLYPH_H: u32 = 7;

impl Montage {
    /// A sheet with a title and no cells.
    pub fn new(title: impl Into<String>) -> Self {
        Montage {
            title: title.into(),
            cells: Vec::new(),
        }
    }

    /// Adds a cell.
    pub fn push(&mut self, image: RgbImage, caption: impl Into<String>) {
        self.cells.push(MontageCell {
            image,
            caption: caption.into(),
        });
    }

    /// Renders the sheet.
    pub fn render(&self, layout: &MontageLayout) -> Result<RgbImage, MontageError> {
        if self.cells.is_empty() {
            return Err(MontageError::Empty);
        }
        if layout.columns == 0 {
            return Err(MontageError::NoColumns);
        }
        if layout.cell_width < 8 || layout.cell_height < 8 {
            return Err(MontageError::CellTooSmall(
                layout.cell_width,
                layout.cell_height,
            ));
        }
        let scale = layout.text_scale.max(1);
        let line_h = (GLYPH_H + 3) * scale;
        let has_captions = self.cells.iter().any(|c| !c.caption.is_empty());
        let caption_h = if has_captions { line_h } else { 0 };
        let title_h = if self.title.is_empty() {
            0
        } else {
            line_h + layout.gap
        };
        let columns = layout.columns.min(self.cells.len() as u32);
        let rows = (self.cells.len() as u32).div_ceil(columns);
        let width =
            u64::from(columns) * u64::from(layout.cell_width + layout.gap) + u64::from(layout.gap);
        let height = u64::from(rows) * u64::from(layout.cell_height + caption_h + layout.gap)
            + u64::from(layout.gap + title_h);
        if width > 16384 || height > 16384 {
            return Err(MontageError::TooLarge(width, height));
        }
        let mut sheet = RgbImage::from_pixel(width as u32, height as u32, Rgb(layout.background));
        if !self.title.is_empty() {
            draw_text(
                &mut sheet,
                &self.title,
                layout.gap as i64,
                layout.gap as i64,
                scale,
                layout.text,
            );
        }
        for (i, cell) in self.cells.iter().enumerate() {
            let (col, row) = (i as u32 % columns, i as u32 / columns);
            let x0 = layout.gap + col * (layout.cell_width + layout.gap);
            let y0 = layout.gap + title_h + row * (layout.cell_height + caption_h + layout.gap);
            let fitted = fit_into(&cell.image, layout.cell_width, layout.cell_height);
            let ox = x0 + (layout.cell_width - fitted.width()) / 2;
            let oy = y0 + (layout.cell_height - fitted.height()) / 2;
            image::imageops::overlay(&mut sheet, &fitted, i64::from(ox), i64::from(oy));
            if !cell.caption.is_empty() {
                let text_w = text_width(&cell.caption, scale);
                let tx = i64::from(x0) + (i64::from(layout.cell_width) - text_w as i64) / 2;
                let ty = i64::from(y0 + layout.cell_height + scale);
                draw_text(
                    &mut sheet,
                    &cell.caption,
                    tx.max(i64::from(x0)),
                    ty,
                    scale,
                    layout.text,
                );
            }
        }
        Ok(sheet)
    }
}

/// The image scaled (aspect kept, bilinear) to fit into `w` x `h`.
fn fit_into(img: &RgbImage, w: u32, h: u32) -> RgbImage {
    if img.width() == 0 || img.height() == 0 {
        return RgbImage::new(1, 1);
    }
    let s = (f64::from(w) / f64::from(img.width())).min(f64::from(h) / f64::from(img.height()));
    let nw = ((f64::from(img.width()) * s).round() as u32).clamp(1, w);
    let nh = ((f64::from(img.height()) * s).round() as u32).clamp(1, h);
    if nw == img.width() && nh == img.height() {
        return img.clone();
    }
    image::imageops::resize(img, nw, nh, image::imageops::FilterType::Triangle)
}

/// Width in pixels of a line of text at a scale.
pub fn text_width(text: &str, scale: u32) -> u32 {
    text.chars().count() as u32 * (GLYPH_W + 1) * scale.max(1)
}

/// Draws a line of text with the built-in 5x7 font, top-left corner at (x, y).
///
/// Pixels outside the image are skipped; characters the font lacks are drawn as `?`.
pub fn draw_text(img: &mut RgbImage, text: &str, x: i64, y: i64, scale: u32, colour: [u8; 3]) {
    let scale = i64::from(scale.max(1));
    for (k, ch) in text.chars().enumerate() {
        let rows = glyph(ch);
        let gx = x + k as i64 * i64::from(GLYPH_W + 1) * scale;
        for (r, bits) in rows.iter().enumerate() {
            for c in 0..GLYPH_W as i64 {
                if bits & (1 << (GLYPH_W as i64 - 1 - c)) == 0 {
                    continue;
                }
                for dy in 0..scale {
                    for dx in 0..scale {
                        let px = gx + c * scale + dx;
                        let py = y + r as i64 * scale + dy;
                        if px >= 0
                            && py >= 0
                            && px < i64::from(img.width())
                            && py < i64::from(img.height())
                        {
                            img.put_pixel(px as u32, py as u32, Rgb(colour));
                        }
                    }
                }
            }
        }
    }
}

/// The 5x7 bitmap of a character: seven rows, the five low bits of each, left bit first.
fn glyph(ch: char) -> [u8; 7] {
    match ch.to_ascii_uppercase() {
        ' ' => [0, 0, 0, 0, 0, 0, 0],
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        '.' => [0, 0, 0, 0, 0, 0x0C, 0x0C],
        ',' => [0, 0, 0, 0, 0x0C, 0x04, 0x08],
        ':' => [0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0],
        '-' => [0, 0, 0, 0x1F, 0, 0, 0],
        '_' => [0, 0, 0, 0, 0, 0, 0x1F],
        '+' => [0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0],
        '/' => [0x01, 0x01, 0x02, 0x04, 0x08, 0x10, 0x10],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        '=' => [0, 0, 0x1F, 0, 0x1F, 0, 0],
        '>' => [0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08],
        '<' => [0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02],
        '|' => [0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        '!' => [0x04, 0x04, 0x04, 0x04, 0x04, 0, 0x04],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        '#' => [0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A],
        '\'' => [0x04, 0x04, 0x08, 0, 0, 0, 0],
        _ => [0x0E, 0x11, 0x01, 0x02, 0x04, 0, 0x04],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_sizes_and_placement() {
        let mut m = Montage::new("");
        for v in [10u8, 20, 30, 40] {
            m.push(RgbImage::from_pixel(64, 48, Rgb([v, v, v])), "");
        }
        let layout = MontageLayout {
            columns: 3,
            cell_width: 64,
            cell_height: 48,
            gap: 2,
            ..Default::default()
        };
        let sheet = m.render(&layout).unwrap();
        assert_eq!((sheet.width(), sheet.height()), (3 * 66 + 2, 2 * 50 + 2));
        // Cell 1 (second column, first row) is copied unscaled.
        assert_eq!(sheet.get_pixel(2 + 66 + 10, 2 + 10).0, [20, 20, 20]);
        // Cell 3 starts the second row.
        assert_eq!(sheet.get_pixel(2 + 5, 2 + 50 + 5).0, [40, 40, 40]);
        // The empty sixth cell is background.
        assert_eq!(
            sheet.get_pixel(2 + 2 * 66 + 5, 2 + 50 + 5).0,
            layout.background
        );
    }

    #[test]
    fn images_are_scaled_to_fit_keeping_aspect() {
        let mut m = Montage::new("title");
        m.push(RgbImage::from_pixel(200, 100, Rgb([200, 0, 0])), "wide");
        let layout = MontageLayout {
            columns: 1,
            cell_width: 100,
            cell_height: 100,
            gap: 0,
            text_scale: 1,
            ..Default::default()
        };
        let sheet = m.render(&layout).unwrap();
        // Title line: (7 + 3) * scale 1, plus a gap of 0.
        let title_h = 10;
        // The 200x100 image becomes 100x50, centred vertically: rows 25..75 of the cell.
        assert_eq!(sheet.get_pixel(50, title_h + 50).0, [200, 0, 0]);
        assert_eq!(sheet.get_pixel(50, title_h + 10).0, layout.background);
    }

    #[test]
    fn text_is_drawn_and_clipped() {
        let mut img = RgbImage::new(40, 10);
        draw_text(&mut img, "HI", 0, 0, 1, [255, 255, 255]);
        // 'H' has its left column set on every row.
        assert!((0..7).all(|y| img.get_pixel(0, y).0 == [255, 255, 255]));
        assert_eq!(img.get_pixel(2, 0).0, [0, 0, 0]);
        draw_text(
            &mut img,
            "clipped text far outside",
            -1000,
            500,
            3,
            [1, 2, 3],
        );
        assert_eq!(text_width("abc", 2), 36);
    }

    #[test]
    fn errors() {
        assert_eq!(
            Montage::new("x").render(&MontageLayout::default()),
            Err(MontageError::Empty)
        );
        let mut m = Montage::new("");
        m.push(RgbImage::new(4, 4), "");
        let bad = MontageLayout {
            columns: 0,
            ..Default::default()
        };
        assert_eq!(m.render(&bad), Err(MontageError::NoColumns));
    }
}
