//! Ray casting against a mesh (Möller and Trumbore, "Fast, minimum storage ray/triangle
//! intersection", 1997): the nearest triangle a ray hits, with the hit's barycentric
//! coordinates. The puppet's string picking (thesis section 11.3) is built on it.

use crate::TriMesh;
use nalgebra::Vector3;

/// A ray `origin + t * direction`, `t >= 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Start point.
    pub origin: Vector3<f64>,
    /// Direction (need not be unit length; `t` is measured in its units).
    pub direction: Vector3<f64>,
}

impl Ray {
    /// The point at parameter `t`.
    pub fn at(&self, t: f64) -> Vector3<f64> {
        self.origin + self.direction * t
    }

    /// Distance from `p` to the ray's line.
    pub fn distance_to_point(&self, p: &Vector3<f64>) -> f64 {
        let d2 = self.direction.norm_squared();
        if d2 == 0.0 {
            return (p - self.origin).norm();
        }
        let v = p - self.origin;
        (v - self.direction * (v.dot(&self.direction) / d2)).norm()
    }
}

/// Where a ray hits a mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    /// Index of the triangle hit.
    pub triangle: usize,
    /// Ray parameter of the hit point.
    pub t: f64,
    /// Barycentric coordinates of the hit point with respect to the triangle's corners.
    pub barycentric: [f64; 3],
    /// The hit point.
    pub point: Vector3<f64>,
}

impl TriMesh {
    /// The nearest triangle hit by `ray` (both faces count), or `None`.
    pub fn raycast(&self, ray: &Ray) -> Option<RayHit> {
        let mut best: Option<RayHit> = None;
        for t in 0..self.triangles.len() {
            let [a, b, c] = self.triangle_points(t);
            if let Some((tt, u, v)) = intersect(ray, &a, &b, &c)
                && best.is_none_or(|h| tt < h.t)
            {
                best = Some(RayHit {
                    triangle: t,
                    t: tt,
                    barycentric: [1.0 - u - v, u, v],
                    point: ray.at(tt),
                });
            }
        }
        best
    }
}

/// Möller–Trumbore: `(t, u, v)` of the hit, if the ray hits triangle `abc` at `t >= 0`.
fn intersect(
    ray: &Ray,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
) -> Option<(f64, f64, f64)> {
    let e1 = b - a;
    let e2 = c - a;
    let p = ray.direction.cross(&e2);
    let det = e1.dot(&p);
    let scale = e1.norm() * e2.norm() * ray.direction.norm();
    if det.abs() <= 1e-14 * scale || scale == 0.0 {
        return None;
    }
    let inv = 1.0 / det;
    let s = ray.origin - a;
    let u = s.dot(&p) * inv;
    if !(-1e-12..=1.0 + 1e-12).contains(&u) {
        return None;
    }
    let q = s.cross(&e1);
    let v = ray.direction.dot(&q) * inv;
    if v < -1e-12 || u + v > 1.0 + 1e-12 {
        return None;
    }
    let t = e2.dot(&q) * inv;
    (t >= 0.0).then_some((t, u, v))
}
