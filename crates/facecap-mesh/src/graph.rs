//! The edge graph of a mesh: vertex adjacency in compressed-sparse-row form, hop counts
//! by breadth-first search and shortest paths along edges (Dijkstra).
//!
//! The puppet uses hop counts to split the lips (thesis section 11.6: a vertex inside the
//! mouth belongs to the lip whose landmarks it reaches in fewer edges) and edge-path
//! lengths as an approximation of geodesic distance on the surface.

use crate::TriMesh;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};

/// The distance given to vertices a search does not reach.
pub const UNREACHED: u32 = u32::MAX;

/// Vertex adjacency of a mesh's edge graph (CSR): the neighbours of vertex `v` are
/// `neighbours[offsets[v]..offsets[v + 1]]`, sorted and without duplicates.
#[derive(Debug, Clone, PartialEq)]
pub struct Adjacency {
    /// `vertex_count + 1` offsets into `neighbours`.
    pub offsets: Vec<u32>,
    /// Concatenated neighbour lists.
    pub neighbours: Vec<u32>,
}

impl Adjacency {
    /// The adjacency of a mesh's triangles (edges of every triangle, both directions).
    pub fn from_mesh(mesh: &TriMesh) -> Adjacency {
        Self::from_edges(mesh.positions.len(), &mesh.edges())
    }

    /// The adjacency of `n` vertices joined by undirected `edges` (indices below `n`;
    /// others are ignored).
    pub fn from_edges(n: usize, edges: &[(u32, u32)]) -> Adjacency {
        let mut deg = vec![0u32; n + 1];
        let ok = |&&(a, b): &&(u32, u32)| (a as usize) < n && (b as usize) < n && a != b;
        for &(a, b) in edges.iter().filter(ok) {
            deg[a as usize + 1] += 1;
            deg[b as usize + 1] += 1;
        }
        for i in 0..n {
            deg[i + 1] += deg[i];
        }
        let offsets = deg;
        let mut fill = offsets.clone();
        let mut neighbours = vec![0u32; offsets[n] as usize];
        for &(a, b) in edges.iter().filter(ok) {
            neighbours[fill[a as usize] as usize] = b;
            fill[a as usize] += 1;
            neighbours[fill[b as usize] as usize] = a;
            fill[b as usize] += 1;
        }
        // Sort and dedup each list in place, then compact.
        let mut out_off = vec![0u32; n + 1];
        let mut out = Vec::with_capacity(neighbours.len());
        for v in 0..n {
            let s = &mut neighbours[offsets[v] as usize..offsets[v + 1] as usize];
            s.sort_unstable();
            let mut last = None;
            for &x in s.iter() {
                if last != Some(x) {
                    out.push(x);
                    last = Some(x);
                }
            }
            out_off[v + 1] = out.len() as u32;
        }
        Adjacency {
            offsets: out_off,
            neighbours: out,
        }
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    /// The neighbours of vertex `v` (empty for an out-of-range `v`).
    pub fn neighbours(&self, v: usize) -> &[u32] {
        if v + 1 >= self.offsets.len() {
            return &[];
        }
        &self.neighbours[self.offsets[v] as usize..self.offsets[v + 1] as usize]
    }

    /// Number of neighbours of `v`.
    pub fn degree(&self, v: usize) -> usize {
        self.neighbours(v).len()
    }

    /// Breadth-first hop counts from the nearest of `sources` to every vertex
    /// ([`UNREACHED`] where not connected). Out-of-range sources are ignored.
    pub fn bfs_hops(&self, sources: &[u32]) -> Vec<u32> {
        let n = self.vertex_count();
        let mut d = vec![UNREACHED; n];
        let mut q = VecDeque::new();
        for &s in sources {
            if (s as usize) < n && d[s as usize] != 0 {
                d[s as usize] = 0;
                q.push_back(s);
            }
        }
        while let Some(v) = q.pop_front() {
            let dv = d[v as usize];
            for &w in self.neighbours(v as usize) {
                if d[w as usize] == UNREACHED {
                    d[w as usize] = dv + 1;
                    q.push_back(w);
                }
            }
        }
        d
    }

    /// Shortest-path lengths along mesh edges (Euclidean edge lengths of `positions`)
    /// from the nearest of `sources` to every vertex (`f64::INFINITY` where not
    /// connected). With `limit`, the search stops beyond that distance (farther vertices
    /// stay infinite), which keeps many local searches cheap.
    pub fn edge_path_distances(
        &self,
        positions: &[nalgebra::Vector3<f64>],
        sources: &[u32],
        limit: Option<f64>,
    ) -> Vec<f64> {
        let n = self.vertex_count().min(positions.len());
        let mut d = vec![f64::INFINITY; self.vertex_count()];
        let mut heap = BinaryHeap::new();
        for &s in sources {
            if (s as usize) < n {
                d[s as usize] = 0.0;
                heap.push(HeapItem(0.0, s));
            }
        }
        let limit = limit.unwrap_or(f64::INFINITY);
        while let Some(HeapItem(dv, v)) = heap.pop() {
            if dv > d[v as usize] {
                continue;
            }
            for &w in self.neighbours(v as usize) {
                if w as usize >= n {
                    continue;
                }
                let nd = dv + (positions[w as usize] - positions[v as usize]).norm();
                if nd < d[w as usize] && nd <= limit {
                    d[w as usize] = nd;
                    heap.push(HeapItem(nd, w));
                }
            }
        }
        d
    }

    /// Connected components: a component id per vertex (isolated vertices get their own).
    pub fn components(&self) -> Vec<u32> {
        let n = self.vertex_count();
        let mut comp = vec![UNREACHED; n];
        let mut next = 0;
        let mut stack = Vec::new();
        for s in 0..n {
            if comp[s] != UNREACHED {
                continue;
            }
            comp[s] = next;
            stack.push(s as u32);
            while let Some(v) = stack.pop() {
                for &w in self.neighbours(v as usize) {
                    if comp[w as usize] == UNREACHED {
                        comp[w as usize] = next;
                        stack.push(w);
                    }
                }
            }
            next += 1;
        }
        comp
    }
}

/// Min-heap entry (distance, vertex).
#[derive(PartialEq)]
struct HeapItem(f64, u32);
impl Eq for HeapItem {}
impl PartialOrd for HeapItem {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for HeapItem {
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .0
            .total_cmp(&self.0)
            .then_with(|| other.1.cmp(&self.1))
    }
}
