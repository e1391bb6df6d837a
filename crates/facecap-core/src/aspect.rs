//! The aspect-ratio step (thesis section 9.3) and its test (section 12.4).
//!
//! The reprojected 3D shape (millimetres) is aligned by Procrustes (similarity) to the
//! flat pseudo-3D left annotation (pixels, z = 0); its aligned z is kept (pixel scale) and x
//! and y are taken from the 2D annotation normalised by the image width and height, so the
//! training shape's x and y are exactly what was annotated and only the depth comes from
//! stereo. That rests on the assumption that the annotation's height/width ratio is the 3D
//! shape's; [`aspect_test`] checks it as the thesis's Table 12.6 does: the Mahalanobis
//! distance of each 2D shape's height/width ratio to the distribution of the 3D shapes'.

use std::fmt;

use crate::procrustes::{FitKind, align_points};
use crate::shape::{Coordinates, Shape2, Shape3};
use nalgebra::{Vector2, Vector3};

/// Errors of the aspect-ratio step.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AspectError {
    #[error("the 3D shape has {found} points, the annotation {expected}")]
    PointCount { expected: usize, found: usize },
    #[error("the annotation must be in pixels")]
    NotPixels,
    #[error("alignment failed: {0}")]
    Procrustes(String),
    #[error("{0}")]
    Shape(String),
    #[error("too few shapes: {0}")]
    TooFew(String),
}

/// The thesis's aspect-ratio step: the `.asf3d` training shape of an annotation (in
/// pixels) and its reprojected 3D points (mm, any frame).
///
/// Returns a shape in relative coordinates with the annotation's path, type and
/// connectivity and host image: x, y the annotation's divided by `width`, `height`; z the
/// aligned depth in pixels.
pub fn training_shape(
    annotation: &Shape2,
    points_mm: &[Vector3<f64>],
    width: u32,
    height: u32,
) -> Result<Shape3, AspectError> {
    if annotation.coordinates != Coordinates::Pixels {
        return Err(AspectError::NotPixels);
    }
    if annotation.len() != points_mm.len() {
        return Err(AspectError::PointCount {
            expected: annotation.len(),
            found: points_mm.len(),
        });
    }
    let pseudo: Vec<Vector3<f64>> = annotation
        .points
        .iter()
        .map(|p| Vector3::new(p.x, p.y, 0.0))
        .collect();
    let a = align_points(points_mm, &pseudo, FitKind::Similarity)
        .map_err(|e| AspectError::Procrustes(e.to_string()))?;
    let z: Vec<f64> = points_mm
        .iter()
        .map(|p| a.transform.apply_point(p).z)
        .collect();
    let lifted = annotation
        .lift(Some(&z))
        .map_err(|e| AspectError::Shape(e.to_string()))?;
    lifted
        .to_relative(width, height)
        .map_err(|e| AspectError::Shape(e.to_string()))
}

/// Height over width of the bounding box of points (x, y).
pub fn height_width_ratio(points: impl IntoIterator<Item = Vector2<f64>>) -> f64 {
    let mut lo = Vector2::repeat(f64::INFINITY);
    let mut hi = Vector2::repeat(f64::NEG_INFINITY);
    for p in points {
        lo = lo.inf(&p);
        hi = hi.sup(&p);
    }
    (hi.y - lo.y) / (hi.x - lo.x)
}

/// One row of the aspect test: a 2D shape, its ratio and its distance.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AspectRow {
    pub name: String,
    /// Height/width of the 2D annotation (pixels).
    pub ratio_2d: f64,
    /// Height/width of the same shape's 3D points (x, y in mm).
    pub ratio_3d: Option<f64>,
    /// `|ratio_2d - mean| / std` of the 3D ratios.
    pub mahalanobis: f64,
}

/// The thesis's test of the aspect-ratio assumption (section 12.4, Table 12.6).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AspectTest {
    /// Mean of the 3D shapes' height/width ratios.
    pub mean_3d: f64,
    /// Standard deviation (n - 1) of the 3D ratios.
    pub std_3d: f64,
    /// Number of 3D shapes.
    pub n_3d: usize,
    pub rows: Vec<AspectRow>,
}

impl AspectTest {
    /// The largest distance of any 2D shape.
    pub fn max_distance(&self) -> f64 {
        self.rows.iter().map(|r| r.mahalanobis).fold(0.0, f64::max)
    }
}

/// The Mahalanobis distance of each 2D shape's height/width ratio (in pixels) to the
/// distribution of the 3D shapes' ratios (x, y extent, mm). `shapes_3d` are the 3D points
/// of each shape in a camera-aligned frame (e.g. the rectified left camera's); `shapes_2d`
/// are named annotations, paired by index with `shapes_3d` where it has that many.
pub fn aspect_test(
    shapes_3d: &[Vec<Vector3<f64>>],
    shapes_2d: &[(String, Vec<Vector2<f64>>)],
) -> Result<AspectTest, AspectError> {
    if shapes_3d.len() < 2 {
        return Err(AspectError::TooFew(format!(
            "{} 3D shapes; the test needs at least 2",
            shapes_3d.len()
        )));
    }
    let r3: Vec<f64> = shapes_3d
        .iter()
        .map(|s| height_width_ratio(s.iter().map(|p| p.xy())))
        .collect();
    let n = r3.len() as f64;
    let mean = r3.iter().sum::<f64>() / n;
    let std = (r3.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let rows = shapes_2d
        .iter()
        .enumerate()
        .map(|(i, (name, pts))| {
            let ratio = height_width_ratio(pts.iter().copied());
            AspectRow {
                name: name.clone(),
                ratio_2d: ratio,
                ratio_3d: r3
                    .get(i)
                    .copied()
                    .filter(|_| shapes_3d.len() == shapes_2d.len()),
                mahalanobis: if std > 0.0 {
                    (ratio - mean).abs() / std
                } else {
                    f64::INFINITY
                },
            }
        })
        .collect();
    Ok(AspectTest {
        mean_3d: mean,
        std_3d: std,
        n_3d: shapes_3d.len(),
        rows,
    })
}

impl fmt::Display for AspectTest {
    /// A table like the thesis's Table 12.6.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "3D shapes: {}   height/width ratio mean {:.4}   std {:.4}",
            self.n_3d, self.mean_3d, self.std_3d
        )?;
        let w = self
            .rows
            .iter()
            .map(|r| r.name.len())
            .max()
            .unwrap_or(5)
            .max(5);
        writeln!(
            f,
            "{:<w$}  {:>9}  {:>9}  {:>11}",
            "shape", "2D ratio", "3D ratio", "Mahalanobis"
        )?;
        for r in &self.rows {
            let r3 = r.ratio_3d.map_or("-".to_string(), |v| format!("{v:.4}"));
            writeln!(
                f,
                "{:<w$}  {:>9.4}  {:>9}  {:>11.3}",
                r.name, r.ratio_2d, r3, r.mahalanobis
            )?;
        }
        let mean_d =
            self.rows.iter().map(|r| r.mahalanobis).sum::<f64>() / self.rows.len().max(1) as f64;
        writeln!(
            f,
            "mean distance {:.3}   max {:.3}",
            mean_d,
            self.max_distance()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn training_shape_keeps_the_annotation_and_takes_depth() {
        // A 3D shape: a bumpy grid, seen frontally at 600 mm by f = 700 px.
        let f = 700.0;
        let mut pts = Vec::new();
        let mut ann = Vec::new();
        for j in 0..5 {
            for i in 0..5 {
                let (x, y) = (-40.0 + 20.0 * i as f64, -50.0 + 25.0 * j as f64);
                let z = 600.0 - 20.0 * (-(x * x + y * y) / 2000.0f64).exp();
                pts.push(Vector3::new(x, y, z));
                ann.push(Vector2::new(320.0 + f * x / z, 240.0 + f * y / z));
            }
        }
        let a = Shape2::from_points(ann.clone(), Coordinates::Pixels);
        let s = training_shape(&a, &pts, 640, 480).unwrap();
        assert_eq!(s.coordinates, Coordinates::Relative);
        for (p, q) in s.points.iter().zip(&ann) {
            assert!((p.x * 640.0 - q.x).abs() < 1e-9 && (p.y * 480.0 - q.y).abs() < 1e-9);
        }
        // The nose (centre) is nearest: most negative z; z scaled to pixels (~ f/600).
        let z = s.z();
        let zc = z[12];
        assert!(z.iter().all(|&v| v >= zc));
        let scale = f / 600.0;
        assert!(
            ((z[0] - zc) - scale * 20.0 * (1.0 - (-(40.0f64 * 40.0 + 50.0 * 50.0) / 2000.0).exp()))
                .abs()
                < 1.0
        );
        assert!(training_shape(&a, &pts[1..], 640, 480).is_err());
    }

    #[test]
    fn aspect_test_table() {
        let s3: Vec<Vec<Vector3<f64>>> = (0..5)
            .map(|k| {
                let h = 1.3 + 0.02 * k as f64;
                vec![
                    Vector3::new(0.0, 0.0, 1.0),
                    Vector3::new(100.0, 0.0, 1.0),
                    Vector3::new(50.0, 100.0 * h, 1.0),
                ]
            })
            .collect();
        let s2 = vec![
            (
                "a".to_string(),
                vec![Vector2::new(0.0, 0.0), Vector2::new(10.0, 13.4)],
            ),
            (
                "b".to_string(),
                vec![Vector2::new(0.0, 0.0), Vector2::new(10.0, 20.0)],
            ),
        ];
        let t = aspect_test(&s3, &s2).unwrap();
        assert!((t.mean_3d - 1.34).abs() < 1e-12);
        assert!(t.rows[0].mahalanobis < 1e-9);
        assert!(t.rows[1].mahalanobis > 10.0);
        let text = t.to_string();
        assert!(
            text.contains("Mahalanobis") && text.contains("1.3400"),
            "{text}"
        );
    }
}
