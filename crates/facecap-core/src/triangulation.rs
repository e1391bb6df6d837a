//! Triangle meshes over the landmarks of a shape.
//!
//! A piecewise-affine warp (see [`crate::warp`]) needs the landmarks of a shape to be cut
//! into triangles; every training shape and every fitted shape uses the same triangles,
//! so the mesh is a list of index triples into the shape's points, a [`Triangulation`].
//!
//! The mesh usually comes from one of two places:
//!
//! * a Delaunay triangulation of the reference (mean) shape, computed here with the
//!   `spade` crate ([`delaunay`]). As in Stegmann's AAM-API, the Delaunay mesh covers the
//!   convex hull of the points; triangles that fall into concavities or holes of the
//!   object (the inside of the mouth, the gap between an eyebrow and an eye) can be
//!   dropped again with [`Triangulation::retain`], [`Triangulation::retain_inside`] or
//!   [`Triangulation::remove_holes`];
//! * a text file with one triangle per line, three whitespace-separated 0-based point
//!   indices (the format of the IMM/ICAAM `triangulation.txt`), read by
//!   [`read_triangulation`] and written by [`write_triangulation`].
//!
//! # Orientation
//! Triangles produced by [`delaunay`] are *positively oriented on the raw coordinates*:
//! for a triangle `[a, b, c]` the cross product `(b - a) × (c - a)` is positive when
//! computed on the numbers `(x, y)` as they are stored. In image coordinates (y pointing
//! down) such a triangle runs **clockwise on screen**; in a y-up plot it runs
//! counter-clockwise. [`Triangulation::orient`] brings a mesh read from a file into the
//! same orientation. The warp does not depend on the orientation; it is fixed so that
//! meshes are comparable and so that signed areas mean something (a fitted shape whose
//! triangle has flipped sign has folded over).

use std::path::Path;

use nalgebra::Vector2;
use spade::{DelaunayTriangulation, HasPosition, Point2, Triangulation as _};

use crate::fsutil::{FileError, LineError};
use crate::shape::Shape2;

/// Errors of building, reading or checking a triangulation.
#[derive(Debug, thiserror::Error)]
pub enum TriangulationError {
    /// A point has a NaN or infinite coordinate.
    #[error("point {index} has a non-finite coordinate")]
    NonFinite {
        /// Index of the offending point.
        index: usize,
    },
    /// Two points are at the same position, so one of them would not be a mesh vertex.
    #[error("point {index} duplicates point {first}")]
    Duplicate {
        /// Index of the later point.
        index: usize,
        /// Index of the earlier point at the same position.
        first: usize,
    },
    /// Fewer than three points, or all points on one line: there is no triangle.
    #[error("no triangles: {0}")]
    NoTriangles(String),
    /// The Delaunay library refused a coordinate (too large, or too close to zero).
    #[error("point {index} cannot be triangulated: {message}")]
    Coordinate {
        /// Index of the offending point.
        index: usize,
        /// What the Delaunay library said.
        message: String,
    },
    /// A triangle refers to a point that does not exist.
    #[error("triangle {triangle} uses point {index}, but there are only {count} points")]
    IndexOutOfRange {
        /// Index of the triangle in the mesh.
        triangle: usize,
        /// The offending point index.
        index: usize,
        /// The number of points.
        count: usize,
    },
    /// A triangle uses the same point twice.
    #[error("triangle {triangle} uses point {index} twice")]
    RepeatedIndex {
        /// Index of the triangle in the mesh.
        triangle: usize,
        /// The repeated point index.
        index: usize,
    },
    /// A triangulation file could not be read or written.
    #[error(transparent)]
    Io(#[from] FileError),
    /// A line of a triangulation file is malformed or refers to a missing point (the file
    /// is `<string>` when parsed from text).
    #[error(transparent)]
    Parse(#[from] LineError),
}

/// A triangle mesh over the points of a shape: index triples into the points.
#[derive(Debug, Clone, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct Triangulation {
    /// The triangles, each as three point indices.
    pub triangles: Vec<[usize; 3]>,
}

/// The signed doubled area of a triangle, `(b - a) × (c - a)`, on the raw coordinates.
///
/// Positive for the orientation [`delaunay`] produces (see the module documentation).
pub fn signed_area2(a: &Vector2<f64>, b: &Vector2<f64>, c: &Vector2<f64>) -> f64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

/// Whether `p` lies inside the closed polygon `polygon` (even-odd rule).
///
/// Points exactly on the outline may go either way.
pub fn point_in_polygon(p: &Vector2<f64>, polygon: &[Vector2<f64>]) -> bool {
    let n = polygon.len();
    if n < 3 {
        return false;
    }
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (&polygon[i], &polygon[j]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

impl Triangulation {
    /// A mesh from a list of triangles.
    pub fn new(triangles: Vec<[usize; 3]>) -> Self {
        Triangulation { triangles }
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// True when there are no triangles.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Checks that every index is below `point_count` and no triangle repeats a point.
    pub fn validate(&self, point_count: usize) -> Result<(), TriangulationError> {
        for (t, tri) in self.triangles.iter().enumerate() {
            for (k, &i) in tri.iter().enumerate() {
                if i >= point_count {
                    return Err(TriangulationError::IndexOutOfRange {
                        triangle: t,
                        index: i,
                        count: point_count,
                    });
                }
                if tri[..k].contains(&i) {
                    return Err(TriangulationError::RepeatedIndex {
                        triangle: t,
                        index: i,
                    });
                }
            }
        }
        Ok(())
    }

    /// Keeps only the triangles for which `keep(index, triangle)` is true.
    pub fn retain<F>(&mut self, mut keep: F)
    where
        F: FnMut(usize, &[usize; 3]) -> bool,
    {
        let mut index = 0;
        self.triangles.retain(|t| {
            let k = keep(index, t);
            index += 1;
            k
        });
    }

    /// The centroids of the triangles over `points`.
    ///
    /// Fails if an index is out of range.
    pub fn centroids(
        &self,
        points: &[Vector2<f64>],
    ) -> Result<Vec<Vector2<f64>>, TriangulationError> {
        self.validate(points.len())?;
        Ok(self
            .triangles
            .iter()
            .map(|t| (points[t[0]] + points[t[1]] + points[t[2]]) / 3.0)
            .collect())
    }

    /// Keeps only the triangles whose centroid lies inside the closed polygon through
    /// `points[outline[0]], points[outline[1]], ...` (for example the outer contour of
    /// a concave object).
    pub fn retain_inside(
        &mut self,
        points: &[Vector2<f64>],
        outline: &[usize],
    ) -> Result<(), TriangulationError> {
        let polygon = polygon_of(points, outline)?;
        let centroids = self.centroids(points)?;
        self.retain(|i, _| point_in_polygon(&centroids[i], &polygon));
        Ok(())
    }

    /// Removes the triangles whose centroid lies inside a hole of the shape: a closed
    /// path (no [`crate::PointType::OPEN_PATH`] bit) whose points carry the
    /// [`crate::PointType::HOLE`] bit, such as the inner outline of the lips.
    ///
    /// A path's polygon follows the points' `connects_to` links (index order where the
    /// links do not form one loop through the path). Returns the number of triangles
    /// removed.
    pub fn remove_holes(&mut self, shape: &Shape2) -> Result<usize, TriangulationError> {
        let holes: Vec<Vec<Vector2<f64>>> = shape_paths(shape)
            .into_iter()
            .filter(|p| p.closed && p.hole && p.indices.len() >= 3)
            .map(|p| polygon_of(&shape.points, &p.indices))
            .collect::<Result<_, _>>()?;
        let centroids = self.centroids(&shape.points)?;
        let before = self.len();
        self.retain(|i, _| !holes.iter().any(|h| point_in_polygon(&centroids[i], h)));
        Ok(before - self.len())
    }

    /// Reorders the corners of every triangle so that its signed area over `points` is
    /// positive (see the module documentation). Zero-area triangles are left as they are.
    pub fn orient(&mut self, points: &[Vector2<f64>]) -> Result<(), TriangulationError> {
        self.validate(points.len())?;
        for t in &mut self.triangles {
            if signed_area2(&points[t[0]], &points[t[1]], &points[t[2]]) < 0.0 {
                t.swap(1, 2);
            }
        }
        Ok(())
    }

    /// The mesh as text: one triangle per line, three space-separated indices.
    pub fn to_text(&self) -> String {
        let mut s = String::with_capacity(self.triangles.len() * 12);
        for t in &self.triangles {
            s.push_str(&format!("{} {} {}\n", t[0], t[1], t[2]));
        }
        s
    }
}

struct PathInfo {
    indices: Vec<usize>,
    closed: bool,
    hole: bool,
}

/// The paths of a shape, in order of first appearance, with their points in index order.
fn shape_paths(shape: &Shape2) -> Vec<PathInfo> {
    let mut paths: Vec<(u32, PathInfo)> = Vec::new();
    for (i, info) in shape.info.iter().enumerate().take(shape.points.len()) {
        let pos = match paths.iter().position(|(id, _)| *id == info.path) {
            Some(p) => p,
            None => {
                paths.push((
                    info.path,
                    PathInfo {
                        indices: Vec::new(),
                        closed: true,
                        hole: false,
                    },
                ));
                paths.len() - 1
            }
        };
        let p = &mut paths[pos].1;
        p.indices.push(i);
        p.closed &= !info.point_type.is_open_path();
        p.hole |= info.point_type.is_hole();
    }
    for (_, p) in &mut paths {
        p.indices = chain_order(shape, &p.indices);
    }
    paths.into_iter().map(|(_, p)| p).collect()
}

/// The points of one path in the order of their `connects_to` links, starting at the
/// first; index order if the links do not run once through all of the path's points.
fn chain_order(shape: &Shape2, indices: &[usize]) -> Vec<usize> {
    let Some(&first) = indices.first() else {
        return Vec::new();
    };
    let mut order = Vec::with_capacity(indices.len());
    let mut i = first;
    while order.len() < indices.len() {
        if !indices.contains(&i) || order.contains(&i) {
            return indices.to_vec();
        }
        order.push(i);
        match shape.info.get(i) {
            Some(info) => i = info.connects_to,
            None => return indices.to_vec(),
        }
    }
    order
}

fn polygon_of(
    points: &[Vector2<f64>],
    outline: &[usize],
) -> Result<Vec<Vector2<f64>>, TriangulationError> {
    outline
        .iter()
        .map(|&i| {
            points
                .get(i)
                .copied()
                .ok_or(TriangulationError::IndexOutOfRange {
                    triangle: 0,
                    index: i,
                    count: points.len(),
                })
        })
        .collect()
}

/// A point handed to spade together with its index in the caller's slice.
struct Indexed {
    position: Point2<f64>,
    index: usize,
}

impl HasPosition for Indexed {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.position
    }
}

/// The Delaunay triangulation of `points` (covering their convex hull).
///
/// Triangles are positively oriented on the raw coordinates (see the module
/// documentation) and listed in spade's face order. Fails on a NaN or infinite
/// coordinate, on two points at the same position (the second would silently not be a
/// vertex) and when there is no triangle (fewer than three points, or all collinear).
pub fn delaunay(points: &[Vector2<f64>]) -> Result<Triangulation, TriangulationError> {
    if let Some(index) = points
        .iter()
        .position(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(TriangulationError::NonFinite { index });
    }
    let mut dt: DelaunayTriangulation<Indexed> = DelaunayTriangulation::new();
    for (index, p) in points.iter().enumerate() {
        let before = dt.num_vertices();
        let handle = dt
            .insert(Indexed {
                position: Point2::new(p.x, p.y),
                index,
            })
            .map_err(|e| TriangulationError::Coordinate {
                index,
                message: format!("{e:?}"),
            })?;
        if dt.num_vertices() == before {
            // spade replaced the vertex already at this position; find out which one it
            // was from the caller's points (the stored data is now the new point).
            let first = points[..index]
                .iter()
                .position(|q| q == p)
                .unwrap_or(dt.vertex(handle).data().index);
            return Err(TriangulationError::Duplicate { index, first });
        }
    }
    let mut triangles = Vec::with_capacity(dt.num_inner_faces());
    for face in dt.inner_faces() {
        let v = face.vertices();
        let t = [v[0].data().index, v[1].data().index, v[2].data().index];
        let (a, b, c) = (&points[t[0]], &points[t[1]], &points[t[2]]);
        let area = signed_area2(a, b, c);
        if area > 0.0 {
            triangles.push(t);
        } else if area < 0.0 {
            triangles.push([t[0], t[2], t[1]]);
        }
    }
    if triangles.is_empty() {
        return Err(TriangulationError::NoTriangles(format!(
            "{} points, none spanning an area",
            points.len()
        )));
    }
    Ok(Triangulation { triangles })
}

/// The Delaunay triangulation of a shape's points with its holes removed
/// ([`delaunay`] followed by [`Triangulation::remove_holes`]).
pub fn delaunay_shape(shape: &Shape2) -> Result<Triangulation, TriangulationError> {
    let mut t = delaunay(&shape.points)?;
    t.remove_holes(shape)?;
    Ok(t)
}

/// Parses a triangulation from text: one triangle per line, three whitespace-separated
/// 0-based point indices. Blank lines and lines starting with `#` are skipped.
///
/// `file` is only used to name the source in errors. A triangle given twice is an error.
/// With `point_count`, every index is checked against it (an error names the line) and
/// every point must be in some triangle.
pub fn parse_triangulation(
    text: &str,
    file: &Path,
    point_count: Option<usize>,
) -> Result<Triangulation, TriangulationError> {
    let mut triangles = Vec::new();
    let mut seen = std::collections::HashMap::new();
    for (n, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let err = |message: String| {
            TriangulationError::Parse(LineError {
                path: file.to_path_buf(),
                line: n + 1,
                message,
            })
        };
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.len() != 3 {
            return Err(err(format!(
                "expected 3 point indices, found {} fields",
                fields.len()
            )));
        }
        let mut t = [0usize; 3];
        for (k, f) in fields.iter().enumerate() {
            t[k] = f
                .parse::<usize>()
                .map_err(|_| err(format!("`{f}` is not a point index")))?;
            if let Some(count) = point_count.filter(|&count| t[k] >= count) {
                return Err(err(format!(
                    "point index {} out of range ({count} points)",
                    t[k]
                )));
            }
            if t[..k].contains(&t[k]) {
                return Err(err(format!("point index {} used twice", t[k])));
            }
        }
        let mut key = t;
        key.sort_unstable();
        if let Some(first) = seen.insert(key, n + 1) {
            return Err(err(format!(
                "triangle {} {} {} is given twice (first on line {first})",
                t[0], t[1], t[2]
            )));
        }
        triangles.push(t);
    }
    // Every point in some triangle: a point outside all of them has no texture and no
    // place in the warp (a 58-point triangulation for 73-point shapes left 15 so).
    if let Some(count) = point_count {
        let mut used = vec![false; count];
        for t in &triangles {
            for &i in t {
                used[i] = true;
            }
        }
        let unused: Vec<String> = (0..count)
            .filter(|&i| !used[i])
            .map(|i| i.to_string())
            .collect();
        if !unused.is_empty() {
            return Err(TriangulationError::Parse(LineError {
                path: file.to_path_buf(),
                line: text.lines().count().max(1),
                message: format!(
                    "{} of the {count} points are in no triangle: {}{} (a triangulation of other shapes, or a file cut short?)",
                    unused.len(),
                    unused
                        .iter()
                        .take(10)
                        .cloned()
                        .collect::<Vec<_>>()
                        .join(", "),
                    if unused.len() > 10 { ", ..." } else { "" }
                ),
            }));
        }
    }
    Ok(Triangulation { triangles })
}

/// Reads a triangulation file (see [`parse_triangulation`] for the format).
pub fn read_triangulation(
    path: &Path,
    point_count: Option<usize>,
) -> Result<Triangulation, TriangulationError> {
    let text = crate::fsutil::read_to_string(path)?;
    parse_triangulation(&text, path, point_count)
}

/// Writes a triangulation file atomically, in the format [`read_triangulation`] reads.
pub fn write_triangulation(path: &Path, tri: &Triangulation) -> Result<(), TriangulationError> {
    crate::fsutil::write_atomic(path, tri.to_text().as_bytes()).map_err(FileError::at(path))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::{Coordinates, PointType};

    fn grid(n: usize) -> Vec<Vector2<f64>> {
        let mut v = Vec::new();
        for y in 0..n {
            for x in 0..n {
                v.push(Vector2::new(x as f64 * 10.0, y as f64 * 10.0));
            }
        }
        v
    }

    #[test]
    fn grid_triangle_count_and_orientation() {
        for n in [2usize, 3, 5, 8] {
            let pts = grid(n);
            let t = delaunay(&pts).unwrap();
            assert_eq!(t.len(), 2 * (n - 1) * (n - 1), "n = {n}");
            t.validate(pts.len()).unwrap();
            let mut area = 0.0;
            for tri in &t.triangles {
                let a = signed_area2(&pts[tri[0]], &pts[tri[1]], &pts[tri[2]]);
                assert!(a > 0.0, "triangle {tri:?} not positively oriented");
                area += a / 2.0;
            }
            let side = (n - 1) as f64 * 10.0;
            assert!((area - side * side).abs() < 1e-9);
        }
    }

    #[test]
    fn indices_follow_insertion_order() {
        // A triangle given in clockwise (raw) order comes back as the same three points.
        let pts = vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(0.0, 1.0),
            Vector2::new(1.0, 0.0),
            Vector2::new(5.0, 5.0),
        ];
        let t = delaunay(&pts).unwrap();
        assert_eq!(t.len(), 2);
        let mut used: Vec<usize> = t.triangles.iter().flatten().copied().collect();
        used.sort();
        used.dedup();
        assert_eq!(used, vec![0, 1, 2, 3]);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mut pts = grid(3);
        pts[4].x = f64::NAN;
        assert!(matches!(
            delaunay(&pts),
            Err(TriangulationError::NonFinite { index: 4 })
        ));
        let mut pts = grid(3);
        pts[7] = pts[2];
        assert!(matches!(
            delaunay(&pts),
            Err(TriangulationError::Duplicate { index: 7, first: 2 })
        ));
        let line: Vec<_> = (0..5)
            .map(|i| Vector2::new(i as f64, 2.0 * i as f64))
            .collect();
        assert!(matches!(
            delaunay(&line),
            Err(TriangulationError::NoTriangles(_))
        ));
        assert!(delaunay(&[]).is_err());
    }

    #[test]
    fn parse_errors_name_file_and_line() {
        let f = Path::new("tri.txt");
        let t = parse_triangulation("0 1 2\n\n# c\n2 3 1\n", f, Some(4)).unwrap();
        assert_eq!(t.triangles, vec![[0, 1, 2], [2, 3, 1]]);
        let e = parse_triangulation("0 1 2\n1 2 9\n", f, Some(4)).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("tri.txt:2"), "{msg}");
        assert!(msg.contains('9'), "{msg}");
        let e = parse_triangulation("0 1\n", f, None).unwrap_err();
        assert!(e.to_string().starts_with("tri.txt:1"));
        let e = parse_triangulation("0 1 x\n", f, None).unwrap_err();
        assert!(e.to_string().contains("`x`"));
        assert!(parse_triangulation("1 1 2\n", f, None).is_err());
        // A triangle twice (in any order), and points in no triangle (a triangulation of
        // fewer points, or a file cut short), were taken.
        let e = parse_triangulation("0 1 2\n2 3 1\n1 0 2\n", f, None).unwrap_err();
        assert!(
            e.to_string().contains("tri.txt:3") && e.to_string().contains("first on line 1"),
            "{e}"
        );
        let e = parse_triangulation("0 1 2\n2 3 1\n", f, Some(7)).unwrap_err();
        assert!(
            e.to_string()
                .contains("3 of the 7 points are in no triangle: 4, 5, 6"),
            "{e}"
        );
        let e = read_triangulation(Path::new("/nonexistent/tri.txt"), None).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/tri.txt"));
    }

    #[test]
    fn write_read_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.txt");
        let t = delaunay(&grid(4)).unwrap();
        write_triangulation(&path, &t).unwrap();
        let back = read_triangulation(&path, Some(16)).unwrap();
        assert_eq!(back, t);
        assert!(read_triangulation(&path, Some(15)).is_err());
    }

    #[test]
    fn reads_icaam_triangulation() {
        let Some(path) = crate::shared::shared_path("icaam-cootes/triangulation.txt") else {
            return;
        };
        // The Cootes/ICAAM face annotations have 58 points.
        let t = read_triangulation(&path, Some(58)).unwrap();
        assert_eq!(t.len(), 93);
        let max = t.triangles.iter().flatten().max().copied().unwrap();
        assert_eq!(max, 57);
        assert!(read_triangulation(&path, Some(57)).is_err());
    }

    #[test]
    fn orient_retain_and_holes() {
        let pts = grid(3);
        let mut t = delaunay(&pts).unwrap();
        // Flip every triangle, then orient back.
        for tri in &mut t.triangles {
            tri.swap(0, 1);
        }
        t.orient(&pts).unwrap();
        for tri in &t.triangles {
            assert!(signed_area2(&pts[tri[0]], &pts[tri[1]], &pts[tri[2]]) > 0.0);
        }
        // Keep only the left column of cells: outline (0,0)-(10,0)-(10,20)-(0,20).
        let mut left = t.clone();
        left.retain_inside(&pts, &[0, 1, 7, 6]).unwrap();
        assert_eq!(left.len(), 4);
        let mut none = t.clone();
        none.retain(|_, _| false);
        assert!(none.is_empty());

        // A square ring: outer 4x4 grid corners, hole = centre cell of a 4x4 grid.
        let pts = grid(4);
        let mut shape = Shape2::from_points(pts.clone(), Coordinates::Pixels);
        let hole = [5usize, 6, 10, 9];
        for (k, &i) in hole.iter().enumerate() {
            shape.info[i].path = 1;
            shape.info[i].point_type = PointType(PointType::HOLE);
            shape.info[i].connects_to = hole[(k + 1) % 4];
        }
        let t = delaunay_shape(&shape).unwrap();
        assert_eq!(t.len(), 18 - 2);
        let c = Vector2::new(15.0, 15.0);
        for tri in &t.triangles {
            let cen = (pts[tri[0]] + pts[tri[1]] + pts[tri[2]]) / 3.0;
            assert!((cen - c).norm() > 5.0);
        }
    }
}
