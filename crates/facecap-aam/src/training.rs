//! Training sets: shape files with their host images.
//!
//! `aam-build` takes folders, files or glob patterns of `.asf`/`.asf3d` (and `.pts`)
//! files ([`expand_inputs`]); every shape names its host image (or has one beside it
//! with the same stem, see [`facecap_core::formats::host_image_path`]). [`TrainingSet::load`]
//! reads them all, converts the shapes to pixels of their own image, and checks what a
//! model needs: the same number of points everywhere (and the scheme's, when one is
//! given), finite coordinates, readable images, and shapes that lie on their images.

use std::path::{Path, PathBuf};

use crate::pyramid::{ImagePyramid, TextureChannels};
use facecap_core::formats::{host_image_path, read_shape};
use facecap_core::frame_image::{Channels, FrameImage};
use facecap_core::scheme::Scheme;
use facecap_core::shape::{Coordinates, Shape3};

use facecap_capture::inputs::{FileKind, Origin, expand_one};

use crate::error::{AamError, Result};

/// Drops `.asf` and `.pts` files that have an `.asf3d` beside them with the same stem
/// (face-synth and stereo-annotate write both; the 3D one is the training shape).
fn prefer_asf3d(files: &mut Vec<PathBuf>) {
    let has3d: std::collections::HashSet<PathBuf> = files
        .iter()
        .filter(|f| {
            f.extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("asf3d"))
        })
        .map(|f| f.with_extension(""))
        .collect();
    files.retain(|f| {
        f.extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("asf3d"))
            || !has3d.contains(&f.with_extension(""))
    });
}

/// Expands folders (their shape files; where a folder holds `X.asf3d` and `X.asf`, only
/// the `.asf3d`), files and globs ([`facecap_capture::inputs`]) into a sorted,
/// de-duplicated list of shape files.
pub fn expand_inputs(inputs: &[String]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for input in inputs {
        let (mut files, origin) = expand_one(input, &FileKind::SHAPES)?;
        if origin == Origin::Folder {
            prefer_asf3d(&mut files);
        }
        out.extend(files);
    }
    out.sort();
    out.dedup();
    Ok(out)
}

/// One annotated training image.
#[derive(Debug, Clone)]
pub struct TrainingExample {
    /// The shape file.
    pub shape_path: PathBuf,
    /// The host image file.
    pub image_path: PathBuf,
    /// The shape in pixels of its image (z as in the file).
    pub shape: Shape3,
    /// The image pyramid in the model's channels (level 0 is the image).
    pub pyramid: ImagePyramid,
    /// A mirrored copy (see [`TrainingExample::mirrored_copy`]): `shape` is in the
    /// mirrored image, `pyramid` is the original's, seen mirrored by
    /// [`TrainingExample::level`].
    pub mirrored: bool,
    /// Pixels of the pyramid per pixel of the image file: 1 unless the image was
    /// rescaled to the model's face size ([`crate::settings::BuildSettings::face_width`]).
    pub scale: f64,
    /// Where the pyramid's region starts in the image file (pixels; zero unless cropped).
    pub origin: nalgebra::Vector2<f64>,
}

impl TrainingExample {
    /// Pyramid level `l` as the example's shape sees it (mirrored for a mirrored copy).
    pub fn level(&self, l: usize) -> Option<crate::pyramid::LevelImage<'_>> {
        if self.mirrored {
            self.pyramid.mirrored_level(l)
        } else {
            self.pyramid.level(l)
        }
    }

    /// The example's image at level 0 (the frame its shape lives in) in grey or RGB: the
    /// pyramid's own level 0 for grey and RGB sets; for edge-feature sets the image file
    /// again, cut and scaled as the pyramid was.
    pub fn frame(&self) -> Result<FrameImage> {
        use crate::pyramid::LevelPixels;
        let level = self.pyramid.level(0).ok_or_else(|| {
            AamError::Training(format!("{}: empty pyramid", self.image_path.display()))
        })?;
        let img = match level.pixels() {
            LevelPixels::Grey(g) => FrameImage::Grey(g.clone()),
            LevelPixels::Rgb(c) => FrameImage::Rgb(c.clone()),
            LevelPixels::Edge(_) => {
                let file = FrameImage::load(&self.image_path, Channels::Grey)?;
                let (w, h) = self.pyramid.size();
                if self.scale == 1.0 && self.origin == nalgebra::Vector2::zeros() {
                    file
                } else {
                    let rect = [
                        self.origin.x,
                        self.origin.y,
                        w as f64 / self.scale,
                        h as f64 / self.scale,
                    ];
                    file.scaled_region(rect, self.scale).ok_or_else(|| {
                        AamError::Training(format!(
                            "{}: cannot cut the face region again",
                            self.image_path.display()
                        ))
                    })?
                }
            }
        };
        Ok(img)
    }

    /// The example mirrored left to right, sharing the image's pixels: point `i` of the
    /// copy is the mirror image of point `mirror[i]` (see
    /// [`facecap_core::shape::mirror_correspondence`]), `x' = width - 1 - x`, z kept.
    pub fn mirrored_copy(&self, mirror: &[usize]) -> Result<TrainingExample> {
        if mirror.len() != self.shape.len() || mirror.iter().any(|&j| j >= mirror.len()) {
            return Err(AamError::Training(format!(
                "{}: the mirror correspondence has {} entries for {} points",
                self.shape_path.display(),
                mirror.len(),
                self.shape.len()
            )));
        }
        let axis = self.size().0 as f64 - 1.0;
        let mut shape = self.shape.clone();
        shape.points = mirror
            .iter()
            .map(|&j| {
                let p = self.shape.points[j];
                nalgebra::Vector3::new(axis - p.x, p.y, p.z)
            })
            .collect();
        Ok(TrainingExample {
            shape_path: self.shape_path.clone(),
            image_path: self.image_path.clone(),
            shape,
            pyramid: self.pyramid.clone(),
            mirrored: !self.mirrored,
            scale: self.scale,
            origin: self.origin,
        })
    }

    /// Image width and height.
    pub fn size(&self) -> (usize, usize) {
        self.pyramid.size()
    }

    /// The file stem of the shape file (used for grouping and reports).
    pub fn stem(&self) -> String {
        self.shape_path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }
}

/// A loaded training set.
#[derive(Debug, Clone)]
pub struct TrainingSet {
    /// The examples, in file order.
    pub examples: Vec<TrainingExample>,
}

impl TrainingSet {
    /// Loads shapes and their images in `channels`, building `levels` pyramid levels per
    /// image.
    pub fn load(
        files: &[PathBuf],
        levels: usize,
        channels: TextureChannels,
        scheme: Option<&Scheme>,
    ) -> Result<Self> {
        Self::load_with(files, levels, channels, scheme, &mut |_, _| {})
    }

    /// [`TrainingSet::load`] with a progress callback `(done, total)` per file.
    pub fn load_with(
        files: &[PathBuf],
        levels: usize,
        channels: TextureChannels,
        scheme: Option<&Scheme>,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Self> {
        Self::load_inner(files, levels, channels, None, scheme, progress)
    }

    /// Loads a training set as `settings` want it: their levels, channels and face size
    /// ([`crate::settings::BuildSettings::face_width`]).
    pub fn load_for(
        files: &[PathBuf],
        settings: &crate::settings::BuildSettings,
        scheme: Option<&Scheme>,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Self> {
        Self::load_inner(
            files,
            settings.levels,
            settings.channels,
            (settings.face_width > 0.0).then_some(settings.face_width),
            scheme,
            progress,
        )
    }

    fn load_inner(
        files: &[PathBuf],
        levels: usize,
        channels: TextureChannels,
        face_width: Option<f64>,
        scheme: Option<&Scheme>,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<Self> {
        if files.is_empty() {
            return Err(AamError::Training("no shape files given".into()));
        }
        let mut examples: Vec<TrainingExample> = Vec::with_capacity(files.len());
        for f in files {
            let shape = read_shape(f)?;
            let image_path = host_image_path(f, &shape).ok_or_else(|| {
                AamError::Training(format!(
                    "{}: no host image (no host image line and no image with the same name beside it)",
                    f.display()
                ))
            })?;
            let image = FrameImage::load(&image_path, channels.frame_channels())?;
            let ex =
                Self::example_scaled(f, &image_path, shape, image, channels, levels, face_width)?;
            if let Some(first) = examples.first()
                && first.shape.len() != ex.shape.len()
            {
                return Err(AamError::Training(format!(
                    "{}: {} points, but {} has {}",
                    f.display(),
                    ex.shape.len(),
                    first.shape_path.display(),
                    first.shape.len()
                )));
            }
            if let Some(s) = scheme {
                s.check_shape(&ex.shape)
                    .map_err(|e| AamError::Training(format!("{}: {e}", f.display())))?;
            }
            examples.push(ex);
            progress(examples.len(), files.len());
        }
        if examples.len() < 2 {
            return Err(AamError::Training(format!(
                "{} training example(s); a model needs at least 2",
                examples.len()
            )));
        }
        Ok(TrainingSet { examples })
    }

    /// A training example from a shape (relative or pixel coordinates) and its image.
    pub fn example(
        shape_path: &Path,
        image_path: &Path,
        shape: Shape3,
        image: FrameImage,
        channels: TextureChannels,
        levels: usize,
    ) -> Result<TrainingExample> {
        Self::example_scaled(shape_path, image_path, shape, image, channels, levels, None)
    }

    /// [`TrainingSet::example`], the image rescaled so that the face (the landmarks'
    /// bounding-box width) is `face_width` pixels wide and cropped to the face with a
    /// margin of its size on each side.
    pub fn example_scaled(
        shape_path: &Path,
        image_path: &Path,
        shape: Shape3,
        image: FrameImage,
        channels: TextureChannels,
        levels: usize,
        face_width: Option<f64>,
    ) -> Result<TrainingExample> {
        let (w, h) = image.size();
        if w < 2 || h < 2 {
            return Err(AamError::Training(format!(
                "{}: image is {w}x{h}, too small",
                image_path.display()
            )));
        }
        let shape = match shape.coordinates {
            Coordinates::Relative => shape
                .to_pixels(w as u32, h as u32)
                .map_err(|e| AamError::Training(format!("{}: {e}", shape_path.display())))?,
            Coordinates::Pixels => shape,
        };
        shape
            .check_finite()
            .map_err(|e| AamError::Training(format!("{}: {e}", shape_path.display())))?;
        if shape.len() < 3 {
            return Err(AamError::Training(format!(
                "{}: {} points; a model needs at least 3",
                shape_path.display(),
                shape.len()
            )));
        }
        // Points may sit a little outside (annotators click the border), not far.
        let (lo, hi) = shape
            .bounds()
            .ok_or_else(|| AamError::Training(format!("{}: empty shape", shape_path.display())))?;
        let (mx, my) = (0.1 * w as f64, 0.1 * h as f64);
        if lo.x < -mx || lo.y < -my || hi.x > w as f64 + mx || hi.y > h as f64 + my {
            return Err(AamError::Training(format!(
                "{}: shape spans x {:.1}..{:.1}, y {:.1}..{:.1} pixels, outside its {w}x{h} image {} (wrong host image or coordinates?)",
                shape_path.display(),
                lo.x,
                hi.x,
                lo.y,
                hi.y,
                image_path.display()
            )));
        }
        // Depth in the pixel scale of x and y: a face is about as deep as it is wide, so a
        // point far out in z is a wrong file, not a face (z = 1e308 made a model that could
        // not be read back).
        let extent = (hi.x - lo.x).max(hi.y - lo.y).max(1.0);
        let mut zs: Vec<f64> = shape.points.iter().map(|p| p.z).collect();
        zs.sort_by(f64::total_cmp);
        let mid_z = zs[zs.len() / 2];
        if let Some((k, p)) = shape
            .points
            .iter()
            .enumerate()
            .find(|(_, p)| (p.z - mid_z).abs() > 10.0 * extent)
        {
            return Err(AamError::Training(format!(
                "{}: point {k} has z {}, more than 10 face widths ({extent:.1} px) from the points' median {mid_z:.1} (z must be in the pixel scale of x and y)",
                shape_path.display(),
                if p.z.abs() < 1e9 {
                    format!("{:.1}", p.z)
                } else {
                    format!("{:e}", p.z)
                }
            )));
        }
        let (image, shape, scale, origin) = match face_width {
            None => (image, shape, 1.0, nalgebra::Vector2::zeros()),
            Some(fw) => {
                let size = (hi.x - lo.x).max(hi.y - lo.y);
                let k = fw / (hi.x - lo.x);
                if !(fw > 0.0 && k.is_finite() && k > 0.0 && size > 0.0) {
                    return Err(AamError::Training(format!(
                        "{}: cannot scale the face to {fw} pixels (face width {:.1})",
                        shape_path.display(),
                        hi.x - lo.x
                    )));
                }
                let x0 = (lo.x - size).max(0.0).floor();
                let y0 = (lo.y - size).max(0.0).floor();
                let x1 = (hi.x + size).min(w as f64).ceil();
                let y1 = (hi.y + size).min(h as f64).ceil();
                let origin = nalgebra::Vector2::new(x0, y0);
                let scaled = image
                    .scaled_region([x0, y0, x1 - x0, y1 - y0], k)
                    .ok_or_else(|| {
                        AamError::Training(format!(
                            "{}: the face cannot be scaled by {k:.3}",
                            image_path.display()
                        ))
                    })?;
                let mut s = shape;
                for p in &mut s.points {
                    let q = facecap_core::imageops::scale_point(
                        nalgebra::Vector2::new(p.x, p.y),
                        origin,
                        k,
                    );
                    *p = nalgebra::Vector3::new(q.x, q.y, p.z * k);
                }
                (scaled, s, k, origin)
            }
        };
        let pyramid = ImagePyramid::with_channels(&image, channels, levels.max(1))
            .map_err(|e| AamError::Training(format!("{}: {e}", image_path.display())))?;
        Ok(TrainingExample {
            shape_path: shape_path.to_path_buf(),
            image_path: image_path.to_path_buf(),
            shape,
            pyramid,
            mirrored: false,
            scale,
            origin,
        })
    }

    /// Number of examples.
    pub fn len(&self) -> usize {
        self.examples.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.examples.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shape_with_a_point_far_out_in_depth_is_refused() {
        let image = || {
            FrameImage::Grey(facecap_core::imageops::ImageF32::from_fn(64, 48, |x, y| {
                (x + y) as f32
            }))
        };
        let shape = |z: f64| {
            let pts = [(20.0, 20.0, 1.0), (40.0, 20.0, -2.0), (30.0, 35.0, z)]
                .iter()
                .map(|&(x, y, z)| nalgebra::Vector3::new(x, y, z))
                .collect();
            Shape3::from_points(pts, Coordinates::Pixels)
        };
        let make = |z| {
            TrainingSet::example(
                Path::new("s.asf3d"),
                Path::new("s.png"),
                shape(z),
                image(),
                TextureChannels::Grey,
                1,
            )
        };
        assert!(make(8.0).is_ok());
        let e = make(1e308).unwrap_err().to_string();
        assert!(
            e.contains("s.asf3d") && e.contains("point 2 has z 1e308"),
            "{e}"
        );
    }

    #[test]
    fn glob_patterns_with_classes_and_folders() {
        let d = tempfile::tempdir().unwrap();
        std::fs::create_dir(d.path().join("sub")).unwrap();
        for n in [
            "s00_a.asf3d",
            "s01_a.asf3d",
            "s03_a.asf3d",
            "sub/s02_b.asf3d",
        ] {
            std::fs::write(d.path().join(n), "x").unwrap();
        }
        let dir = d.path().to_string_lossy().into_owned();
        let g = expand_inputs(&[format!("{dir}/s0[0-2]_*.asf3d")]).unwrap();
        let names: Vec<_> = g
            .iter()
            .map(|p| p.file_name().unwrap().to_owned())
            .collect();
        assert_eq!(names, ["s00_a.asf3d", "s01_a.asf3d"]);
        let g = expand_inputs(&[format!("{dir}/*/s0?_*.asf3d")]).unwrap();
        assert_eq!(g.len(), 1);
        let e = expand_inputs(&[format!("{dir}/s0[0-2_*.asf3d")]).unwrap_err();
        assert!(e.to_string().contains("bad pattern"), "{e}");
    }

    #[test]
    fn inputs_expand_and_errors_name_the_input() {
        let d = tempfile::tempdir().unwrap();
        for n in ["b.asf", "a.asf3d", "a.asf", "c.txt"] {
            std::fs::write(d.path().join(n), "x").unwrap();
        }
        let dir = d.path().to_string_lossy().into_owned();
        let all = expand_inputs(std::slice::from_ref(&dir)).unwrap();
        assert_eq!(all.len(), 2);
        assert!(all[0].ends_with("a.asf3d"));
        // A glob is taken literally: both .asf files.
        let g = expand_inputs(&[format!("{dir}/*.asf")]).unwrap();
        assert_eq!(g.len(), 2);
        let e = expand_inputs(&[format!("{dir}/nope.asf")]).unwrap_err();
        assert!(e.to_string().contains("nope.asf"));
        let e = expand_inputs(&[format!("{dir}/*.pts")]).unwrap_err();
        assert!(e.to_string().contains("matches no shape file"));
    }
}
