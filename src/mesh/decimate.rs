//! Quadric edge collapse (Garland and Heckbert's QEM) that keeps a subset of the input vertices.
//!
//! Every collapse is a half-edge collapse: one endpoint of an edge is removed and its triangles
//! are handed to the other endpoint, which stays where it was. The vertices of a coarser mesh are
//! therefore a selection of the finer mesh's vertices, so that down-sampling a per-vertex field is
//! an index lookup, as in COMA (whose `qslim_decimator_transformer` is the same half-edge QEM).
//!
//! Written here rather than taken from a crate: meshoptimizer's `simplify` (the `meshopt` crate)
//! also returns indices into the original vertex buffer, but it is a C++ build with its own
//! topology classification (locked "complex" vertices, seams) whose output may change between
//! versions, and the bundled hierarchy asset must stay reproducible bit for bit; this module is a
//! few hundred lines of plain Rust, deterministic by construction.
//!
//! - Quadrics are area-weighted face planes, plus, for boundary edges, a plane through the edge
//!   perpendicular to its face ([`BOUNDARY_WEIGHT`] times the squared edge length), so that open
//!   borders keep their shape.
//! - A collapse is refused when it would flip or flatten a triangle (fold-over), break the link
//!   condition (two rings sharing more than the edge's opposite vertices: a pinch), duplicate a
//!   triangle (a tetrahedron would collapse into a double-sided sheet), move a boundary vertex off
//!   its boundary, or touch an edge shared by more than two triangles.
//! - Candidates are popped in the order (cost, removed vertex, kept vertex), so ties are broken
//!   by index and the result does not depend on anything but the input.

use glam::{DVec3, Vec3};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// The weight of a boundary edge's constraint plane, relative to the squared edge length.
pub const BOUNDARY_WEIGHT: f64 = 10.0;

/// A fold-over guard: a collapse is refused when a moved triangle's normal turns by more than
/// this cosine's angle (about 78 degrees) or the triangle degenerates.
const MIN_NORMAL_COSINE: f64 = 0.2;

/// One simplified mesh.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Simplified {
    /// The surviving vertices as indices into the input vertices, ascending.
    pub kept: Vec<u32>,
    /// The triangles, as indices into `kept`, in the winding order of the input.
    pub faces: Vec<[u32; 3]>,
}

/// An input mesh that cannot be simplified.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecimateError {
    /// A triangle names a vertex that does not exist.
    #[error("triangle {triangle} names vertex {index}, but the mesh has {vertices} vertices")]
    IndexOutOfRange {
        /// The triangle.
        triangle: usize,
        /// The index it holds.
        index: u32,
        /// The number of vertices.
        vertices: usize,
    },
    /// A vertex position is NaN or infinite.
    #[error("vertex {0} has a non-finite position")]
    NonFinite(usize),
}

/// A symmetric 4x4 quadric, stored as its upper triangle.
#[derive(Debug, Clone, Copy, Default)]
struct Quadric([f64; 10]);

impl Quadric {
    /// The quadric of the plane `n . x + d = 0` (unit `n`), times `w`.
    fn plane(n: DVec3, d: f64, w: f64) -> Self {
        Quadric([
            w * n.x * n.x,
            w * n.x * n.y,
            w * n.x * n.z,
            w * n.x * d,
            w * n.y * n.y,
            w * n.y * n.z,
            w * n.y * d,
            w * n.z * n.z,
            w * n.z * d,
            w * d * d,
        ])
    }

    fn add(&mut self, o: &Quadric) {
        for (a, b) in self.0.iter_mut().zip(o.0.iter()) {
            *a += b;
        }
    }

    /// The squared-distance sum `[p 1] Q [p 1]^T`, never negative.
    fn eval(&self, p: DVec3) -> f64 {
        let q = &self.0;
        let v = p.x * p.x * q[0]
            + 2.0 * p.x * p.y * q[1]
            + 2.0 * p.x * p.z * q[2]
            + 2.0 * p.x * q[3]
            + p.y * p.y * q[4]
            + 2.0 * p.y * p.z * q[5]
            + 2.0 * p.y * q[6]
            + p.z * p.z * q[7]
            + 2.0 * p.z * q[8]
            + q[9];
        v.max(0.0)
    }
}

/// A candidate collapse in the queue: remove `from`, keep `to`. Ordered by cost (the bits of a
/// non-negative f64 sort as the value does), then by the indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Candidate {
    cost: u64,
    from: u32,
    to: u32,
    from_version: u32,
    to_version: u32,
}

struct State {
    pos: Vec<DVec3>,
    faces: Vec<[u32; 3]>,
    face_alive: Vec<bool>,
    /// The live triangles around each vertex.
    vertex_faces: Vec<Vec<u32>>,
    alive: Vec<bool>,
    version: Vec<u32>,
    quadric: Vec<Quadric>,
    live: usize,
    heap: BinaryHeap<Reverse<Candidate>>,
}

impl State {
    fn new(vertices: &[Vec3], faces: &[[u32; 3]]) -> Result<Self, DecimateError> {
        let n = vertices.len();
        if let Some(i) = vertices.iter().position(|v| !v.is_finite()) {
            return Err(DecimateError::NonFinite(i));
        }
        for (t, f) in faces.iter().enumerate() {
            if let Some(&index) = f.iter().find(|&&i| i as usize >= n) {
                return Err(DecimateError::IndexOutOfRange { triangle: t, index, vertices: n });
            }
        }
        let pos: Vec<DVec3> = vertices.iter().map(|v| v.as_dvec3()).collect();
        // degenerate triangles (a repeated index) carry no surface; drop them
        let faces: Vec<[u32; 3]> = faces
            .iter()
            .copied()
            .filter(|f| f[0] != f[1] && f[1] != f[2] && f[0] != f[2])
            .collect();
        let mut vertex_faces = vec![Vec::new(); n];
        for (t, f) in faces.iter().enumerate() {
            for &i in f {
                vertex_faces[i as usize].push(t as u32);
            }
        }
        // a vertex on no triangle has no edge to collapse along: it leaves at the first level
        let alive: Vec<bool> = vertex_faces.iter().map(|f| !f.is_empty()).collect();
        let live = alive.iter().filter(|&&a| a).count();
        let mut quadric = vec![Quadric::default(); n];
        for f in &faces {
            let [a, b, c] = f.map(|i| pos[i as usize]);
            let cross = (b - a).cross(c - a);
            let len = cross.length();
            if len <= 0.0 {
                continue;
            }
            let normal = cross / len;
            let q = Quadric::plane(normal, -normal.dot(a), 0.5 * len);
            for &i in f {
                quadric[i as usize].add(&q);
            }
        }
        let mut state = State {
            pos,
            face_alive: vec![true; faces.len()],
            faces,
            vertex_faces,
            alive,
            version: vec![0; n],
            quadric,
            live,
            heap: BinaryHeap::new(),
        };
        state.add_boundary_quadrics();
        for v in 0..n as u32 {
            state.push_edges_of(v);
        }
        Ok(state)
    }

    /// Adds the constraint plane of every boundary edge (an edge of exactly one triangle) to its
    /// two endpoints.
    fn add_boundary_quadrics(&mut self) {
        for t in 0..self.faces.len() {
            let f = self.faces[t];
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                if self.edge_face_count(a, b) != 1 {
                    continue;
                }
                let [pa, pb, pc] = f.map(|i| self.pos[i as usize]);
                let normal = (pb - pa).cross(pc - pa);
                let edge = self.pos[b as usize] - self.pos[a as usize];
                let Some(m) = edge.cross(normal).try_normalize() else { continue };
                let p = self.pos[a as usize];
                let q = Quadric::plane(m, -m.dot(p), BOUNDARY_WEIGHT * edge.length_squared());
                self.quadric[a as usize].add(&q);
                self.quadric[b as usize].add(&q);
            }
        }
    }

    /// The number of live triangles on the edge `ab`.
    fn edge_face_count(&self, a: u32, b: u32) -> usize {
        self.vertex_faces[a as usize]
            .iter()
            .filter(|&&t| self.faces[t as usize].contains(&b))
            .count()
    }

    /// The neighbours of `v`, ascending.
    fn neighbours(&self, v: u32) -> Vec<u32> {
        let mut out: Vec<u32> = self.vertex_faces[v as usize]
            .iter()
            .flat_map(|&t| self.faces[t as usize])
            .filter(|&i| i != v)
            .collect();
        out.sort_unstable();
        out.dedup();
        out
    }

    /// Whether `v` lies on a boundary edge, and whether it lies on an edge of more than two
    /// triangles (non-manifold).
    fn classify(&self, v: u32) -> (bool, bool) {
        let (mut boundary, mut complex) = (false, false);
        for n in self.neighbours(v) {
            match self.edge_face_count(v, n) {
                1 => boundary = true,
                2 => {}
                _ => complex = true,
            }
        }
        (boundary, complex)
    }

    fn push_edges_of(&mut self, v: u32) {
        if !self.alive[v as usize] {
            return;
        }
        for n in self.neighbours(v) {
            self.push(v, n);
            self.push(n, v);
        }
    }

    fn push(&mut self, from: u32, to: u32) {
        let mut q = self.quadric[from as usize];
        q.add(&self.quadric[to as usize]);
        let cost = q.eval(self.pos[to as usize]);
        self.heap.push(Reverse(Candidate {
            cost: cost.to_bits(),
            from,
            to,
            from_version: self.version[from as usize],
            to_version: self.version[to as usize],
        }));
    }

    /// Whether removing `a` onto `b` keeps the mesh manifold and unfolded.
    fn can_collapse(&self, a: u32, b: u32) -> bool {
        let shared: Vec<u32> = self.vertex_faces[a as usize]
            .iter()
            .copied()
            .filter(|&t| self.faces[t as usize].contains(&b))
            .collect();
        if shared.is_empty() || shared.len() > 2 {
            return false;
        }
        let (a_boundary, a_complex) = self.classify(a);
        if a_complex || (a_boundary && shared.len() != 1) {
            // a boundary vertex may only slide along its own boundary
            return false;
        }
        // link condition: the rings of a and b share exactly the edge's opposite vertices
        let mut opposite: Vec<u32> = shared
            .iter()
            .flat_map(|&t| self.faces[t as usize])
            .filter(|&i| i != a && i != b)
            .collect();
        opposite.sort_unstable();
        opposite.dedup();
        let (na, nb) = (self.neighbours(a), self.neighbours(b));
        let common = na.iter().filter(|x| nb.binary_search(x).is_ok()).count();
        if common != opposite.len() {
            return false;
        }
        let pb = self.pos[b as usize];
        for &t in &self.vertex_faces[a as usize] {
            let f = self.faces[t as usize];
            if f.contains(&b) {
                continue;
            }
            let others: Vec<u32> = f.iter().copied().filter(|&i| i != a).collect();
            // the moved triangle must not already exist around b
            let duplicate = self.vertex_faces[b as usize].iter().any(|&u| {
                let g = self.faces[u as usize];
                g.contains(&others[0]) && g.contains(&others[1])
            });
            if duplicate {
                return false;
            }
            let p = f.map(|i| self.pos[i as usize]);
            let q = f.map(|i| if i == a { pb } else { self.pos[i as usize] });
            let before = (p[1] - p[0]).cross(p[2] - p[0]);
            let after = (q[1] - q[0]).cross(q[2] - q[0]);
            let scale = before.length() * after.length();
            if scale <= 0.0 || before.dot(after) < MIN_NORMAL_COSINE * scale {
                return false;
            }
        }
        true
    }

    fn collapse(&mut self, a: u32, b: u32) {
        let qa = self.quadric[a as usize];
        self.quadric[b as usize].add(&qa);
        let faces = std::mem::take(&mut self.vertex_faces[a as usize]);
        for t in faces {
            let f = self.faces[t as usize];
            if f.contains(&b) {
                self.face_alive[t as usize] = false;
                for &i in &f {
                    if i != a {
                        self.vertex_faces[i as usize].retain(|&u| u != t);
                    }
                }
            } else {
                self.faces[t as usize] = f.map(|i| if i == a { b } else { i });
                self.vertex_faces[b as usize].push(t);
            }
        }
        self.vertex_faces[b as usize].sort_unstable();
        self.alive[a as usize] = false;
        self.live -= 1;
        // b's quadric changed and every vertex around b has a changed neighbourhood (which can
        // make a refused collapse possible): re-queue their edges
        let ring = self.neighbours(b);
        for &v in std::iter::once(&b).chain(ring.iter()) {
            self.version[v as usize] += 1;
        }
        for &v in std::iter::once(&b).chain(ring.iter()) {
            self.push_edges_of(v);
        }
    }

    /// Collapses the cheapest allowed edge; false when none is left.
    fn step(&mut self) -> bool {
        while let Some(Reverse(c)) = self.heap.pop() {
            let (a, b) = (c.from as usize, c.to as usize);
            if !self.alive[a]
                || !self.alive[b]
                || self.version[a] != c.from_version
                || self.version[b] != c.to_version
            {
                continue;
            }
            if self.can_collapse(c.from, c.to) {
                self.collapse(c.from, c.to);
                return true;
            }
        }
        false
    }

    fn snapshot(&self) -> Simplified {
        let kept: Vec<u32> =
            (0..self.alive.len() as u32).filter(|&v| self.alive[v as usize]).collect();
        let mut map = vec![u32::MAX; self.alive.len()];
        for (k, &v) in kept.iter().enumerate() {
            map[v as usize] = k as u32;
        }
        let faces = self
            .faces
            .iter()
            .zip(&self.face_alive)
            .filter(|(_, alive)| **alive)
            .map(|(f, _)| f.map(|i| map[i as usize]))
            .collect();
        Simplified { kept, faces }
    }
}

/// Simplifies a triangle mesh in one continuous pass, taking a snapshot each time the vertex
/// count reaches the next target: `targets[k]` is the vertex count asked of snapshot `k`
/// (non-increasing). The quadrics accumulate over the whole pass, so every snapshot measures its
/// error against the input surface, and each snapshot's vertices are a subset of the previous
/// one's.
///
/// A snapshot holds more vertices than asked when no allowed collapse is left (a closed
/// component cannot shrink below a tetrahedron). Vertices on no triangle are dropped from the
/// first snapshot on.
pub fn decimate(
    vertices: &[Vec3],
    faces: &[[u32; 3]],
    targets: &[usize],
) -> Result<Vec<Simplified>, DecimateError> {
    decimate_with(vertices, faces, targets.len(), |k, _| targets[k])
}

/// As [`decimate`], with each target chosen from the vertex count of the mesh before it:
/// `target(k, previous)` gives snapshot `k`'s target, `previous` being the input's vertex count
/// for `k = 0` and snapshot `k - 1`'s otherwise. The hierarchy uses `previous.div_ceil(4)`.
pub fn decimate_with(
    vertices: &[Vec3],
    faces: &[[u32; 3]],
    snapshots: usize,
    mut target: impl FnMut(usize, usize) -> usize,
) -> Result<Vec<Simplified>, DecimateError> {
    let mut state = State::new(vertices, faces)?;
    let mut out = Vec::with_capacity(snapshots);
    let mut previous = vertices.len();
    for k in 0..snapshots {
        let goal = target(k, previous);
        while state.live > goal && state.step() {}
        let s = state.snapshot();
        previous = s.kept.len();
        out.push(s);
    }
    Ok(out)
}
