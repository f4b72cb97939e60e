//! Spiral neighbourhoods (Neural3DMM, SpiralNet++'s `extract_spirals` with dilation 1): for each
//! vertex the vertex itself, then its 1-ring in the triangles' winding order, then the 2-ring
//! continuing the same turn, cut to [`SPIRAL_LEN`] entries.
//!
//! - The 1-ring follows the triangle fan around the vertex in the faces' winding order (for
//!   outward-facing counter-clockwise triangles, counter-clockwise seen from outside), starting
//!   at the lowest-index neighbour; around a boundary vertex the open fan is walked from its
//!   first edge.
//! - Each later ring is walked vertex by vertex along the previous ring; around each of those
//!   vertices its own fan is followed from just past the inner rings, so the spiral keeps
//!   turning the same way.
//! - Where the rings run out (a component smaller than the spiral), the spiral is filled with
//!   the nearest unused vertices by Euclidean distance (ties by index). No vertex appears twice.

use glam::Vec3;

/// The number of vertices in a spiral (the vertex, its 1-ring, then the 2-ring).
pub const SPIRAL_LEN: usize = 9;

/// A mesh too small for spirals of [`SPIRAL_LEN`] distinct vertices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("a mesh needs at least {SPIRAL_LEN} vertices for spirals; this one has {0}")]
pub struct TooFewVertices(pub usize);

/// The neighbours of every vertex in fan order (see the module documentation). `faces` must
/// index below `vertex_count`; degenerate triangles are ignored. Around a non-manifold vertex the
/// fans are walked one after the other, each from its lowest-index start.
pub fn ordered_rings(vertex_count: usize, faces: &[[u32; 3]]) -> Vec<Vec<u32>> {
    // (vertex, a, b): around `vertex`, `b` follows `a` in the winding order
    let mut arcs: Vec<(u32, u32, u32)> = Vec::with_capacity(faces.len() * 3);
    for f in faces {
        if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
            continue;
        }
        for k in 0..3 {
            arcs.push((f[k], f[(k + 1) % 3], f[(k + 2) % 3]));
        }
    }
    arcs.sort_unstable();
    arcs.dedup();
    let mut rings = vec![Vec::new(); vertex_count];
    let mut start = 0;
    while start < arcs.len() {
        let v = arcs[start].0;
        let mut end = start;
        while end < arcs.len() && arcs[end].0 == v {
            end += 1;
        }
        rings[v as usize] = fan_order(&arcs[start..end]);
        start = end;
    }
    rings
}

/// Orders one vertex's neighbours from its arcs `(v, a, b)` (sorted).
fn fan_order(arcs: &[(u32, u32, u32)]) -> Vec<u32> {
    let mut nodes: Vec<u32> = arcs.iter().flat_map(|&(_, a, b)| [a, b]).collect();
    nodes.sort_unstable();
    nodes.dedup();
    let index = |x: u32| nodes.binary_search(&x).unwrap_or(0);
    let mut next: Vec<Vec<usize>> = vec![Vec::new(); nodes.len()];
    let mut has_prev = vec![false; nodes.len()];
    for &(_, a, b) in arcs {
        next[index(a)].push(index(b));
        has_prev[index(b)] = true;
    }
    let mut visited = vec![false; nodes.len()];
    let mut order = Vec::with_capacity(nodes.len());
    while order.len() < nodes.len() {
        // an open fan's first edge if there is one, else the lowest unvisited neighbour
        let first = (0..nodes.len())
            .find(|&i| !visited[i] && !has_prev[i])
            .or_else(|| (0..nodes.len()).find(|&i| !visited[i]));
        let Some(mut cur) = first else { break };
        loop {
            visited[cur] = true;
            order.push(nodes[cur]);
            match next[cur].iter().copied().filter(|&n| !visited[n]).min() {
                Some(n) => cur = n,
                None => break,
            }
        }
    }
    order
}

/// The spirals of every vertex of a mesh.
pub fn spirals(
    vertices: &[Vec3],
    faces: &[[u32; 3]],
) -> Result<Vec<[u32; SPIRAL_LEN]>, TooFewVertices> {
    let n = vertices.len();
    if n < SPIRAL_LEN {
        return Err(TooFewVertices(n));
    }
    let rings = ordered_rings(n, faces);
    // `mark[v] == stamp` is "v is in the current spiral": one allocation for all vertices
    let mut mark = vec![u32::MAX; n];
    let mut out = Vec::with_capacity(n);
    for v in 0..n as u32 {
        out.push(spiral_of(v, vertices, &rings, &mut mark));
    }
    Ok(out)
}

fn spiral_of(v: u32, vertices: &[Vec3], rings: &[Vec<u32>], mark: &mut [u32]) -> [u32; SPIRAL_LEN] {
    let stamp = v;
    let mut spiral = vec![v];
    mark[v as usize] = stamp;
    let mut ring: Vec<u32> = rings[v as usize].clone();
    for &u in &ring {
        mark[u as usize] = stamp;
    }
    spiral.extend_from_slice(&ring);
    while spiral.len() < SPIRAL_LEN && !ring.is_empty() {
        let mut next = Vec::new();
        for &u in &ring {
            let around = &rings[u as usize];
            if around.is_empty() {
                continue;
            }
            // start past the run of used neighbours that holds the innermost one
            let position = |x: u32| spiral.iter().position(|&s| s == x).unwrap_or(usize::MAX);
            let inner = (0..around.len()).min_by_key(|&i| position(around[i])).unwrap_or(0);
            let len = around.len();
            let begin = (0..len)
                .map(|k| (inner + k) % len)
                .find(|&i| {
                    mark[around[i] as usize] == stamp
                        && mark[around[(i + 1) % len] as usize] != stamp
                })
                .map_or(0, |i| (i + 1) % len);
            for k in 0..len {
                let w = around[(begin + k) % len];
                if mark[w as usize] != stamp {
                    mark[w as usize] = stamp;
                    next.push(w);
                }
            }
        }
        spiral.extend_from_slice(&next);
        ring = next;
    }
    if spiral.len() < SPIRAL_LEN {
        // the component is exhausted: the nearest vertices of other components
        let p = vertices[v as usize];
        let mut rest: Vec<(f32, u32)> = (0..vertices.len() as u32)
            .filter(|&u| mark[u as usize] != stamp)
            .map(|u| ((vertices[u as usize] - p).length_squared(), u))
            .collect();
        rest.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        spiral.extend(rest.iter().take(SPIRAL_LEN - spiral.len()).map(|&(_, u)| u));
    }
    let mut s = [0u32; SPIRAL_LEN];
    s.copy_from_slice(&spiral[..SPIRAL_LEN]);
    s
}
