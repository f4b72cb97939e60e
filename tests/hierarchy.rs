//! The body mesh hierarchy through its public interface: level sizes, spirals that really are
//! rings, nested selections, barycentric up-sampling of smooth fields, determinism, the bundled
//! asset, other topologies (synthetic meshes) and bad files.

mod common;

use common::icosphere;
use glam::Vec3;
use posa::body::{Body, DefaultBody};
use posa::mesh::decimate::decimate;
use posa::mesh::spiral::ordered_rings;
use posa::mesh::{DEFAULT_LEVELS, Hierarchy, HierarchyError, SPIRAL_LEN};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::OnceLock;
use std::time::Instant;

fn body() -> &'static DefaultBody {
    static BODY: OnceLock<DefaultBody> = OnceLock::new();
    BODY.get_or_init(|| DefaultBody::bundled().expect("the bundled body loads"))
}

/// A fresh build of the default body's hierarchy (built once for all tests).
fn built() -> &'static Hierarchy {
    static H: OnceLock<Hierarchy> = OnceLock::new();
    H.get_or_init(|| {
        let b = body();
        let start = Instant::now();
        let h = Hierarchy::build(b.template(), b.faces(), DEFAULT_LEVELS).expect("builds");
        let t = start.elapsed().as_secs_f64();
        println!("default body hierarchy built in {t:.2} s");
        if !cfg!(debug_assertions) {
            assert!(t < 10.0, "the hierarchy took {t:.1} s to build");
        }
        h
    })
}

/// The positions of a level's vertices (a selection of level 0's).
fn positions(h: &Hierarchy, level: usize, full: &[Vec3]) -> Vec<Vec3> {
    h.full_indices(level).iter().map(|&i| full[i as usize]).collect()
}

/// Undirected edges with their triangle counts.
fn edges(faces: &[[u32; 3]]) -> BTreeMap<(u32, u32), usize> {
    let mut e = BTreeMap::new();
    for f in faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *e.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    e
}

fn neighbour_sets(n: usize, faces: &[[u32; 3]]) -> Vec<BTreeSet<u32>> {
    let mut s = vec![BTreeSet::new(); n];
    for f in faces {
        for k in 0..3 {
            s[f[k] as usize].insert(f[(k + 1) % 3]);
            s[f[(k + 1) % 3] as usize].insert(f[k]);
        }
    }
    s
}

/// A flat, gently wavy n x n grid in the xz plane, facing +Y: an open mesh with a boundary.
fn grid(n: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut v = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (x, z) = (i as f32 / (n - 1) as f32, j as f32 / (n - 1) as f32);
            v.push(Vec3::new(x, 0.02 * (6.0 * x).sin() * (5.0 * z).cos(), z));
        }
    }
    let mut f = Vec::new();
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = (j * n + i) as u32;
            let (b, c, d) = (a + 1, a + n as u32, a + n as u32 + 1);
            // counter-clockwise seen from +Y
            f.push([a, c, b]);
            f.push([b, c, d]);
        }
    }
    (v, f)
}

/// Checks the invariants every hierarchy must hold; returns nothing, panics with a message.
fn check_invariants(h: &Hierarchy, full: &[Vec3]) {
    for l in 0..h.levels() {
        let n = h.vertex_count(l);
        let spirals = h.spirals(l);
        assert_eq!(spirals.len(), n, "level {l}: one spiral per vertex");
        for (v, s) in spirals.iter().enumerate() {
            assert_eq!(s[0] as usize, v, "level {l}: spiral {v} starts at {}", s[0]);
            assert!(s.iter().all(|&i| (i as usize) < n), "level {l}: spiral {v} out of range");
            let set: BTreeSet<u32> = s.iter().copied().collect();
            assert_eq!(set.len(), SPIRAL_LEN, "level {l}: spiral {v} repeats a vertex: {s:?}");
        }
        for f in h.faces(l) {
            assert!(f.iter().all(|&i| (i as usize) < n), "level {l}: face {f:?} out of range");
            assert!(f[0] != f[1] && f[1] != f[2] && f[0] != f[2], "level {l}: degenerate {f:?}");
        }
    }
    for l in 0..h.levels() - 1 {
        let kept = h.kept(l);
        assert_eq!(kept.len(), h.vertex_count(l + 1));
        assert!(kept.windows(2).all(|w| w[0] < w[1]), "kept_{l} ascends strictly");
        assert!(kept.iter().all(|&k| (k as usize) < h.vertex_count(l)));
        let up = h.up(l);
        assert_eq!(up.len(), h.vertex_count(l));
        for (v, b) in up.iter().enumerate() {
            let sum: f32 = b.weights.iter().sum();
            assert!((sum - 1.0).abs() < 1e-5, "up_{l}[{v}] sums to {sum}");
            assert!(b.weights.iter().all(|&w| (0.0..=1.0).contains(&w)), "up_{l}[{v}]: {b:?}");
            assert!(b.indices.iter().all(|&i| (i as usize) < h.vertex_count(l + 1)));
        }
        for (k, &v) in kept.iter().enumerate() {
            let b = up[v as usize];
            assert_eq!((b.indices[0], b.weights[0]), (k as u32, 1.0), "kept vertex maps to itself");
        }
        // nested: level l+1's level-0 vertices are among level l's
        let finer: BTreeSet<u32> = h.full_indices(l).into_iter().collect();
        assert!(h.full_indices(l + 1).iter().all(|i| finer.contains(i)));
        // an up-sampled point lies close to the fine vertex (on the coarse surface)
        let coarse = positions(h, l + 1, full);
        let fine = positions(h, l, full);
        for (v, b) in up.iter().enumerate() {
            let p: Vec3 = (0..3).map(|k| coarse[b.indices[k] as usize] * b.weights[k]).sum();
            assert!(p.is_finite() && (p - fine[v]).length() < 10.0, "level {l} vertex {v}");
        }
    }
}

#[test]
fn levels_shrink_by_a_quarter_each() {
    let h = built();
    let counts: Vec<usize> = (0..h.levels()).map(|l| h.vertex_count(l)).collect();
    let tris: Vec<usize> = (0..h.levels()).map(|l| h.faces(l).len()).collect();
    println!("default body levels: {counts:?}, triangles {tris:?}");
    assert_eq!(h.levels(), 5);
    assert_eq!(counts[0], 13718);
    for l in 1..h.levels() {
        assert_eq!(counts[l], counts[l - 1].div_ceil(4), "level {l}: {counts:?}");
    }
    assert_eq!(counts, [13718, 3430, 858, 215, 54]);
}

#[test]
fn levels_stay_closed_manifolds_of_the_same_topology() {
    // the default body is 4 closed genus-0 components (body, mouth, two eyes): Euler
    // characteristic 8 on every level, every edge on exactly two triangles, no duplicate
    // triangles
    let h = built();
    for l in 0..h.levels() {
        let e = edges(h.faces(l));
        let (v, f) = (h.vertex_count(l) as i64, h.faces(l).len() as i64);
        assert_eq!(v - e.len() as i64 + f, 8, "level {l}: Euler characteristic");
        assert!(e.values().all(|&c| c == 2), "level {l}: an edge not on two triangles");
        let mut seen = BTreeSet::new();
        for t in h.faces(l) {
            let mut s = *t;
            s.sort_unstable();
            assert!(seen.insert(s), "level {l}: duplicate triangle {t:?}");
        }
    }
}

#[test]
fn every_hierarchy_invariant_holds_on_the_default_body() {
    check_invariants(built(), body().template());
}

#[test]
fn first_rings_are_one_rings_and_rings_are_rings() {
    let h = built();
    let mut checked = 0;
    let mut second_checked = 0;
    let mut chords = 0;
    let mut fills = 0;
    for l in 0..h.levels() {
        let n = h.vertex_count(l);
        let nb = neighbour_sets(n, h.faces(l));
        for (v, s) in h.spirals(l).iter().enumerate() {
            let valence = nb[v].len();
            if valence + 1 > SPIRAL_LEN {
                // the spiral is all 1-ring: its tail is a run of the ring
                assert!(s[1..].iter().all(|i| nb[v].contains(i)), "level {l} vertex {v}");
                continue;
            }
            let ring: BTreeSet<u32> = s[1..=valence].iter().copied().collect();
            assert_eq!(ring, nb[v], "level {l} vertex {v}: the first ring is the 1-ring");
            for k in 0..valence {
                let (a, b) = (s[1 + k], s[1 + (k + 1) % valence]);
                assert!(nb[a as usize].contains(&b), "level {l} vertex {v}: ring {s:?} breaks");
            }
            checked += 1;
            // the rest is the 2-ring (distance 2), continuing the turn: it starts next to the
            // first ring vertex that has anything outside, and each entry touches the one
            // before, unless the fan it comes from passes over a vertex already in the spiral
            // (a chord of the ring, rare on coarse levels)
            let rest = &s[1 + valence..];
            let two: BTreeSet<u32> = ring
                .iter()
                .flat_map(|r| nb[*r as usize].iter().copied())
                .filter(|&x| x as usize != v && !ring.contains(&x))
                .collect();
            let in_two = rest.iter().take_while(|w| two.contains(w)).count();
            if in_two < rest.len() {
                // the 2-ring is used up: the spiral goes on by graph distance, then (the
                // component used up) by Euclidean distance
                assert_eq!(in_two, two.len(), "level {l} vertex {v}: {s:?}");
                check_fill(v, s, &nb, &positions(h, l, body().template()));
                fills += 1;
            }
            for (k, &w) in rest[..in_two].iter().enumerate() {
                let before = if k == 0 {
                    *s[1..=valence]
                        .iter()
                        .find(|r| {
                            nb[**r as usize].iter().any(|x| *x as usize != v && !ring.contains(x))
                        })
                        .expect("a 2-ring exists")
                } else {
                    rest[k - 1]
                };
                if !nb[before as usize].contains(&w) {
                    // the fan passed over vertices already in the spiral
                    let earlier = &s[..1 + valence + k];
                    let bridged = earlier
                        .iter()
                        .any(|r| nb[*r as usize].contains(&w) && nb[*r as usize].contains(&before));
                    assert!(bridged && k > 0, "level {l} vertex {v}: {s:?}");
                    chords += 1;
                }
                second_checked += 1;
            }
        }
    }
    println!(
        "{checked} spirals checked, {second_checked} 2-ring entries, {chords} steps over a \
         chord, {fills} spirals beyond their 2-ring"
    );
    assert!(checked > 10_000);
    assert!(chords * 100 < second_checked, "steps over chords should be rare");
}

/// Checks a spiral's entries past its 2-ring: graph distance never decreases along it, and the
/// entries outside the vertex's component are the Euclidean-nearest of the unused vertices.
fn check_fill(v: usize, s: &[u32; SPIRAL_LEN], nb: &[BTreeSet<u32>], p: &[Vec3]) {
    let mut dist = vec![usize::MAX; nb.len()];
    dist[v] = 0;
    let mut queue = std::collections::VecDeque::from([v]);
    while let Some(u) = queue.pop_front() {
        for &w in &nb[u] {
            if dist[w as usize] == usize::MAX {
                dist[w as usize] = dist[u] + 1;
                queue.push_back(w as usize);
            }
        }
    }
    let d: Vec<usize> = s.iter().map(|&i| dist[i as usize]).collect();
    assert!(d.windows(2).all(|w| w[0] <= w[1]), "vertex {v}: distances {d:?} of {s:?}");
    let used: BTreeSet<u32> = s.iter().copied().collect();
    let reachable_unused =
        (0..nb.len()).filter(|&u| dist[u] != usize::MAX && !used.contains(&(u as u32)));
    if d[SPIRAL_LEN - 1] == usize::MAX {
        assert_eq!(reachable_unused.count(), 0, "vertex {v}: left its component too early");
        let far: Vec<f32> = s
            .iter()
            .filter(|&&i| dist[i as usize] == usize::MAX)
            .map(|&i| (p[i as usize] - p[v]).length())
            .collect();
        assert!(far.windows(2).all(|w| w[0] <= w[1]), "vertex {v}: {far:?}");
        let last = far[far.len() - 1];
        let closer = (0..nb.len())
            .filter(|&u| !used.contains(&(u as u32)) && (p[u] - p[v]).length() < last)
            .count();
        assert_eq!(closer, 0, "vertex {v}: a nearer vertex was skipped");
    }
}

#[test]
fn rings_turn_with_the_winding() {
    // on a closed mesh with outward counter-clockwise triangles, consecutive 1-ring entries
    // (a, b) make the triangle (v, a, b) of the mesh in its own winding
    let h = built();
    for l in 0..h.levels() {
        let mut tris = BTreeSet::new();
        for f in h.faces(l) {
            for k in 0..3 {
                tris.insert([f[k], f[(k + 1) % 3], f[(k + 2) % 3]]);
            }
        }
        let rings = ordered_rings(h.vertex_count(l), h.faces(l));
        for (v, ring) in rings.iter().enumerate() {
            assert_eq!(ring[0], *ring.iter().min().expect("a ring"), "starts at the lowest");
            for k in 0..ring.len() {
                let t = [v as u32, ring[k], ring[(k + 1) % ring.len()]];
                assert!(tris.contains(&t), "level {l} vertex {v}: {t:?} is not a triangle");
            }
        }
    }
}

#[test]
fn smooth_fields_survive_down_then_up_sampling() {
    let h = built();
    let full = body().template();
    fn y(p: Vec3) -> f32 {
        p.y
    }
    fn waves(p: Vec3) -> f32 {
        (6.0 * p.x).sin() + (4.0 * p.y).cos() * (5.0 * p.z).sin()
    }
    type Field = (&'static str, fn(Vec3) -> f32);
    let fields: [Field; 2] = [("y", y), ("sin", waves)];
    for (name, f) in &fields {
        let truth: Vec<f32> = full.iter().map(|&p| f(p)).collect();
        let mean = truth.iter().sum::<f32>() / truth.len() as f32;
        let std =
            (truth.iter().map(|t| (t - mean).powi(2)).sum::<f32>() / truth.len() as f32).sqrt();
        let mut coarse = truth.clone();
        for l in 1..h.levels() {
            coarse = h.down(l - 1, &coarse);
            let back = h.up_to_full(l, &coarse);
            let rms = (back.iter().zip(&truth).map(|(a, b)| (a - b).powi(2)).sum::<f32>()
                / truth.len() as f32)
                .sqrt();
            // a broken up-sampling (shuffled triangles) for comparison
            let mut shuffled = coarse.clone();
            shuffled.rotate_left(coarse.len() / 3);
            let wrong = h.up_to_full(l, &shuffled);
            let wrong_rms = (wrong.iter().zip(&truth).map(|(a, b)| (a - b).powi(2)).sum::<f32>()
                / truth.len() as f32)
                .sqrt();
            // the label rule (nearest coarse vertex, piecewise constant) for comparison
            let nearest = h.nearest_to_full(l);
            let step_rms = (nearest
                .iter()
                .zip(&truth)
                .map(|(&n, b)| (coarse[n as usize] - b).powi(2))
                .sum::<f32>()
                / truth.len() as f32)
                .sqrt();
            println!(
                "field {name}: level {l} ({} vertices): RMS {rms:.5} ({:.2}% of std {std:.3}); \
                 nearest vertex {step_rms:.5}; shuffled {wrong_rms:.3}",
                h.vertex_count(l),
                100.0 * rms / std
            );
            let bound = [0.0, 0.01, 0.04, 0.1, 0.3][l];
            assert!(rms < bound * std, "field {name} level {l}: RMS {rms} >= {bound} std");
            assert!(rms < 0.8 * step_rms, "barycentric should beat piecewise constant");
            assert!(wrong_rms > 0.5 * std, "the shuffled control should fail");
        }
    }
}

#[test]
fn down_and_up_take_several_channels_and_agree_with_one() {
    let h = built();
    let full = body().template();
    let xyz: Vec<f32> = full.iter().flat_map(|p| p.to_array()).collect();
    let down = h.down(0, &xyz);
    assert_eq!(down.len(), 3 * h.vertex_count(1));
    let ys: Vec<f32> = full.iter().map(|p| p.y).collect();
    let down_y = h.down(0, &ys);
    assert!(down.chunks(3).zip(&down_y).all(|(c, y)| c[1] == *y));
    let up = h.up_f32(0, &down);
    let up_y = h.up_f32(0, &down_y);
    assert!(up.chunks(3).zip(&up_y).all(|(c, y)| (c[1] - y).abs() < 1e-6));
    // xyz through a level and back moves vertices by at most a few centimetres
    let back = h.up_to_full(2, &h.down(1, &down));
    let err = back
        .chunks(3)
        .zip(full)
        .map(|(c, p)| (Vec3::new(c[0], c[1], c[2]) - *p).length())
        .fold(0.0f32, f32::max);
    println!("xyz through level 2: largest move {err:.4} m");
    assert!(err < 0.05);
}

#[test]
fn nearest_to_full_carries_labels_of_kept_vertices_onto_themselves() {
    let h = built();
    for l in 1..h.levels() {
        let nearest = h.nearest_to_full(l);
        assert_eq!(nearest.len(), h.vertex_count(0));
        assert!(nearest.iter().all(|&i| (i as usize) < h.vertex_count(l)));
        for (i, &v) in h.full_indices(l).iter().enumerate() {
            assert_eq!(nearest[v as usize], i as u32, "level {l}: a kept vertex keeps its label");
        }
        // every coarse vertex labels at least itself, and labels spread to about 4^l vertices
        let mut hits = vec![0usize; h.vertex_count(l)];
        for &n in &nearest {
            hits[n as usize] += 1;
        }
        assert!(hits.iter().all(|&c| c >= 1));
    }
}

#[test]
fn full_indices_compose_the_selections() {
    let h = built();
    let mut composite: Vec<u32> = (0..h.vertex_count(0) as u32).collect();
    for l in 1..h.levels() {
        composite = h.kept(l - 1).iter().map(|&k| composite[k as usize]).collect();
        assert_eq!(h.full_indices(l), composite);
        let ids: Vec<u32> = (0..h.vertex_count(0) as u32).collect();
        let mut down = ids;
        for m in 0..l {
            down = h.down(m, &down);
        }
        assert_eq!(down, composite);
    }
}

#[test]
fn building_twice_gives_identical_results() {
    let b = body();
    let again = Hierarchy::build(b.template(), b.faces(), DEFAULT_LEVELS).expect("builds");
    assert!(again == *built(), "two builds differ");
}

#[test]
fn the_bundled_asset_equals_a_fresh_build() {
    let bundled = Hierarchy::bundled().expect("the bundled hierarchy loads");
    assert!(
        bundled == *built(),
        "assets/model/hierarchy_default.npz is stale: rebuild it with \
         `cargo run --release -- hierarchy --out assets/model/hierarchy_default.npz`"
    );
    assert!(bundled.matches(body().vertex_count(), body().faces()));
    let for_body = Hierarchy::for_body(body()).expect("for_body");
    assert!(for_body == bundled);
}

#[test]
fn other_topologies_work_and_round_trip() {
    let (v, f) = icosphere(4);
    assert_eq!(v.len(), 2562);
    let h = Hierarchy::build(&v, &f, DEFAULT_LEVELS).expect("an icosphere hierarchy");
    let counts: Vec<usize> = (0..h.levels()).map(|l| h.vertex_count(l)).collect();
    println!("icosphere levels: {counts:?}");
    assert_eq!(counts, [2562, 641, 161, 41, 11]);
    check_invariants(&h, &v);
    for l in 0..h.levels() {
        let e = edges(h.faces(l));
        assert_eq!(h.vertex_count(l) as i64 - e.len() as i64 + h.faces(l).len() as i64, 2);
    }
    // up-sampled coarse points stay near the sphere
    let coarse: Vec<f32> = h.full_indices(3).iter().map(|&i| v[i as usize].x).collect();
    let back = h.up_to_full(3, &coarse);
    let rms =
        (back.iter().zip(&v).map(|(a, p)| (a - p.x).powi(2)).sum::<f32>() / v.len() as f32).sqrt();
    println!("icosphere x through level 3: RMS {rms:.4}");
    assert!(rms < 0.1);
    // a body asks for the bundled hierarchy only when its topology matches
    assert!(!h.matches(body().vertex_count(), body().faces()));

    let dir = tempfile::tempdir().expect("a temp dir");
    let path = dir.path().join("ico.npz");
    h.save(&path).expect("saves");
    let loaded = Hierarchy::load_for(&path, v.len(), &f).expect("loads for its own mesh");
    assert!(loaded == h);
    let err = Hierarchy::load_for(&path, body().vertex_count(), body().faces())
        .expect_err("the default body's topology differs");
    let msg = err.to_string();
    println!("{msg}");
    assert!(matches!(err, HierarchyError::Topology { .. }));
    assert!(msg.contains("ico.npz") && msg.contains("2562") && msg.contains("13718"), "{msg}");
    // the same vertex count with other triangles is refused too
    let mut flipped = f.clone();
    flipped[0].swap(1, 2);
    assert!(matches!(
        Hierarchy::load_for(&path, v.len(), &flipped),
        Err(HierarchyError::Topology { .. })
    ));
}

#[test]
fn open_meshes_keep_their_border_and_never_fold_over() {
    let (v, f) = grid(40);
    let h = Hierarchy::build(&v, &f, DEFAULT_LEVELS).expect("a grid hierarchy");
    let counts: Vec<usize> = (0..h.levels()).map(|l| h.vertex_count(l)).collect();
    println!("grid levels: {counts:?}");
    assert_eq!(counts[1], 400);
    check_invariants(&h, &v);
    for l in 0..h.levels() {
        let p = positions(&h, l, &v);
        for t in h.faces(l) {
            let n =
                (p[t[1] as usize] - p[t[0] as usize]).cross(p[t[2] as usize] - p[t[0] as usize]);
            assert!(n.y > 0.0, "level {l}: triangle {t:?} folded over (normal {n})");
        }
        // the four corners survive every level and the outline stays the unit square
        let (lo, hi) = p.iter().fold((Vec3::MAX, Vec3::MIN), |(a, b), q| (a.min(*q), b.max(*q)));
        assert!(lo.x == 0.0 && lo.z == 0.0 && hi.x == 1.0 && hi.z == 1.0, "level {l}");
        let e = edges(h.faces(l));
        assert!(e.values().all(|&c| c <= 2), "level {l}: a non-manifold edge");
    }
    // 1-rings of boundary vertices are open fans: still one path of adjacent vertices
    let rings = ordered_rings(h.vertex_count(1), h.faces(1));
    let nb = neighbour_sets(h.vertex_count(1), h.faces(1));
    for (v, ring) in rings.iter().enumerate() {
        assert_eq!(ring.iter().copied().collect::<BTreeSet<_>>(), nb[v]);
        for w in ring.windows(2) {
            assert!(nb[w[0] as usize].contains(&w[1]), "vertex {v}: {ring:?}");
        }
    }
}

#[test]
fn decimate_snapshots_are_nested_selections() {
    let (v, f) = icosphere(3);
    let snaps = decimate(&v, &f, &[300, 100, 4]).expect("decimates");
    assert_eq!(snaps[0].kept.len(), 300);
    assert_eq!(snaps[1].kept.len(), 100);
    // a closed genus-0 mesh stops at a tetrahedron
    assert_eq!(snaps[2].kept.len(), 4);
    assert_eq!(snaps[2].faces.len(), 4);
    for w in snaps.windows(2) {
        let finer: BTreeSet<u32> = w[0].kept.iter().copied().collect();
        assert!(w[1].kept.iter().all(|k| finer.contains(k)));
    }
    let bad = decimate(&v, &[[0, 1, 9999]], &[3]).expect_err("an index out of range");
    assert!(bad.to_string().contains("9999"), "{bad}");
}

#[test]
fn tiny_or_broken_meshes_are_errors_not_panics() {
    let (v, f) = icosphere(0);
    // 12 vertices: the coarser levels stop at the spiral length
    let h = Hierarchy::build(&v, &f, 3).expect("a 12-vertex hierarchy");
    println!("icosahedron levels: {:?}", (0..3).map(|l| h.vertex_count(l)).collect::<Vec<_>>());
    check_invariants(&h, &v);
    assert!(Hierarchy::build(&v[..8], &[[0, 1, 2]], 2).is_err(), "8 vertices < spiral");
    assert!(Hierarchy::build(&v, &[[0, 1, 12]], 2).is_err(), "an index out of range");
    let mut nan = v.clone();
    nan[3].x = f32::NAN;
    assert!(Hierarchy::build(&nan, &f, 2).is_err(), "a NaN vertex");
    assert!(Hierarchy::build(&v, &f, 0).is_err(), "no levels");
}

#[test]
fn truncated_or_corrupt_files_are_errors() {
    let (v, f) = icosphere(3);
    let h = Hierarchy::build(&v, &f, 4).expect("builds");
    let dir = tempfile::tempdir().expect("a temp dir");
    let good = dir.path().join("good.npz");
    h.save(&good).expect("saves");
    let bytes = std::fs::read(&good).expect("reads");
    let bad = dir.path().join("bad.npz");
    for cut in [0, 10, 100, bytes.len() / 3, bytes.len() / 2, bytes.len() - 30, bytes.len() - 1] {
        std::fs::write(&bad, &bytes[..cut]).expect("writes");
        let e = Hierarchy::load(&bad).expect_err("a truncated file");
        assert!(e.to_string().contains("bad.npz"), "{e}");
    }
    // flipped bytes anywhere: an error or (if the flip lands in slack) the same hierarchy
    let mut errors = 0;
    for k in 0..64 {
        let mut b = bytes.clone();
        let at = (k * 7919 + 13) % b.len();
        b[at] ^= 0x5a;
        std::fs::write(&bad, &b).expect("writes");
        match Hierarchy::load(&bad) {
            Err(_) => errors += 1,
            Ok(loaded) => assert!(loaded == h, "a corrupt file read as another hierarchy"),
        }
    }
    assert!(errors > 32);
    let e = Hierarchy::load(&dir.path().join("missing.npz")).expect_err("no file");
    assert!(e.to_string().contains("missing.npz"));
    // a well-formed archive with a wrong version or inconsistent content
    let write = |name: &str, meta: Vec<u32>, spiral_shift: bool| {
        let path = dir.path().join(name);
        let file = std::fs::File::create(&path).expect("creates");
        let mut z = ndarray_npy::NpzWriter::new(file);
        z.add_array("meta", &ndarray::Array1::from(meta)).expect("meta");
        z.add_array("counts", &ndarray::Array1::from(vec![12u32])).expect("counts");
        let faces: Vec<u32> = (0..10u32).flat_map(|i| [i, i + 1, i + 2]).collect();
        let faces = ndarray::Array2::from_shape_vec((10, 3), faces).expect("faces");
        z.add_array("faces_0", &faces).expect("faces");
        let spirals: Vec<u32> = (0..12u32)
            .flat_map(|v| (0..9).map(move |k| (v + k + spiral_shift as u32) % 12))
            .collect();
        z.add_array("spirals_0", &ndarray::Array2::from_shape_vec((12, 9), spirals).expect("s"))
            .expect("spirals");
        z.finish().expect("finishes");
        path
    };
    let ok = write("one_level.npz", vec![1, 1, 9, 12, 0, 0], false);
    assert_eq!(Hierarchy::load(&ok).expect("a one-level file").vertex_count(0), 12);
    let e = Hierarchy::load(&write("v99.npz", vec![99, 1, 9, 12, 0, 0], false))
        .expect_err("version 99");
    assert!(e.to_string().contains("v99.npz") && e.to_string().contains("version 99"), "{e}");
    let e = Hierarchy::load(&write("shifted.npz", vec![1, 1, 9, 12, 0, 0], true))
        .expect_err("spirals that do not start at their vertex");
    assert!(e.to_string().contains("spiral 0"), "{e}");
    let e = Hierarchy::load(&write("two.npz", vec![1, 2, 9, 12, 0, 0], false))
        .expect_err("two levels announced, one stored");
    println!("{e}");
}
