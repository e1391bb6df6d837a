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
            try_triangle(self, ray, t, &mut best);
        }
        best
    }
}

/// Tests triangle `t` and keeps it in `best` when it is nearer (ties: the lower index).
fn try_triangle(mesh: &TriMesh, ray: &Ray, t: usize, best: &mut Option<RayHit>) {
    let [a, b, c] = mesh.triangle_points(t);
    if let Some((tt, u, v)) = intersect(ray, &a, &b, &c)
        && best.is_none_or(|h| tt < h.t || (tt == h.t && t < h.triangle))
    {
        *best = Some(RayHit {
            triangle: t,
            t: tt,
            barycentric: [1.0 - u - v, u, v],
            point: ray.at(tt),
        });
    }
}

/// A bounding-volume hierarchy over a mesh's triangles, for casting many rays: the
/// same answer as [`TriMesh::raycast`] (the nearest hit; ties by the lower triangle
/// index), visiting only the boxes the ray passes through. Built by splitting the
/// triangles at the median of their centres along each box's longest axis, down to 4
/// triangles a leaf. For the mesh it was built from (positions and triangles as then).
#[derive(Debug, Clone)]
pub struct Bvh {
    /// Nodes: a box and either two children or a range of `order`.
    nodes: Vec<BvhNode>,
    /// Triangle indices, leaves' ranges into it.
    order: Vec<usize>,
}

#[derive(Debug, Clone, Copy)]
struct BvhNode {
    min: Vector3<f64>,
    max: Vector3<f64>,
    /// Leaf: `order[start..start + count]`; inner (`count == 0`): children `start`,
    /// `start + 1`.
    start: usize,
    count: usize,
}

impl Bvh {
    /// The hierarchy of `mesh`'s triangles.
    pub fn build(mesh: &TriMesh) -> Bvh {
        let n = mesh.triangles.len();
        let boxes: Vec<(Vector3<f64>, Vector3<f64>)> = (0..n)
            .map(|t| {
                let [a, b, c] = mesh.triangle_points(t);
                (a.inf(&b).inf(&c), a.sup(&b).sup(&c))
            })
            .collect();
        let mut order: Vec<usize> = (0..n).collect();
        let mut nodes = vec![BvhNode {
            min: Vector3::zeros(),
            max: Vector3::zeros(),
            start: 0,
            count: n,
        }];
        // (node, range of order) to split.
        let mut todo = vec![(0usize, 0usize, n)];
        while let Some((node, lo, hi)) = todo.pop() {
            let (mut bmin, mut bmax) = (
                Vector3::repeat(f64::INFINITY),
                Vector3::repeat(f64::NEG_INFINITY),
            );
            for &t in &order[lo..hi] {
                bmin = bmin.inf(&boxes[t].0);
                bmax = bmax.sup(&boxes[t].1);
            }
            nodes[node].min = bmin;
            nodes[node].max = bmax;
            if hi - lo <= 4 {
                nodes[node].start = lo;
                nodes[node].count = hi - lo;
                continue;
            }
            let ext = bmax - bmin;
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            let mid = lo + (hi - lo) / 2;
            let centre = |t: usize| boxes[t].0[axis] + boxes[t].1[axis];
            order[lo..hi]
                .select_nth_unstable_by(mid - lo, |&a, &b| centre(a).total_cmp(&centre(b)));
            let left = nodes.len();
            nodes.push(BvhNode {
                min: bmin,
                max: bmax,
                start: 0,
                count: 0,
            });
            nodes.push(BvhNode {
                min: bmin,
                max: bmax,
                start: 0,
                count: 0,
            });
            nodes[node].start = left;
            nodes[node].count = 0;
            todo.push((left, lo, mid));
            todo.push((left + 1, mid, hi));
        }
        Bvh { nodes, order }
    }

    /// The nearest triangle of `mesh` hit by `ray`, as [`TriMesh::raycast`].
    pub fn raycast(&self, mesh: &TriMesh, ray: &Ray) -> Option<RayHit> {
        if self.order.is_empty() {
            return None;
        }
        let inv = ray.direction.map(|d| 1.0 / d);
        // The ray's parameter range inside a box (slab test), if it meets the box.
        let enter = |n: &BvhNode| -> Option<f64> {
            let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
            for k in 0..3 {
                if ray.direction[k] == 0.0 {
                    // Parallel to the slab: inside it (its faces included) or never.
                    if ray.origin[k] < n.min[k] || ray.origin[k] > n.max[k] {
                        return None;
                    }
                    continue;
                }
                let (a, b) = (
                    (n.min[k] - ray.origin[k]) * inv[k],
                    (n.max[k] - ray.origin[k]) * inv[k],
                );
                let (a, b) = if a <= b { (a, b) } else { (b, a) };
                t0 = t0.max(a);
                t1 = t1.min(b);
            }
            // A little slack, so that hits on a box's face are not lost to rounding.
            (t0 <= t1 * (1.0 + 1e-9) + 1e-12).then_some(t0)
        };
        let mut best: Option<RayHit> = None;
        let mut stack = vec![0usize];
        while let Some(i) = stack.pop() {
            let n = &self.nodes[i];
            let Some(t_in) = enter(n) else { continue };
            if best.is_some_and(|b| t_in > b.t * (1.0 + 1e-9) + 1e-12) {
                continue;
            }
            if n.count == 0 {
                stack.push(n.start);
                stack.push(n.start + 1);
                continue;
            }
            for &t in &self.order[n.start..n.start + n.count] {
                try_triangle(mesh, ray, t, &mut best);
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
