//! Helpers shared by the integration tests: synthetic SMPL-X files of the real schema.
#![allow(dead_code, reason = "each test binary uses a different part of these helpers")]

pub mod room;

use glam::Vec3;
use ndarray::{Array1, Array2, Array3};
use ndarray_npy::NpzWriter;
use std::collections::BTreeMap;
use std::path::Path;

/// A BVH file whose one joint is nobody's: a capture no body joint maps onto.
pub const ROBOT_BVH: &str = "HIERARCHY\nROOT Base\n{\nOFFSET 0 0 0\nCHANNELS 0\nEnd Site\n{\n\
                             OFFSET 0 1 0\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n\n";

/// Checks glTF files with the Khronos validator (`tools/gltf`): none may have an error. Returns
/// whether it ran: where the validator is not installed it is skipped with a message, except
/// in CI, which must install it.
pub fn validate_gltf<P: AsRef<Path>>(files: &[P]) -> bool {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    if !root.join("tools/gltf/node_modules/gltf-validator").exists() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install the validator: npm ci --prefix tools/gltf"
        );
        eprintln!("skipped the validator: run `npm ci --prefix tools/gltf` to install it");
        return false;
    }
    let o = std::process::Command::new("node")
        .arg(root.join("tools/gltf/validate.mjs"))
        .args(files.iter().map(AsRef::as_ref))
        .output()
        .expect("node runs");
    let report = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "the validator found errors:\n{report}");
    assert_eq!(report.matches(": 0 errors").count(), files.len(), "{report}");
    true
}

/// SMPL-X's kinematic tree (55 joints), parents; the root's is stored as u32::MAX like the real
/// files do.
pub fn smplx_parents() -> Vec<i64> {
    let mut p: Vec<i64> =
        vec![-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19];
    p.extend([15, 15, 15]);
    for wrist in [20, 21] {
        let base = p.len() as i64;
        for finger in 0..5 {
            let first = base + finger * 3;
            p.extend([wrist, first, first + 1]);
        }
    }
    assert_eq!(p.len(), 55);
    p
}

/// A vertex beyond the joint markers: its position and its (joint, weight) influences.
pub type ExtraVertex = ([f32; 3], Vec<(usize, f32)>);

/// What goes into a synthetic SMPL-X file. Vertex `j < 55` is joint `j`'s marker (the regressor
/// picks it, it is skinned to that joint alone); `extra` vertices follow with their weights.
pub struct Synthetic {
    pub joints: Vec<[f32; 3]>,
    pub extra: Vec<ExtraVertex>,
    /// (component, vertex, offset): entries of shapedirs (V, 3, 20).
    pub shapedirs: Vec<(usize, usize, [f32; 3])>,
    /// (feature, vertex, offset): entries of posedirs (V, 3, 486).
    pub posedirs: Vec<(usize, usize, [f32; 3])>,
    pub hands_mean: [f32; 45],
    /// Triangles (indices into all vertices, markers first); three small ones when empty.
    pub faces: Vec<[u32; 3]>,
}

impl Synthetic {
    pub fn new(joints: Vec<[f32; 3]>) -> Self {
        Self {
            joints,
            extra: Vec::new(),
            shapedirs: Vec::new(),
            posedirs: Vec::new(),
            hands_mean: [0.0; 45],
            faces: Vec::new(),
        }
    }

    pub fn vertex_count(&self) -> usize {
        55 + self.extra.len()
    }

    pub fn write(&self, path: &Path) {
        let nv = self.vertex_count();
        let mut v = Array2::<f32>::zeros((nv, 3));
        let mut weights = Array2::<f32>::zeros((nv, 55));
        let mut jr = Array2::<f32>::zeros((55, nv));
        for (j, p) in self.joints.iter().enumerate() {
            for c in 0..3 {
                v[[j, c]] = p[c];
            }
            weights[[j, j]] = 1.0;
            jr[[j, j]] = 1.0;
        }
        for (i, (p, w)) in self.extra.iter().enumerate() {
            for c in 0..3 {
                v[[55 + i, c]] = p[c];
            }
            for &(j, x) in w {
                weights[[55 + i, j]] = x;
            }
        }
        let mut sd = Array3::<f32>::zeros((nv, 3, 20));
        for &(k, vi, o) in &self.shapedirs {
            for c in 0..3 {
                sd[[vi, c, k]] = o[c];
            }
        }
        let mut pd = Array3::<f32>::zeros((nv, 3, 486));
        for &(k, vi, o) in &self.posedirs {
            for c in 0..3 {
                pd[[vi, c, k]] = o[c];
            }
        }
        let f = if self.faces.is_empty() {
            Array2::<u32>::from_shape_vec((3, 3), vec![0, 1, 2, 1, 2, 3, 2, 3, 4]).unwrap()
        } else {
            let flat = self.faces.iter().flatten().copied().collect();
            Array2::<u32>::from_shape_vec((self.faces.len(), 3), flat).unwrap()
        };
        let mut kt = Array2::<u32>::zeros((2, 55));
        for (j, p) in smplx_parents().iter().enumerate() {
            kt[[0, j]] = if *p < 0 { u32::MAX } else { *p as u32 };
            kt[[1, j]] = j as u32;
        }
        let mut comps = Array2::<f32>::zeros((45, 45));
        for i in 0..45 {
            comps[[i, i]] = 1.0;
        }
        let file = std::fs::File::create(path).unwrap();
        let mut z = NpzWriter::new_compressed(file);
        z.add_array("v_template", &v.mapv(|x| x as f64)).unwrap(); // real files are float64
        z.add_array("f", &f).unwrap();
        z.add_array("shapedirs", &sd).unwrap();
        z.add_array("posedirs", &pd).unwrap();
        z.add_array("J_regressor", &jr).unwrap();
        z.add_array("weights", &weights).unwrap();
        z.add_array("kintree_table", &kt).unwrap();
        for s in ["l", "r"] {
            z.add_array(format!("hands_components{s}"), &comps).unwrap();
            z.add_array(format!("hands_mean{s}"), &Array1::from(self.hands_mean.to_vec())).unwrap();
        }
        z.finish().unwrap();
    }
}

/// An SMPL-X file of a body like the default one, for a user's SMPL-X model (licensed, not
/// here): the default body's level-1 mesh (3430 vertices) in its T-pose, each vertex skinned
/// rigidly to the joint whose bone (joint to child) passes nearest, on the default body's
/// skeleton. Another topology, another vertex count, the same parameters.
pub fn smplx_like_default_body(path: &Path) {
    smplx_like_default_body_at(path, Vec3::ZERO);
}

/// [`smplx_like_default_body`] with its rest frame moved by `shift` (a real SMPL-X model's
/// origin is near its pelvis, the default body's at its feet).
pub fn smplx_like_default_body_at(path: &Path, shift: Vec3) {
    use posa::body::{Body, BodyParams, DefaultBody};
    let body = DefaultBody::bundled().unwrap();
    let h = posa::mesh::Hierarchy::bundled().unwrap();
    let rest = body.pose(&BodyParams::default()).unwrap();
    let parents = smplx_parents();
    let mut joints = chain_joints();
    for (j, p) in rest.body_joints.iter().enumerate() {
        joints[j] = (*p + shift).to_array();
    }
    // the hand and face joints sit at their parents (they do not move in a body pose)
    for j in 22..55 {
        joints[j] = joints[parents[j] as usize];
    }
    let bones: Vec<(usize, usize)> = (1..22).map(|j| (parents[j] as usize, j)).collect();
    let leaves = [10, 11, 15, 20, 21];
    let joint = |j: usize| Vec3::from_array(joints[j]);
    let idx = h.full_indices(1);
    let extra = idx
        .iter()
        .map(|&i| {
            let v = rest.vertices[i as usize] + shift;
            let mut best = (f32::INFINITY, 0usize);
            for &(p, c) in &bones {
                let (a, b) = (joint(p), joint(c));
                let t = ((v - a).dot(b - a) / (b - a).length_squared().max(1e-12)).clamp(0.0, 1.0);
                let d = (a + (b - a) * t).distance(v);
                let owner = if t >= 1.0 && leaves.contains(&c) { c } else { p };
                if d < best.0 {
                    best = (d, owner);
                }
            }
            (v.to_array(), vec![(best.1, 1.0)])
        })
        .collect();
    let faces = h.faces(1).iter().map(|f| f.map(|k| k + 55)).collect();
    Synthetic { extra, faces, ..Synthetic::new(joints) }.write(path);
}

/// Joints for a small synthetic skeleton: each joint a little away from its parent.
pub fn chain_joints() -> Vec<[f32; 3]> {
    let parents = smplx_parents();
    let mut j = vec![[0f32; 3]; 55];
    for i in 1..55 {
        let p = j[parents[i] as usize];
        j[i] = [p[0] + 0.01 * (i % 3) as f32, p[1] + 0.05, p[2] + 0.002 * i as f32];
    }
    j
}

/// A subdivided icosahedron on the unit sphere: 10 * 4^k + 2 vertices.
pub fn icosphere(subdivisions: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Vec3::from_array(*p).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid: BTreeMap<(u32, u32), u32> = BTreeMap::new();
        let mut next = Vec::with_capacity(f.len() * 4);
        for tri in &f {
            let mut m = [0u32; 3];
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                m[k] = *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                    v.len() as u32 - 1
                });
            }
            next.push([tri[0], m[0], m[2]]);
            next.push([tri[1], m[1], m[0]]);
            next.push([tri[2], m[2], m[1]]);
            next.push([m[0], m[1], m[2]]);
        }
        f = next;
    }
    (v, f)
}
