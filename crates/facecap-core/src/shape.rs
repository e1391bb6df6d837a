//! Landmark shapes: points with per-point path, type bits and connectivity, and the host image.
//!
//! A [`Shape`] is generic over its dimension: [`Shape2`] for the flat annotations of
//! AAM-API `.asf` and iBUG `.pts` files, [`Shape3`] for the thesis's `.asf3d` training
//! shapes (x and y from the image, z from stereo). The same type is used end to end: the
//! shape that `stereo-annotate` writes is the shape that `aam-build` reads.
//!
//! # Coordinates
//! A shape knows whether its x and y are *relative* (divided by the host image's width
//! and height, as AAM-API stores them) or in *pixels*. Pixel coordinates put the centre
//! of the top-left pixel at (0, 0), x to the right and y down; a relative coordinate is
//! the pixel coordinate divided by the image width (x) or height (y), which is AAM-API's
//! convention. A third coordinate (z) is never normalised: in `.asf3d` it is in the same
//! pixel scale as x and y, and [`Shape::to_pixels`] and [`Shape::to_relative`] leave it as
//! it is.

use std::path::PathBuf;

use nalgebra::SVector;

/// The type bits of an AAM-API landmark (`<type>` column of `.asf`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct PointType(pub u32);

impl PointType {
    /// A point inside the object rather than on its outline.
    pub const INTERIOR: u32 = 0x1;
    /// A point placed by a tool rather than by an annotator.
    pub const ARTIFICIAL: u32 = 0x2;
    /// The point's path is open (a curve, not a closed outline).
    pub const OPEN_PATH: u32 = 0x4;
    /// The point's path outlines a hole (e.g. the inner mouth).
    pub const HOLE: u32 = 0x8;

    pub fn is_interior(self) -> bool {
        self.0 & Self::INTERIOR != 0
    }
    pub fn is_artificial(self) -> bool {
        self.0 & Self::ARTIFICIAL != 0
    }
    pub fn is_open_path(self) -> bool {
        self.0 & Self::OPEN_PATH != 0
    }
    pub fn is_hole(self) -> bool {
        self.0 & Self::HOLE != 0
    }
}

/// Everything AAM-API stores about a landmark besides its position.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PointInfo {
    /// The path (outline or curve) the point belongs to.
    pub path: u32,
    /// Type bits.
    pub point_type: PointType,
    /// Index of the previous point on the path.
    pub connects_from: usize,
    /// Index of the next point on the path.
    pub connects_to: usize,
    /// The optional `<user1> <user2> <user3>` columns.
    pub user: Option<[f64; 3]>,
}

/// Whether a shape's x and y are relative to the image size or in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coordinates {
    /// x / image width, y / image height (AAM-API `.asf`, `.asf3d`).
    Relative,
    /// Pixels, centre of the top-left pixel at (0, 0).
    Pixels,
}

/// A landmark shape of dimension `D` (2 or 3).
#[derive(Debug, Clone, PartialEq)]
pub struct Shape<const D: usize> {
    /// Landmark positions.
    pub points: Vec<SVector<f64, D>>,
    /// Per-point path, type and connectivity; same length as `points`.
    pub info: Vec<PointInfo>,
    /// Whether `points` are relative or in pixels.
    pub coordinates: Coordinates,
    /// The host image, as written in the file (relative to the file's folder).
    pub host_image: Option<PathBuf>,
}

/// A flat landmark shape.
pub type Shape2 = Shape<2>;
/// A landmark shape with depth.
pub type Shape3 = Shape<3>;

/// Errors of operations on shapes (not of reading them: see [`crate::formats`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShapeError {
    #[error("shape has {found} points, expected {expected}")]
    PointCount { expected: usize, found: usize },
    #[error("degenerate shape: {0}")]
    Degenerate(String),
    #[error("point {index} has a non-finite coordinate")]
    NonFinite { index: usize },
    #[error("image size {width}x{height} is not usable for coordinate conversion")]
    BadImageSize { width: u32, height: u32 },
    #[error("shape is in {found:?} coordinates, this operation needs {expected:?}")]
    WrongCoordinates {
        expected: Coordinates,
        found: Coordinates,
    },
}

impl<const D: usize> Shape<D> {
    /// A shape from positions alone: one closed path through all points, in order.
    pub fn from_points(points: Vec<SVector<f64, D>>, coordinates: Coordinates) -> Self {
        let n = points.len();
        let info = (0..n)
            .map(|i| PointInfo {
                path: 0,
                point_type: PointType::default(),
                connects_from: (i + n - 1) % n.max(1),
                connects_to: (i + 1) % n.max(1),
                user: None,
            })
            .collect();
        Shape {
            points,
            info,
            coordinates,
            host_image: None,
        }
    }

    /// Number of landmarks.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the shape has no landmarks.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The same shape with other positions (same info, coordinates and host image).
    ///
    /// Returns an error if the number of points differs.
    pub fn with_points(&self, points: Vec<SVector<f64, D>>) -> Result<Self, ShapeError> {
        if points.len() != self.points.len() {
            return Err(ShapeError::PointCount {
                expected: self.points.len(),
                found: points.len(),
            });
        }
        Ok(Shape {
            points,
            info: self.info.clone(),
            coordinates: self.coordinates,
            host_image: self.host_image.clone(),
        })
    }

    /// The first point with a NaN or infinite coordinate, if any.
    pub fn check_finite(&self) -> Result<(), ShapeError> {
        match self
            .points
            .iter()
            .position(|p| p.iter().any(|v| !v.is_finite()))
        {
            Some(index) => Err(ShapeError::NonFinite { index }),
            None => Ok(()),
        }
    }

    /// Centroid (mean of the points). `None` for an empty shape.
    pub fn centroid(&self) -> Option<SVector<f64, D>> {
        if self.points.is_empty() {
            return None;
        }
        let sum = self
            .points
            .iter()
            .fold(SVector::<f64, D>::zeros(), |acc, p| acc + p);
        Some(sum / self.points.len() as f64)
    }

    /// Axis-aligned bounding box as (min, max). `None` for an empty shape.
    pub fn bounds(&self) -> Option<(SVector<f64, D>, SVector<f64, D>)> {
        let first = *self.points.first()?;
        Some(
            self.points
                .iter()
                .fold((first, first), |(lo, hi), p| (lo.inf(p), hi.sup(p))),
        )
    }

    /// The positions as one flat vector `[x0, y0, (z0,) x1, y1, ...]`.
    pub fn to_vector(&self) -> nalgebra::DVector<f64> {
        nalgebra::DVector::from_iterator(
            self.points.len() * D,
            self.points.iter().flat_map(|p| p.iter().copied()),
        )
    }

    /// The same shape with positions taken from a flat vector laid out as [`Shape::to_vector`].
    pub fn with_vector(&self, v: &nalgebra::DVector<f64>) -> Result<Self, ShapeError> {
        if v.len() != self.points.len() * D {
            return Err(ShapeError::PointCount {
                expected: self.points.len(),
                found: v.len() / D,
            });
        }
        let points = (0..self.points.len())
            .map(|i| SVector::<f64, D>::from_fn(|k, _| v[i * D + k]))
            .collect();
        self.with_points(points)
    }

    fn check_image_size(width: u32, height: u32) -> Result<(), ShapeError> {
        if width == 0 || height == 0 {
            return Err(ShapeError::BadImageSize { width, height });
        }
        Ok(())
    }

    /// Converts relative coordinates to pixels for an image of the given size.
    ///
    /// x is multiplied by `width`, y by `height`; any further coordinate is left as it is.
    /// A shape already in pixels is returned unchanged.
    pub fn to_pixels(&self, width: u32, height: u32) -> Result<Self, ShapeError> {
        self.converted(width, height, Coordinates::Pixels, |v, size| v * size)
    }

    /// Converts pixel coordinates to relative ones for an image of the given size.
    ///
    /// The inverse of [`Shape::to_pixels`]. A relative shape is returned unchanged.
    pub fn to_relative(&self, width: u32, height: u32) -> Result<Self, ShapeError> {
        self.converted(width, height, Coordinates::Relative, |v, size| v / size)
    }

    /// The shape in coordinates `to`, x mapped by `op` with `width`, y with `height`; a
    /// shape already in `to` is returned unchanged.
    fn converted(
        &self,
        width: u32,
        height: u32,
        to: Coordinates,
        op: fn(f64, f64) -> f64,
    ) -> Result<Self, ShapeError> {
        Self::check_image_size(width, height)?;
        if self.coordinates == to {
            return Ok(self.clone());
        }
        let mut out = self.clone();
        for p in &mut out.points {
            p[0] = op(p[0], width as f64);
            p[1] = op(p[1], height as f64);
        }
        out.coordinates = to;
        Ok(out)
    }
}

impl Shape2 {
    /// The flat shape as a 3D shape with the given depths (or zero depth).
    pub fn lift(&self, z: Option<&[f64]>) -> Result<Shape3, ShapeError> {
        if let Some(z) = z
            && z.len() != self.len()
        {
            return Err(ShapeError::PointCount {
                expected: self.len(),
                found: z.len(),
            });
        }
        let points = self
            .points
            .iter()
            .enumerate()
            .map(|(i, p)| SVector::<f64, 3>::new(p[0], p[1], z.map_or(0.0, |z| z[i])))
            .collect();
        Ok(Shape3 {
            points,
            info: self.info.clone(),
            coordinates: self.coordinates,
            host_image: self.host_image.clone(),
        })
    }
}

impl Shape3 {
    /// The projection onto the image plane (x and y), dropping z.
    pub fn xy(&self) -> Shape2 {
        Shape2 {
            points: self
                .points
                .iter()
                .map(|p| SVector::<f64, 2>::new(p[0], p[1]))
                .collect(),
            info: self.info.clone(),
            coordinates: self.coordinates,
            host_image: self.host_image.clone(),
        }
    }

    /// The depths (z) of the points.
    pub fn z(&self) -> Vec<f64> {
        self.points.iter().map(|p| p[2]).collect()
    }
}

/// The left-right correspondence of a roughly symmetric landmark set: `mirror[i]` is
/// the landmark that lands where landmark `i` goes when the shape is mirrored about its
/// axis of symmetry (a point on the axis is its own partner). `points` is a mean shape in
/// image orientation (faces upright); the axis is found from the shape: first the
/// vertical line through the centroid, then the line that best bisects the pairs found,
/// and the pairs again.
///
/// Fails with [`ShapeError::Degenerate`] when the nearest mirrored neighbours do not pair
/// every point with exactly one partner (`mirror[mirror[i]] == i`), or a pair misses its
/// mirror position by more than `tolerance` times the shape's width.
pub fn mirror_correspondence(
    points: &[SVector<f64, 2>],
    tolerance: f64,
) -> Result<Vec<usize>, ShapeError> {
    let n = points.len();
    if n < 2
        || points
            .iter()
            .any(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(ShapeError::Degenerate(
            "mirroring needs at least two finite points".into(),
        ));
    }
    let (lo, hi) = points
        .iter()
        .fold((points[0], points[0]), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    let width = hi[0] - lo[0];
    if width.is_nan() || width <= 0.0 {
        return Err(ShapeError::Degenerate("the shape has no width".into()));
    }
    let centroid = points.iter().sum::<SVector<f64, 2>>() / n as f64;
    // The axis: a point on it and its unit normal (first the vertical line).
    let mut origin = centroid;
    let mut normal = SVector::<f64, 2>::new(1.0, 0.0);
    let reflect = |p: &SVector<f64, 2>, o: &SVector<f64, 2>, nrm: &SVector<f64, 2>| {
        p - nrm * (2.0 * (p - o).dot(nrm))
    };
    let mut mirror = vec![0usize; n];
    for round in 0..3 {
        for (i, p) in points.iter().enumerate() {
            let q = reflect(p, &origin, &normal);
            mirror[i] = (0..n)
                .min_by(|&a, &b| {
                    (points[a] - q)
                        .norm_squared()
                        .total_cmp(&(points[b] - q).norm_squared())
                })
                .unwrap_or(i);
        }
        if let Some(i) = (0..n).find(|&i| mirror[mirror[i]] != i) {
            return Err(ShapeError::Degenerate(format!(
                "point {i} and its mirror partner {} do not pair up (the landmarks are not left-right symmetric)",
                mirror[i]
            )));
        }
        if round == 2 {
            break;
        }
        // Refit the axis: the mean of the pair midpoints, normal along the mean of the
        // pair differences (oriented alike).
        let mut mid = SVector::<f64, 2>::zeros();
        let mut dir = SVector::<f64, 2>::zeros();
        for i in 0..n {
            let j = mirror[i];
            mid += (points[i] + points[j]) * 0.5;
            let d = points[i] - points[j];
            dir += if d.dot(&normal) >= 0.0 { d } else { -d };
        }
        origin = mid / n as f64;
        if dir.norm() > 1e-12 * width {
            normal = dir.normalize();
        }
    }
    for i in 0..n {
        let miss = (reflect(&points[i], &origin, &normal) - points[mirror[i]]).norm();
        if miss > tolerance * width {
            return Err(ShapeError::Degenerate(format!(
                "point {i}'s mirror partner {} is {:.1}% of the shape width from its mirror position (the landmarks are not left-right symmetric)",
                mirror[i],
                100.0 * miss / width
            )));
        }
    }
    Ok(mirror)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn mirror_correspondence_of_a_tilted_symmetric_shape() {
        // A symmetric "face": eye corners, a nose on the axis, mouth corners; rotated by
        // 6 degrees and shifted, with a little noise.
        let base = [
            (-3.0, -2.0),
            (-1.0, -2.1),
            (1.0, -2.1),
            (3.0, -2.0),
            (0.0, 0.0),
            (-1.5, 2.0),
            (1.5, 2.0),
            (0.0, 2.6),
        ];
        let (c, s) = (6f64.to_radians().cos(), 6f64.to_radians().sin());
        let pts: Vec<Vector2<f64>> = base
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| {
                let e = 0.01 * ((i * 7 % 5) as f64 - 2.0);
                Vector2::new(100.0 + c * x - s * y + e, 50.0 + s * x + c * y - e)
            })
            .collect();
        let m = mirror_correspondence(&pts, 0.05).unwrap();
        assert_eq!(m, vec![3, 2, 1, 0, 4, 6, 5, 7]);
        // An asymmetric set is refused.
        let mut bad = pts.clone();
        bad.push(Vector2::new(103.5, 47.0));
        let e = mirror_correspondence(&bad, 0.05).unwrap_err();
        assert!(e.to_string().contains("not left-right symmetric"), "{e}");
    }

    #[test]
    fn relative_pixel_round_trip() {
        let s = Shape2::from_points(
            vec![Vector2::new(0.25, 0.5), Vector2::new(0.75, 0.1)],
            Coordinates::Relative,
        );
        let px = s.to_pixels(640, 480).unwrap();
        assert_eq!(px.points[0], Vector2::new(160.0, 240.0));
        assert_eq!(px.points[1], Vector2::new(480.0, 48.0));
        let back = px.to_relative(640, 480).unwrap();
        for (a, b) in back.points.iter().zip(&s.points) {
            assert!((a - b).norm() < 1e-15);
        }
        assert!(s.to_pixels(0, 10).is_err());
    }

    #[test]
    fn z_is_not_normalised() {
        let s = Shape2::from_points(vec![Vector2::new(0.5, 0.5)], Coordinates::Relative)
            .lift(Some(&[12.0]))
            .unwrap();
        let px = s.to_pixels(100, 200).unwrap();
        assert_eq!(px.points[0], nalgebra::Vector3::new(50.0, 100.0, 12.0));
    }

    #[test]
    fn from_points_is_one_closed_path() {
        let s = Shape2::from_points(vec![Vector2::zeros(); 3], Coordinates::Pixels);
        assert_eq!(s.info[0].connects_from, 2);
        assert_eq!(s.info[2].connects_to, 0);
    }

    #[test]
    fn vector_round_trip_and_non_finite() {
        let mut s = Shape2::from_points(
            vec![Vector2::new(1.0, 2.0), Vector2::new(3.0, 4.0)],
            Coordinates::Pixels,
        );
        let v = s.to_vector();
        assert_eq!(v.as_slice(), &[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.with_vector(&v).unwrap(), s);
        s.points[1][0] = f64::NAN;
        assert_eq!(s.check_finite(), Err(ShapeError::NonFinite { index: 1 }));
    }
}
