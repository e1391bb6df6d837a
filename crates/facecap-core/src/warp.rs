//! Piecewise-affine warping between a reference frame and a shape in an image.
//!
//! An Active Appearance Model describes texture in a *shape-free* frame: every training
//! image is warped so that its landmarks land on the reference (mean) shape, and the
//! texture is the vector of grey or colour values at the pixels inside that shape. The
//! warp used by Cootes & Taylor and by Stegmann's AAM-API is piecewise affine: the
//! landmarks are cut into triangles (see [`crate::triangulation`]) and each triangle of
//! the reference shape is mapped onto the corresponding triangle of the target shape by
//! the unique affine map that takes its three corners onto the target's three corners.
//! Inside a triangle a point with barycentric coordinates `(β0, β1, β2)` with respect to
//! the reference corners goes to the point with the same barycentric coordinates with
//! respect to the target corners.
//!
//! # The reference frame
//! [`ReferenceFrame`] (AAM-API's `CAAMReferenceFrame`) is built once from the reference
//! shape, in pixel coordinates with the frame's origin at (0, 0). It lists every integer
//! pixel whose centre lies inside a triangle (closed triangles, up to a relative
//! tolerance of 1e-9 in barycentric coordinates) in row-major order, with its triangle
//! and barycentric coordinates: these are the *samples* of a texture, and a texture
//! vector holds one value (grey) or three interleaved values (`r, g, b`) per sample in
//! that order. A pixel on an edge shared by two triangles belongs to the triangle listed
//! first. A zero-area triangle of the reference shape contains no pixel: it is skipped
//! (it has no barycentric coordinates) and never causes NaN.
//!
//! # Sampling a texture
//! [`sample_texture`] warps an image onto the frame: for each target triangle it
//! computes the six coefficients of the affine map from frame pixels to image positions
//! (from the target corners and the reference triangle's precomputed inverse), then for
//! every sample one affine evaluation and one bilinear interpolation. The work is
//! organised in runs of consecutive pixels of one row and one triangle, so the inner
//! loop has no lookup and no allocation. A zero-area *target* triangle is harmless: its
//! samples all come from the segment or point the triangle collapsed to.
//!
//! **Outside the image** the image is clamped to its edge: a position is first clamped
//! into `[0, width - 1] × [0, height - 1]` (the rectangle of pixel centres), so a sample
//! beyond the border takes the value interpolated along the nearest border. Sampling
//! returns the number of samples for which clamping changed the position, so a caller can
//! tell how much of the texture came from outside the image.
//!
//! Sample positions are rounded to 32.32 fixed point (1/2³² pixel) before
//! interpolation, and runs of samples that stay inside the image advance by exact
//! fixed-point steps. Rounding errors of the affine coefficients (around 1e-13 pixel)
//! therefore vanish, and an identity warp or an integer translation reproduces pixel
//! values exactly.
//!
//! # Painting a texture
//! [`paint_texture`] goes the other way, for pictures of models and fits: every output
//! pixel inside a target triangle is mapped back into the frame and the texture is
//! interpolated there. For this the texture is laid out as a frame-sized image in which
//! the pixels outside the mask take the value of a nearest masked pixel (4-connected
//! distance), so interpolation near the outline does not pull in a background value.
//! Zero-area target triangles are skipped; where target triangles overlap (a folded
//! shape) the later triangle wins.
//!
//! # Example
//! ```
//! use facecap_core::shape::{Coordinates, Shape2};
//! use facecap_core::triangulation::delaunay;
//! use facecap_core::warp::{ReferenceFrame, sample_texture_vec};
//! use image::{GrayImage, Luma};
//! use nalgebra::Vector2;
//!
//! // A 21 x 21 pixel square reference shape...
//! let square = vec![
//!     Vector2::new(0.0, 0.0),
//!     Vector2::new(20.0, 0.0),
//!     Vector2::new(20.0, 20.0),
//!     Vector2::new(0.0, 20.0),
//! ];
//! let tri = delaunay(&square).unwrap();
//! let frame = ReferenceFrame::new(&Shape2::from_points(square.clone(), Coordinates::Pixels), tri)
//!     .unwrap();
//! assert_eq!(frame.num_samples(), 21 * 21);
//! // ...sampled from an image where the same square sits at (100, 50).
//! let image = GrayImage::from_fn(200, 100, |x, _| Luma([x as u8]));
//! let target = Shape2::from_points(
//!     square.iter().map(|p| p + Vector2::new(100.0, 50.0)).collect(),
//!     Coordinates::Pixels,
//! );
//! let texture = sample_texture_vec(&frame, &target, &image).unwrap();
//! assert_eq!(texture[0], 100.0);
//! assert_eq!(texture[20], 120.0);
//! ```

use std::collections::VecDeque;

use image::{GrayImage, ImageBuffer, Luma, LumaA, Rgb, RgbImage};
use nalgebra::Vector2;

use crate::imageops::ImageF32;
use crate::shape::{Coordinates, Shape2, ShapeError};
use crate::triangulation::{Triangulation, TriangulationError, signed_area2};

/// The largest reference frame, in pixels (width × height).
pub const MAX_FRAME_PIXELS: usize = 1 << 26;

/// Tolerance on barycentric coordinates for "inside a triangle".
const INSIDE_EPS: f64 = 1e-9;

/// Errors of building a frame and of warping.
#[derive(Debug, thiserror::Error)]
pub enum WarpError {
    /// The shape does not fit the frame (point count, coordinates, non-finite values).
    #[error(transparent)]
    Shape(#[from] ShapeError),
    /// The triangulation does not fit the shape.
    #[error(transparent)]
    Triangulation(#[from] TriangulationError),
    /// No pixel centre lies inside any triangle of the reference shape.
    #[error("the reference frame has no pixel inside its triangles")]
    EmptyFrame,
    /// A texture vector or output buffer has the wrong length.
    #[error("texture has {found} values, expected {expected}")]
    TextureSize {
        /// Samples times channels.
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// The image has no pixels, or its buffer is shorter than its size says.
    #[error("image {width}x{height} cannot be sampled: {what}")]
    BadImage {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// What is wrong.
        what: String,
    },
    /// Warp coefficients were computed for a frame with another number of triangles.
    #[error("warp has {found} triangles, the frame has {expected}")]
    FrameMismatch {
        /// The frame's triangle count.
        expected: usize,
        /// The warp's triangle count.
        found: usize,
    },
    /// A parameter is out of range.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
}

/// One sample of the reference frame: a pixel inside the reference shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FramePixel {
    /// Column.
    pub x: u32,
    /// Row.
    pub y: u32,
    /// Index of the triangle the pixel belongs to.
    pub triangle: u32,
    /// Barycentric coordinates with respect to the triangle's corners, in the order of
    /// the triangulation's index triple; they sum to 1.
    pub bary: [f64; 3],
}

/// A point located in a triangle of a mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Location {
    /// Index of the triangle.
    pub triangle: usize,
    /// Barycentric coordinates with respect to its corners (sum 1).
    pub bary: [f64; 3],
}

/// A run of consecutive samples in one row and one triangle.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Span {
    y: u32,
    x0: u32,
    len: u32,
    triangle: u32,
    /// Index of the first sample of the run.
    start: u32,
}

/// Inverse of a triangle's edge matrix: `(β1, β2) = M (p - r0)`; `None` if degenerate.
#[derive(Debug, Clone, Copy, PartialEq)]
struct BaryMap {
    origin: Vector2<f64>,
    m: [f64; 4],
}

impl BaryMap {
    fn new(a: &Vector2<f64>, b: &Vector2<f64>, c: &Vector2<f64>) -> Option<Self> {
        let e1 = b - a;
        let e2 = c - a;
        let det = signed_area2(a, b, c);
        let scale = e1.norm_squared().max(e2.norm_squared());
        if !det.is_finite() || det.abs() <= 1e-12 * scale || scale == 0.0 {
            return None;
        }
        let inv = 1.0 / det;
        Some(BaryMap {
            origin: *a,
            m: [e2.y * inv, -e2.x * inv, -e1.y * inv, e1.x * inv],
        })
    }

    #[inline]
    fn bary(&self, p: &Vector2<f64>) -> [f64; 3] {
        let d = p - self.origin;
        let b1 = self.m[0] * d.x + self.m[1] * d.y;
        let b2 = self.m[2] * d.x + self.m[3] * d.y;
        [1.0 - b1 - b2, b1, b2]
    }
}

#[inline]
fn is_inside(b: &[f64; 3]) -> bool {
    b[0] >= -INSIDE_EPS && b[1] >= -INSIDE_EPS && b[2] >= -INSIDE_EPS
}

/// The barycentric coordinates of `p` with respect to the triangle `a, b, c`, or `None`
/// when the triangle has (numerically) zero area.
pub fn barycentric(
    a: &Vector2<f64>,
    b: &Vector2<f64>,
    c: &Vector2<f64>,
    p: &Vector2<f64>,
) -> Option<[f64; 3]> {
    BaryMap::new(a, b, c).map(|m| m.bary(p))
}

/// The first triangle of `tri` over `points` that contains `p` (closed, with a small
/// tolerance), with `p`'s barycentric coordinates; `None` if no triangle does.
///
/// Zero-area triangles and triangles with an out-of-range index are ignored.
pub fn locate_point(
    points: &[Vector2<f64>],
    tri: &Triangulation,
    p: &Vector2<f64>,
) -> Option<Location> {
    tri.triangles.iter().enumerate().find_map(|(i, t)| {
        let (a, b, c) = (points.get(t[0])?, points.get(t[1])?, points.get(t[2])?);
        let bary = barycentric(a, b, c, p)?;
        is_inside(&bary).then_some(Location { triangle: i, bary })
    })
}

/// Points scaled and translated into a frame by [`fit_points_to_width`].
#[derive(Debug, Clone, PartialEq)]
pub struct FittedPoints {
    /// The points in frame pixel coordinates, `scale · p + offset`.
    pub points: Vec<Vector2<f64>>,
    /// The scale factor.
    pub scale: f64,
    /// The translation.
    pub offset: Vector2<f64>,
    /// The frame height that holds the points with the same margin below.
    pub height: usize,
}

/// Fails with the index of the first point that is not finite.
fn check_finite(points: &[Vector2<f64>]) -> Result<(), ShapeError> {
    match points
        .iter()
        .position(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        Some(index) => Err(ShapeError::NonFinite { index }),
        None => Ok(()),
    }
}

/// Scales and translates points so that their bounding box is `width - 1 - 2 margin`
/// pixels wide with its top-left corner at `(margin, margin)`.
///
/// Fails for an empty or zero-width point set, non-finite points, or a width that leaves
/// no room inside the margins.
pub fn fit_points_to_width(
    points: &[Vector2<f64>],
    width: usize,
    margin: f64,
) -> Result<FittedPoints, WarpError> {
    check_finite(points)?;
    let first = points
        .first()
        .ok_or_else(|| ShapeError::Degenerate("no points".into()))?;
    let (lo, hi) = points
        .iter()
        .fold((*first, *first), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    let extent = hi - lo;
    if extent.x <= 0.0 {
        return Err(ShapeError::Degenerate("shape has zero width".into()).into());
    }
    let inner = width as f64 - 1.0 - 2.0 * margin;
    if !(margin.is_finite() && margin >= 0.0 && inner > 0.0) {
        return Err(WarpError::InvalidParameter(format!(
            "frame width {width} with margin {margin} leaves no room"
        )));
    }
    let scale = inner / extent.x;
    let offset = Vector2::new(margin, margin) - lo * scale;
    let fitted: Vec<_> = points.iter().map(|p| p * scale + offset).collect();
    let height = ((extent.y * scale + 2.0 * margin).ceil() as usize).saturating_add(1);
    Ok(FittedPoints {
        points: fitted,
        scale,
        offset,
        height,
    })
}

/// The shape-free frame of an appearance model: the reference shape, its triangles and
/// the table of pixels (samples) inside them. See the module documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceFrame {
    width: usize,
    height: usize,
    shape: Vec<Vector2<f64>>,
    triangulation: Triangulation,
    pixels: Vec<FramePixel>,
    spans: Vec<Span>,
    /// Per triangle: the inverse edge matrix of the reference triangle.
    bary_maps: Vec<Option<BaryMap>>,
    /// Per frame pixel: sample index, or `u32::MAX` outside the mask.
    mask: Vec<u32>,
}

impl ReferenceFrame {
    /// A frame from a reference shape in pixel coordinates (frame origin at 0, 0).
    ///
    /// The frame is `floor(max x) + 1` by `floor(max y) + 1` pixels; parts of the shape
    /// at negative coordinates are cut off. Frames above [`MAX_FRAME_PIXELS`] pixels are
    /// refused.
    pub fn new(shape: &Shape2, triangulation: Triangulation) -> Result<Self, WarpError> {
        let (w, h) = Self::size_for(shape)?;
        Self::with_size(shape, triangulation, w, h)
    }

    fn size_for(shape: &Shape2) -> Result<(usize, usize), WarpError> {
        check_pixel_shape(shape)?;
        let (_, hi) = shape
            .bounds()
            .ok_or_else(|| ShapeError::Degenerate("no points".into()))?;
        if hi.x < 0.0 || hi.y < 0.0 {
            return Err(WarpError::EmptyFrame);
        }
        Ok((
            (hi.x.floor() as usize).saturating_add(1),
            (hi.y.floor() as usize).saturating_add(1),
        ))
    }

    /// A frame of the given size from a reference shape in pixel coordinates; pixels of
    /// the shape outside `[0, width) × [0, height)` are cut off.
    pub fn with_size(
        shape: &Shape2,
        triangulation: Triangulation,
        width: usize,
        height: usize,
    ) -> Result<Self, WarpError> {
        check_pixel_shape(shape)?;
        Self::from_points(shape.points.clone(), triangulation, width, height)
    }

    /// A frame `width` pixels wide holding the shape scaled and translated to fit with
    /// `margin` pixels on every side (see [`fit_points_to_width`]); the coordinates of
    /// the input shape are used as they are, whatever its [`Coordinates`] say (a mean
    /// shape in normalised units is the usual input). [`ReferenceFrame::shape`] gives the
    /// fitted points.
    pub fn fit(
        shape: &Shape2,
        triangulation: Triangulation,
        width: usize,
        margin: f64,
    ) -> Result<Self, WarpError> {
        let fit = fit_points_to_width(&shape.points, width, margin)?;
        Self::from_points(fit.points, triangulation, width, fit.height)
    }

    fn from_points(
        shape: Vec<Vector2<f64>>,
        triangulation: Triangulation,
        width: usize,
        height: usize,
    ) -> Result<Self, WarpError> {
        check_finite(&shape)?;
        triangulation.validate(shape.len())?;
        if triangulation.len() >= u32::MAX as usize
            || width.saturating_mul(height) > MAX_FRAME_PIXELS
        {
            return Err(WarpError::InvalidParameter(format!(
                "frame {width}x{height} is larger than {MAX_FRAME_PIXELS} pixels"
            )));
        }
        let bary_maps: Vec<Option<BaryMap>> = triangulation
            .triangles
            .iter()
            .map(|t| BaryMap::new(&shape[t[0]], &shape[t[1]], &shape[t[2]]))
            .collect();
        // Assign each pixel centre to the first triangle containing it.
        let mut owner = vec![u32::MAX; width * height];
        for (ti, (t, map)) in triangulation.triangles.iter().zip(&bary_maps).enumerate() {
            let Some(map) = map else { continue };
            let Some((x0, x1, y0, y1)) = pixel_bounds(&shape, t, width, height) else {
                continue;
            };
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let o = &mut owner[y * width + x];
                    if *o == u32::MAX && is_inside(&map.bary(&Vector2::new(x as f64, y as f64))) {
                        *o = ti as u32;
                    }
                }
            }
        }
        let mut pixels = Vec::new();
        let mut spans: Vec<Span> = Vec::new();
        let mut mask = vec![u32::MAX; width * height];
        for y in 0..height {
            for x in 0..width {
                let ti = owner[y * width + x];
                let Some(Some(map)) = bary_maps.get(ti as usize) else {
                    continue;
                };
                let index = pixels.len() as u32;
                mask[y * width + x] = index;
                pixels.push(FramePixel {
                    x: x as u32,
                    y: y as u32,
                    triangle: ti,
                    bary: map.bary(&Vector2::new(x as f64, y as f64)),
                });
                match spans.last_mut() {
                    Some(s)
                        if s.y == y as u32
                            && s.triangle == ti
                            && s.x0 as usize + s.len as usize == x =>
                    {
                        s.len += 1
                    }
                    _ => spans.push(Span {
                        y: y as u32,
                        x0: x as u32,
                        len: 1,
                        triangle: ti,
                        start: index,
                    }),
                }
            }
        }
        if pixels.is_empty() {
            return Err(WarpError::EmptyFrame);
        }
        Ok(ReferenceFrame {
            width,
            height,
            shape,
            triangulation,
            pixels,
            spans,
            bary_maps,
            mask,
        })
    }

    /// Frame width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Frame height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Number of samples (pixels inside the reference shape's triangles).
    pub fn num_samples(&self) -> usize {
        self.pixels.len()
    }

    /// The samples in texture order (row-major).
    pub fn pixels(&self) -> &[FramePixel] {
        &self.pixels
    }

    /// The reference shape's points, in frame pixel coordinates.
    pub fn shape(&self) -> &[Vector2<f64>] {
        &self.shape
    }

    /// The reference shape as a [`Shape2`] in pixel coordinates (one closed path).
    pub fn reference_shape(&self) -> Shape2 {
        Shape2::from_points(self.shape.clone(), Coordinates::Pixels)
    }

    /// The triangulation.
    pub fn triangulation(&self) -> &Triangulation {
        &self.triangulation
    }

    /// Number of triangles.
    pub fn num_triangles(&self) -> usize {
        self.triangulation.len()
    }

    /// The sample index of frame pixel `(x, y)`, or `None` outside the mask.
    pub fn sample_index(&self, x: usize, y: usize) -> Option<usize> {
        if x >= self.width || y >= self.height {
            return None;
        }
        match self.mask.get(y * self.width + x) {
            Some(&i) if i != u32::MAX => Some(i as usize),
            _ => None,
        }
    }

    /// The mask as an 8-bit image: 255 inside the shape, 0 outside.
    pub fn mask_image(&self) -> GrayImage {
        GrayImage::from_fn(self.width as u32, self.height as u32, |x, y| {
            Luma([if self.sample_index(x as usize, y as usize).is_some() {
                255
            } else {
                0
            }])
        })
    }

    /// The triangle of the reference shape containing `p` (frame coordinates) and `p`'s
    /// barycentric coordinates there; `None` outside the shape.
    pub fn locate(&self, p: &Vector2<f64>) -> Option<Location> {
        self.bary_maps.iter().enumerate().find_map(|(i, m)| {
            let bary = m.as_ref()?.bary(p);
            is_inside(&bary).then_some(Location { triangle: i, bary })
        })
    }

    /// Maps a point of the frame onto a target shape with the piecewise-affine warp;
    /// `None` if the point is outside the reference shape or the target does not fit.
    pub fn warp_point(&self, target: &[Vector2<f64>], p: &Vector2<f64>) -> Option<Vector2<f64>> {
        let loc = self.locate(p)?;
        let t = self.triangulation.triangles.get(loc.triangle)?;
        let (a, b, c) = (target.get(t[0])?, target.get(t[1])?, target.get(t[2])?);
        Some(a * loc.bary[0] + b * loc.bary[1] + c * loc.bary[2])
    }
}

fn check_pixel_shape(shape: &Shape2) -> Result<(), ShapeError> {
    if shape.coordinates != Coordinates::Pixels {
        return Err(ShapeError::WrongCoordinates {
            expected: Coordinates::Pixels,
            found: shape.coordinates,
        });
    }
    shape.check_finite()
}

/// The integer pixel box `(x0, x1, y0, y1)` (inclusive) covering a triangle, clipped to
/// `[0, width) × [0, height)`; `None` if empty.
fn pixel_bounds(
    pts: &[Vector2<f64>],
    t: &[usize; 3],
    width: usize,
    height: usize,
) -> Option<(usize, usize, usize, usize)> {
    let (a, b, c) = (pts.get(t[0])?, pts.get(t[1])?, pts.get(t[2])?);
    let lo = a.inf(b).inf(c);
    let hi = a.sup(b).sup(c);
    if width == 0 || height == 0 || hi.x < -0.5 || hi.y < -0.5 {
        return None;
    }
    // Slack for the inside tolerance; clamp before converting.
    let x0 = (lo.x - 1e-6).ceil().max(0.0);
    let y0 = (lo.y - 1e-6).ceil().max(0.0);
    let x1 = (hi.x + 1e-6).floor().min((width - 1) as f64);
    let y1 = (hi.y + 1e-6).floor().min((height - 1) as f64);
    if x0 > x1 || y0 > y1 {
        return None;
    }
    Some((x0 as usize, x1 as usize, y0 as usize, y1 as usize))
}

/// An image a texture can be sampled from: a row-major buffer of `CHANNELS`
/// interleaved values per pixel.
///
/// Implemented for [`ImageF32`], [`GrayImage`], [`RgbImage`] and the `image` crate's
/// 32-bit float grey and RGB buffers. Values are taken as they are (0..=255 for 8-bit
/// images).
pub trait SampleImage {
    /// Values per pixel (1 grey, 3 RGB).
    const CHANNELS: usize;
    /// The stored value type.
    type Elem: Copy;
    /// Width and height in pixels.
    fn size(&self) -> (usize, usize);
    /// The row-major interleaved buffer (at least `width * height * CHANNELS` long).
    fn raw(&self) -> &[Self::Elem];
    /// A stored value as a float.
    fn to_f32(v: Self::Elem) -> f32;
}

impl SampleImage for ImageF32 {
    const CHANNELS: usize = 1;
    type Elem = f32;
    fn size(&self) -> (usize, usize) {
        (self.width(), self.height())
    }
    fn raw(&self) -> &[f32] {
        self.data()
    }
    #[inline(always)]
    fn to_f32(v: f32) -> f32 {
        v
    }
}

/// `SampleImage` for an `image` crate buffer: its channel count and element type.
macro_rules! sample_image_buffer {
    ($ty:ty, $channels:expr, $elem:ty) => {
        impl SampleImage for $ty {
            const CHANNELS: usize = $channels;
            type Elem = $elem;
            fn size(&self) -> (usize, usize) {
                (self.width() as usize, self.height() as usize)
            }
            fn raw(&self) -> &[$elem] {
                self.as_raw()
            }
            #[inline(always)]
            fn to_f32(v: $elem) -> f32 {
                v as f32
            }
        }
    };
}

sample_image_buffer!(GrayImage, 1, u8);
sample_image_buffer!(RgbImage, 3, u8);
sample_image_buffer!(ImageBuffer<Luma<f32>, Vec<f32>>, 1, f32);
sample_image_buffer!(ImageBuffer<LumaA<f32>, Vec<f32>>, 2, f32);
sample_image_buffer!(ImageBuffer<Rgb<f32>, Vec<f32>>, 3, f32);

/// The piecewise-affine map from a reference frame onto one target shape: six
/// coefficients per triangle, `x' = c0 + c1 x + c2 y`, `y' = c3 + c4 x + c5 y`.
///
/// Keep one around and call [`PiecewiseAffine::set_target`] to warp repeatedly without
/// allocating.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PiecewiseAffine {
    coefs: Vec<[f64; 6]>,
}

impl PiecewiseAffine {
    /// The warp from `frame` onto the target points (pixel coordinates, same point count
    /// as the reference shape).
    pub fn new(frame: &ReferenceFrame, target: &[Vector2<f64>]) -> Result<Self, WarpError> {
        let mut w = PiecewiseAffine::default();
        w.set_target(frame, target)?;
        Ok(w)
    }

    /// Recomputes the coefficients for another target shape.
    pub fn set_target(
        &mut self,
        frame: &ReferenceFrame,
        target: &[Vector2<f64>],
    ) -> Result<(), WarpError> {
        if target.len() != frame.shape.len() {
            return Err(ShapeError::PointCount {
                expected: frame.shape.len(),
                found: target.len(),
            }
            .into());
        }
        if let Some(index) = target
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(ShapeError::NonFinite { index }.into());
        }
        self.coefs.clear();
        for (t, map) in frame.triangulation.triangles.iter().zip(&frame.bary_maps) {
            let c = match map {
                None => [0.0; 6],
                Some(m) => {
                    let (t0, t1, t2) = (target[t[0]], target[t[1]], target[t[2]]);
                    let (e1, e2) = (t1 - t0, t2 - t0);
                    // target = t0 + e1 β1 + e2 β2, (β1, β2) = M (p - r0)
                    let a = [
                        e1.x * m.m[0] + e2.x * m.m[2],
                        e1.x * m.m[1] + e2.x * m.m[3],
                        e1.y * m.m[0] + e2.y * m.m[2],
                        e1.y * m.m[1] + e2.y * m.m[3],
                    ];
                    let r0 = m.origin;
                    [
                        t0.x - a[0] * r0.x - a[1] * r0.y,
                        a[0],
                        a[1],
                        t0.y - a[2] * r0.x - a[3] * r0.y,
                        a[2],
                        a[3],
                    ]
                }
            };
            self.coefs.push(c);
        }
        Ok(())
    }

    /// The coefficients of triangle `triangle`, `[c0, c1, c2, c3, c4, c5]`.
    pub fn coefficients(&self, triangle: usize) -> Option<&[f64; 6]> {
        self.coefs.get(triangle)
    }

    /// Maps frame point `p`, taken as belonging to triangle `triangle`, into the image.
    pub fn map(&self, triangle: usize, p: &Vector2<f64>) -> Option<Vector2<f64>> {
        let c = self.coefs.get(triangle)?;
        Some(Vector2::new(
            c[0] + c[1] * p.x + c[2] * p.y,
            c[3] + c[4] * p.x + c[5] * p.y,
        ))
    }

    /// Samples `image` at the warped positions of all frame samples into `out`
    /// (`num_samples * CHANNELS` values, channels interleaved per sample). Returns the
    /// number of samples that fell outside the image and were clamped to its edge.
    pub fn sample<I: SampleImage>(
        &self,
        frame: &ReferenceFrame,
        image: &I,
        out: &mut [f32],
    ) -> Result<usize, WarpError> {
        if self.coefs.len() != frame.num_triangles() {
            return Err(WarpError::FrameMismatch {
                expected: frame.num_triangles(),
                found: self.coefs.len(),
            });
        }
        let ch = I::CHANNELS;
        let expected = frame.num_samples() * ch;
        if out.len() != expected {
            return Err(WarpError::TextureSize {
                expected,
                found: out.len(),
            });
        }
        let (w, h) = image.size();
        let raw = image.raw();
        if w == 0 || h == 0 || raw.len() < w * h * ch {
            return Err(WarpError::BadImage {
                width: w,
                height: h,
                what: "empty image or short buffer".into(),
            });
        }
        if w > i32::MAX as usize / 2 || h > i32::MAX as usize / 2 {
            return Err(WarpError::BadImage {
                width: w,
                height: h,
                what: "image too large".into(),
            });
        }
        let xmax = (w - 1) as f64;
        let ymax = (h - 1) as f64;
        let stride = w * ch;
        let mut outside = 0usize;
        for s in &frame.spans {
            let Some(c) = self.coefs.get(s.triangle as usize) else {
                continue;
            };
            let y = s.y as f64;
            let bx = c[0] + c[2] * y;
            let by = c[3] + c[5] * y;
            let start = s.start as usize * ch;
            let Some(dst) = out.get_mut(start..start + s.len as usize * ch) else {
                continue;
            };
            let x0 = s.x0 as f64;
            let x1 = x0 + (s.len as f64 - 1.0);
            // The warp is affine along the run, so its ends bound it. Runs that stay a
            // little inside the last pixel centre never need clamping or an edge check.
            let (tx0, tx1) = (bx + c[1] * x0, bx + c[1] * x1);
            let (ty0, ty1) = (by + c[4] * x0, by + c[4] * x1);
            let inside = |a: f64, b: f64, max: f64| a.min(b) >= 0.0 && a.max(b) < max - FAST_MARGIN;
            if inside(tx0, tx1, xmax) && inside(ty0, ty1, ymax) {
                span_interior::<I>(raw, stride, [tx0, c[1], ty0, c[4]], dst);
            } else {
                outside += span_general::<I>(raw, (w, h), [tx0, c[1], ty0, c[4]], dst);
            }
        }
        Ok(outside)
    }
}

/// Fixed-point scale of sample positions: 32 fractional bits.
const FIX_ONE: f64 = 4_294_967_296.0;
/// One fixed-point unit as a float weight.
const FIX_SCALE: f32 = 1.0 / 4_294_967_296.0;
/// Runs whose positions stay this far below the last pixel centre take the interior path.
const FAST_MARGIN: f64 = 1e-3;

/// `v` in 32.32 fixed point, rounded to nearest (`|v| < 2^31`).
#[inline(always)]
fn to_fixed(v: f64) -> i64 {
    let f = v * FIX_ONE;
    (f + if f >= 0.0 { 0.5 } else { -0.5 }) as i64
}

/// Bilinear interpolation of one pixel's channels from two row slices holding the
/// pixel pair at the top (`r0`) and at the bottom (`r1`), `dx` values apart.
#[inline(always)]
fn lerp_pixel<I: SampleImage>(
    r0: &[I::Elem],
    r1: &[I::Elem],
    dx: usize,
    fx: f32,
    fy: f32,
    px: &mut [f32],
) {
    for (k, v) in px.iter_mut().enumerate() {
        let p00 = I::to_f32(r0[k]);
        let p01 = I::to_f32(r0[dx + k]);
        let p10 = I::to_f32(r1[k]);
        let p11 = I::to_f32(r1[dx + k]);
        let top = p00 + fx * (p01 - p00);
        let bottom = p10 + fx * (p11 - p10);
        *v = top + fy * (bottom - top);
    }
}

/// Samples a run whose positions all lie in `[0, w - 1 - FAST_MARGIN)` ×
/// `[0, h - 1 - FAST_MARGIN)`: no clamping, the right and lower neighbours always exist.
/// Positions advance in exact 32.32 fixed-point steps. `line` is
/// `[x of first sample, x step, y of first sample, y step]`.
#[inline(always)]
fn span_interior<I: SampleImage>(raw: &[I::Elem], stride: usize, line: [f64; 4], dst: &mut [f32]) {
    let ch = I::CHANNELS;
    let mut tx = to_fixed(line[0]);
    let dtx = to_fixed(line[1]);
    let mut ty = to_fixed(line[2]);
    let dty = to_fixed(line[3]);
    for px in dst.chunks_exact_mut(ch) {
        let (sx, sy) = (tx, ty);
        // Wrapping: after the last sample of a one-sample run the step may be anything.
        tx = tx.wrapping_add(dtx);
        ty = ty.wrapping_add(dty);
        let ix = (sx >> 32) as usize;
        let iy = (sy >> 32) as usize;
        let fx = (sx as u32) as f32 * FIX_SCALE;
        let fy = (sy as u32) as f32 * FIX_SCALE;
        let i00 = iy * stride + ix * ch;
        // One slice from the top-left to the bottom-right neighbour: one bounds check.
        let Some(quad) = raw.get(i00..i00 + stride + 2 * ch) else {
            continue;
        };
        for (k, v) in px.iter_mut().enumerate() {
            let p00 = I::to_f32(quad[k]);
            let p01 = I::to_f32(quad[ch + k]);
            let p10 = I::to_f32(quad[stride + k]);
            let p11 = I::to_f32(quad[stride + ch + k]);
            let top = p00 + fx * (p01 - p00);
            let bottom = p10 + fx * (p11 - p10);
            *v = top + fy * (bottom - top);
        }
    }
}

/// Samples a run anywhere: positions clamped into the image, edge pixels without a
/// right or lower neighbour handled. Returns how many positions were clamped.
#[inline(always)]
fn span_general<I: SampleImage>(
    raw: &[I::Elem],
    (w, h): (usize, usize),
    line: [f64; 4],
    dst: &mut [f32],
) -> usize {
    let ch = I::CHANNELS;
    let stride = w * ch;
    let xmax = (w - 1) as f64;
    let ymax = (h - 1) as f64;
    let mut outside = 0;
    for (i, px) in dst.chunks_exact_mut(ch).enumerate() {
        let d = i as f64;
        let tx = line[0] + line[1] * d;
        let ty = line[2] + line[3] * d;
        let cx = tx.clamp(0.0, xmax);
        let cy = ty.clamp(0.0, ymax);
        outside += usize::from(cx != tx || cy != ty);
        let (ix, fx, dx) = split(cx, w, ch);
        let (iy, fy, dy) = split(cy, h, stride);
        let i00 = iy * stride + ix * ch;
        let (Some(r0), Some(r1)) = (
            raw.get(i00..i00 + dx + ch),
            raw.get(i00 + dy..i00 + dy + dx + ch),
        ) else {
            continue;
        };
        lerp_pixel::<I>(r0, r1, dx, fx, fy, px);
    }
    outside
}

/// Splits a clamped coordinate `v` in `[0, n - 1]` into the integer cell, the fraction
/// and the step to the next cell (`step`, or 0 at the last cell), after rounding `v` to
/// 32.32 fixed point like the interior path. `n` is at most `i32::MAX / 2`.
#[inline(always)]
fn split(v: f64, n: usize, step: usize) -> (usize, f32, usize) {
    let t = to_fixed(v);
    let i = (t >> 32) as usize;
    let f = (t as u32) as f32 * FIX_SCALE;
    let d = if i + 1 < n { step } else { 0 };
    (i, f, d)
}

fn target_points(frame: &ReferenceFrame, target: &Shape2) -> Result<(), WarpError> {
    check_pixel_shape(target)?;
    if target.len() != frame.shape.len() {
        return Err(ShapeError::PointCount {
            expected: frame.shape.len(),
            found: target.len(),
        }
        .into());
    }
    Ok(())
}

/// Samples the texture of `image` under `target` (pixel coordinates, same points as the
/// reference shape) into `out`: `frame.num_samples()` values for a grey image, three
/// interleaved values per sample for RGB.
///
/// Returns the number of samples outside the image (clamped to its edge, see the module
/// documentation).
pub fn sample_texture<I: SampleImage>(
    frame: &ReferenceFrame,
    target: &Shape2,
    image: &I,
    out: &mut [f32],
) -> Result<usize, WarpError> {
    target_points(frame, target)?;
    PiecewiseAffine::new(frame, &target.points)?.sample(frame, image, out)
}

/// [`sample_texture`] into a new vector.
pub fn sample_texture_vec<I: SampleImage>(
    frame: &ReferenceFrame,
    target: &Shape2,
    image: &I,
) -> Result<Vec<f32>, WarpError> {
    let mut out = vec![0.0; frame.num_samples() * I::CHANNELS];
    sample_texture(frame, target, image, &mut out)?;
    Ok(out)
}

fn check_texture(frame: &ReferenceFrame, texture: &[f32], ch: usize) -> Result<(), WarpError> {
    let expected = frame.num_samples() * ch;
    if texture.len() != expected {
        return Err(WarpError::TextureSize {
            expected,
            found: texture.len(),
        });
    }
    Ok(())
}

/// A grey texture laid out on the frame: masked pixels hold their sample, the others
/// `background`.
pub fn texture_to_image(
    frame: &ReferenceFrame,
    texture: &[f32],
    background: f32,
) -> Result<ImageF32, WarpError> {
    check_texture(frame, texture, 1)?;
    let mut img = ImageF32::filled(frame.width, frame.height, background);
    for (p, &v) in frame.pixels.iter().zip(texture) {
        if let Some(d) = img.get_mut(p.x as usize, p.y as usize) {
            *d = v;
        }
    }
    Ok(img)
}

/// An RGB texture (three interleaved values per sample) laid out on the frame as an
/// 8-bit image: values rounded and clamped to 0..=255, unmasked pixels `background`.
pub fn texture_to_rgb_image(
    frame: &ReferenceFrame,
    texture: &[f32],
    background: [u8; 3],
) -> Result<RgbImage, WarpError> {
    check_texture(frame, texture, 3)?;
    let mut img = RgbImage::from_pixel(frame.width as u32, frame.height as u32, Rgb(background));
    for (p, v) in frame.pixels.iter().zip(texture.chunks_exact(3)) {
        if let Some(px) = img.get_pixel_mut_checked(p.x, p.y) {
            *px = Rgb([to_u8(v[0]), to_u8(v[1]), to_u8(v[2])]);
        }
    }
    Ok(img)
}

fn to_u8(v: f32) -> u8 {
    if v.is_nan() {
        0
    } else {
        v.round().clamp(0.0, 255.0) as u8
    }
}

/// One channel of a texture as a frame-sized image whose unmasked pixels take the value
/// of a nearest masked pixel (breadth-first, 4-connected).
fn filled_channel(frame: &ReferenceFrame, texture: &[f32], ch: usize, k: usize) -> ImageF32 {
    let (w, h) = (frame.width, frame.height);
    let mut img = ImageF32::new(w, h);
    let mut done = vec![false; w * h];
    let mut queue = VecDeque::new();
    let data = img.data_mut();
    for (i, p) in frame.pixels.iter().enumerate() {
        let j = p.y as usize * w + p.x as usize;
        if let (Some(d), Some(&v)) = (data.get_mut(j), texture.get(i * ch + k)) {
            *d = v;
            done[j] = true;
            queue.push_back(j);
        }
    }
    while let Some(j) = queue.pop_front() {
        let (x, y) = (j % w, j / w);
        let v = data[j];
        let mut visit = |n: usize| {
            if !done[n] {
                done[n] = true;
                data[n] = v;
                queue.push_back(n);
            }
        };
        if x > 0 {
            visit(j - 1);
        }
        if x + 1 < w {
            visit(j + 1);
        }
        if y > 0 {
            visit(j - w);
        }
        if y + 1 < h {
            visit(j + w);
        }
    }
    img
}

/// An image a texture can be painted into.
///
/// Implemented for [`ImageF32`] (values as they are), [`GrayImage`] and [`RgbImage`]
/// (rounded and clamped to 0..=255).
pub trait PaintImage {
    /// Values per pixel (1 grey, 3 RGB).
    const CHANNELS: usize;
    /// Width and height in pixels.
    fn size(&self) -> (usize, usize);
    /// Sets pixel `(x, y)` (inside the image) to `value` (`CHANNELS` values).
    fn put(&mut self, x: usize, y: usize, value: &[f32]);
}

impl PaintImage for ImageF32 {
    const CHANNELS: usize = 1;
    fn size(&self) -> (usize, usize) {
        (self.width(), self.height())
    }
    fn put(&mut self, x: usize, y: usize, value: &[f32]) {
        if let (Some(d), Some(&v)) = (self.get_mut(x, y), value.first()) {
            *d = v;
        }
    }
}

impl PaintImage for GrayImage {
    const CHANNELS: usize = 1;
    fn size(&self) -> (usize, usize) {
        (self.width() as usize, self.height() as usize)
    }
    fn put(&mut self, x: usize, y: usize, value: &[f32]) {
        if let (Some(p), Some(&v)) = (
            self.get_pixel_mut_checked(x as u32, y as u32),
            value.first(),
        ) {
            p.0[0] = to_u8(v);
        }
    }
}

impl PaintImage for RgbImage {
    const CHANNELS: usize = 3;
    fn size(&self) -> (usize, usize) {
        (self.width() as usize, self.height() as usize)
    }
    fn put(&mut self, x: usize, y: usize, value: &[f32]) {
        if let (Some(p), [r, g, b, ..]) = (self.get_pixel_mut_checked(x as u32, y as u32), value) {
            p.0 = [to_u8(*r), to_u8(*g), to_u8(*b)];
        }
    }
}

/// Paints a texture (laid out on `frame`'s samples, `CHANNELS` values per sample) into
/// `out` under the target shape (pixel coordinates): every output pixel inside a target
/// triangle is mapped into the frame and the texture interpolated there (see the module
/// documentation). Pixels outside the target shape are left as they are.
///
/// Returns the number of pixels painted.
pub fn paint_texture<O: PaintImage>(
    frame: &ReferenceFrame,
    target: &Shape2,
    texture: &[f32],
    out: &mut O,
) -> Result<usize, WarpError> {
    target_points(frame, target)?;
    let ch = O::CHANNELS;
    check_texture(frame, texture, ch)?;
    let channels: Vec<ImageF32> = (0..ch)
        .map(|k| filled_channel(frame, texture, ch, k))
        .collect();
    let (w, h) = out.size();
    let tp = &target.points;
    let mut value = vec![0.0f32; ch];
    let mut painted = 0;
    for (t, rmap) in frame.triangulation.triangles.iter().zip(&frame.bary_maps) {
        if rmap.is_none() {
            continue;
        }
        let Some(tmap) = BaryMap::new(&tp[t[0]], &tp[t[1]], &tp[t[2]]) else {
            continue;
        };
        let Some((x0, x1, y0, y1)) = pixel_bounds(tp, t, w, h) else {
            continue;
        };
        let (r0, r1, r2) = (frame.shape[t[0]], frame.shape[t[1]], frame.shape[t[2]]);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let b = tmap.bary(&Vector2::new(x as f64, y as f64));
                if !is_inside(&b) {
                    continue;
                }
                let r = r0 * b[0] + r1 * b[1] + r2 * b[2];
                for (v, img) in value.iter_mut().zip(&channels) {
                    *v = img.sample(r.x, r.y);
                }
                out.put(x, y, &value);
                painted += 1;
            }
        }
    }
    Ok(painted)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::triangulation::delaunay;

    fn square_frame() -> ReferenceFrame {
        let pts = vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(9.0, 0.0),
            Vector2::new(9.0, 9.0),
            Vector2::new(0.0, 9.0),
        ];
        let tri = Triangulation::new(vec![[0, 1, 2], [0, 2, 3]]);
        ReferenceFrame::new(&Shape2::from_points(pts, Coordinates::Pixels), tri).unwrap()
    }

    #[test]
    fn frame_table() {
        let f = square_frame();
        assert_eq!((f.width(), f.height()), (10, 10));
        assert_eq!(f.num_samples(), 100);
        // Row-major scan order and the diagonal belonging to the first triangle.
        for (i, p) in f.pixels().iter().enumerate() {
            assert_eq!((p.x as usize, p.y as usize), (i % 10, i / 10));
            let expect = if p.x >= p.y { 0 } else { 1 };
            assert_eq!(p.triangle, expect, "pixel {p:?}");
            let s: f64 = p.bary.iter().sum();
            assert!((s - 1.0).abs() < 1e-12);
            assert!(p.bary.iter().all(|&b| b >= -1e-9));
        }
        // Spans cover the samples in order without gaps.
        let mut next = 0;
        for s in &f.spans {
            assert_eq!(s.start, next);
            next += s.len;
        }
        assert_eq!(next as usize, f.num_samples());
        assert_eq!(f.sample_index(3, 2), Some(23));
        assert_eq!(f.sample_index(10, 2), None);
    }

    #[test]
    fn locate_and_warp_point() {
        let f = square_frame();
        let loc = f.locate(&Vector2::new(6.0, 2.0)).unwrap();
        assert_eq!(loc.triangle, 0);
        assert!(f.locate(&Vector2::new(-1.0, 2.0)).is_none());
        let target: Vec<_> = f
            .shape()
            .iter()
            .map(|p| p * 2.0 + Vector2::new(5.0, 1.0))
            .collect();
        let q = f.warp_point(&target, &Vector2::new(6.0, 2.0)).unwrap();
        assert!((q - Vector2::new(17.0, 5.0)).norm() < 1e-12);
        let l2 = locate_point(&target, f.triangulation(), &q).unwrap();
        assert_eq!(l2.triangle, loc.triangle);
        for k in 0..3 {
            assert!((l2.bary[k] - loc.bary[k]).abs() < 1e-12);
        }
    }

    #[test]
    fn huge_coordinates_are_errors_not_panics() {
        let pts = vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(1e300, 0.0),
            Vector2::new(0.0, 1e300),
        ];
        let tri = Triangulation::new(vec![[0, 1, 2]]);
        let shape = Shape2::from_points(pts.clone(), Coordinates::Pixels);
        assert!(matches!(
            ReferenceFrame::new(&shape, tri.clone()),
            Err(WarpError::InvalidParameter(_))
        ));
        // A sane frame warped onto absurd targets: finite or clamped values, no panic.
        let f = square_frame();
        let img = ImageF32::filled(8, 8, 3.0);
        let mut out = vec![0.0; f.num_samples()];
        for scale in [1e300, -1e300, 1e-300, 0.0] {
            let target: Vec<_> = f.shape().iter().map(|p| p * scale).collect();
            let w = PiecewiseAffine::new(&f, &target).unwrap();
            w.sample(&f, &img, &mut out).unwrap();
            assert!(out.iter().all(|&v| v == 3.0), "scale {scale}");
        }
    }

    #[test]
    fn fit_into_width() {
        let pts = vec![
            Vector2::new(-1.0, -0.5),
            Vector2::new(1.0, -0.5),
            Vector2::new(0.0, 0.5),
        ];
        let shape = Shape2::from_points(pts.clone(), Coordinates::Relative);
        let f = ReferenceFrame::fit(&shape, delaunay(&pts).unwrap(), 101, 5.0).unwrap();
        assert_eq!(f.width(), 101);
        assert_eq!(f.height(), 56);
        assert_eq!(f.shape()[0], Vector2::new(5.0, 5.0));
        assert_eq!(f.shape()[1], Vector2::new(95.0, 5.0));
        assert!(ReferenceFrame::fit(&shape, delaunay(&pts).unwrap(), 10, 5.0).is_err());
        // Relative shapes are refused where pixels are expected.
        assert!(ReferenceFrame::new(&shape, delaunay(&pts).unwrap()).is_err());
    }
}
