//! Scene import with semantics (OBJ, glTF), frame options and warnings, bad input, and the BVH
//! against brute force.

use glam::{Vec3, Vec3A};
use posa::bvh::{TriangleBvh, closest_on_triangle};
use posa::scene::labels::{CLASSES, class_id};
use posa::scene::{ImportOptions, LabelSource, Scene, UpAxis};
use std::path::Path;

const ROOM_OBJ: &str = "mtllib room.mtl
o floor_main
v 0 0 0
v 4 0 0
v 4 0 3
v 0 0 3
usemtl wood
f 1 3 2
f 1 4 3
o Couch_01
v 1 0 1
v 2 0 1
v 2 0.5 1
v 1 0.5 1
usemtl fabric
f 5 6 7 8
g mesh_17
v 3 0 0
v 3.5 0 0
v 3.5 1 0
f 9 10 11
";

const ROOM_MTL: &str = "newmtl wood
Kd 0.6 0.4 0.2
newmtl fabric
Kd 0.2 0.3 0.8
";

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn label_of(scene: &Scene, part: &str) -> &'static str {
    let p = scene.parts.iter().find(|p| p.name == part).unwrap_or_else(|| panic!("no part {part}"));
    CLASSES[p.label as usize]
}

#[test]
fn obj_parts_label_themselves_from_names() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "room.mtl", ROOM_MTL);
    let obj = write(dir.path(), "room.obj", ROOM_OBJ);
    let scene = Scene::import(&obj, &ImportOptions::default()).unwrap();
    assert_eq!(scene.parts.len(), 3);
    assert_eq!(scene.triangles.len(), 2 + 2 + 1);
    assert_eq!(label_of(&scene, "floor_main"), "floor");
    assert_eq!(label_of(&scene, "Couch_01"), "sofa");
    assert_eq!(label_of(&scene, "mesh_17"), "unlabeled");
    let couch = scene.parts.iter().find(|p| p.name == "Couch_01").unwrap();
    assert_eq!(couch.names, vec!["Couch_01".to_string(), "fabric".to_string()]);
    assert!((couch.base_color[2] - 0.8).abs() < 1e-6);
    assert!(matches!(&couch.label_source, LabelSource::Name { synonym, .. } if synonym == "couch"));
    assert!(
        scene.warnings.iter().any(|w| w.contains("unlabeled") && w.contains("mesh_17")),
        "{:?}",
        scene.warnings
    );
    // painting a label by hand
    let mut scene = scene;
    let i = scene.parts.iter().position(|p| p.name == "mesh_17").unwrap();
    scene.set_part_label(i, class_id("cabinet").unwrap()).unwrap();
    assert_eq!(label_of(&scene, "mesh_17"), "cabinet");
    assert_eq!(scene.parts[i].label_source, LabelSource::Override);
    assert!(scene.set_part_label(i, 42).is_err());
    assert!(scene.set_part_label(99, 1).is_err());
}

#[test]
fn missing_mtl_warns_and_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let obj = write(dir.path(), "room.obj", ROOM_OBJ);
    let scene = Scene::import(&obj, &ImportOptions::default()).unwrap();
    assert_eq!(scene.triangles.len(), 5);
    assert!(
        scene.warnings.iter().any(|w| w.contains("materials not loaded")),
        "{:?}",
        scene.warnings
    );
}

#[test]
fn z_up_and_centimetres_convert_once_and_are_detected() {
    let dir = tempfile::tempdir().unwrap();
    // a 400 x 300 cm floor in the XY plane (z-up, centimetres)
    let obj = write(
        dir.path(),
        "zup.obj",
        "o floor\nv 0 0 0\nv 400 0 0\nv 400 300 0\nv 0 300 0\nf 1 2 3\nf 1 3 4\n",
    );
    let raw = Scene::import(&obj, &ImportOptions::default()).unwrap();
    assert!(raw.warnings.iter().any(|w| w.contains("--up z")), "{:?}", raw.warnings);
    assert!(raw.warnings.iter().any(|w| w.contains("--scale 0.01")), "{:?}", raw.warnings);
    let opts = ImportOptions { up: UpAxis::Z, scale: 0.01, ..Default::default() };
    let s = Scene::import(&obj, &opts).unwrap();
    let (lo, hi) = s.bounds();
    assert!((hi - lo - Vec3::new(4.0, 0.0, 3.0)).length() < 1e-5, "{lo} {hi}");
    assert!(
        s.warnings.iter().all(|w| !w.contains("--up") && !w.contains("--scale")),
        "{:?}",
        s.warnings
    );
}

#[test]
fn bad_scene_files_give_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let check = |name: &str, text: &str, words: &[&str]| {
        let p = write(dir.path(), name, text);
        let e = Scene::import(&p, &ImportOptions::default()).unwrap_err().to_string();
        assert!(e.contains(name), "{e}");
        for w in words {
            assert!(e.contains(w), "`{e}` should mention `{w}`");
        }
    };
    check("empty.obj", "", &["no triangles"]);
    check("nan.obj", "o a\nv 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", &["non-finite"]);
    check("oob.obj", "o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", &[]);
    check("junk.gltf", "{ not json", &["glTF"]);
    check("scene.stl", "solid x", &["unsupported", ".obj"]);
    let degenerate = write(
        dir.path(),
        "flat.obj",
        "o a\nv 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n",
    );
    let s = Scene::import(&degenerate, &ImportOptions::default()).unwrap();
    assert_eq!(s.triangles.len(), 1);
    assert!(s.warnings.iter().any(|w| w.contains("degenerate")));
    let big = ImportOptions { max_triangles: 1, ..Default::default() };
    let p =
        write(dir.path(), "big.obj", "o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n");
    let e = Scene::import(&p, &big).unwrap_err().to_string();
    assert!(e.contains("big.obj") && e.contains("refusing"), "{e}");
    // a PLY whose header claims 50 M faces is refused from the header, before any payload is
    // read or allocated (the file itself is a few bytes)
    let huge = write(
        dir.path(),
        "huge.ply",
        "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n\
         property float y\nproperty float z\nelement face 50000000\n\
         property list uchar int vertex_indices\nend_header\n",
    );
    let e = Scene::import(&huge, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("huge.ply") && e.contains("50000000 faces"), "{e}");
    // found by the fuzzer: 1.66 G vertices with no properties take no bytes, so a parser made
    // them from nothing until memory ran out; and counts the file is too short to hold
    let bare = "ply\nformat binary_little_endian 1.0\nelement vertex 1659873024\nend_header\n";
    let p = write(dir.path(), "bare.ply", bare);
    let e = Scene::import(&p, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("bare.ply") && e.contains("no x, y, z"), "{e}");
    let p = write(dir.path(), "nothing.ply", &bare.replace("vertex", "edge"));
    let e = Scene::import(&p, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("nothing.ply") && e.contains("no properties"), "{e}");
    let short = "ply\nformat ascii 1.0\nelement vertex 40000000\nproperty float x\n\
                 property float y\nproperty float z\nend_header\n0 0 0\n";
    let p = write(dir.path(), "short.ply", short);
    let e = Scene::import(&p, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("short.ply") && e.contains("truncated"), "{e}");
    let many = short.replace("40000000", "70000000");
    let p = write(dir.path(), "many.ply", &many);
    let e = Scene::import(&p, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("many.ply") && e.contains("70000000 vertices"), "{e}");
}

fn gltf_json(extensions_required: &str) -> String {
    // a parent node translated by (1, 0, 0) holding a child scaled by 2 with a one-triangle mesh
    format!(
        r#"{{"asset":{{"version":"2.0"}},{extensions_required}
        "scene":0,"scenes":[{{"nodes":[0]}}],
        "nodes":[{{"name":"group","translation":[1,0,0],"children":[1]}},{{"name":"oak_chair_1","scale":[2,2,2],"mesh":0}}],
        "meshes":[{{"name":"mesh_a","primitives":[{{"attributes":{{"POSITION":0}},"material":0}}]}}],
        "materials":[{{"name":"varnish","pbrMetallicRoughness":{{"baseColorFactor":[0.5,0.25,0.1,1]}}}}],
        "buffers":[{{"uri":"tri.bin","byteLength":36}}],
        "bufferViews":[{{"buffer":0,"byteLength":36}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}]}}"#
    )
}

#[test]
fn gltf_nodes_keep_their_transforms_names_and_colours() {
    let dir = tempfile::tempdir().unwrap();
    let tri: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    std::fs::write(dir.path().join("tri.bin"), bytemuck::cast_slice(&tri)).unwrap();
    let p = write(dir.path(), "room.gltf", &gltf_json(""));
    let s = Scene::import(&p, &ImportOptions::default()).unwrap();
    assert_eq!(s.parts.len(), 1);
    assert_eq!(s.parts[0].names, vec!["oak_chair_1", "mesh_a", "varnish"]);
    assert_eq!(label_of(&s, "oak_chair_1"), "chair");
    assert_eq!(s.parts[0].base_color, [0.5, 0.25, 0.1, 1.0]);
    // parent translation then child scale: (1,0,0) -> 1 + 2*1 = 3
    assert!(
        s.vertices.iter().any(|v| (*v - Vec3::new(3.0, 0.0, 0.0)).length() < 1e-6),
        "{:?}",
        s.vertices
    );
    assert!(s.vertices.iter().any(|v| (*v - Vec3::new(1.0, 2.0, 0.0)).length() < 1e-6));

    let p = write(
        dir.path(),
        "draco.gltf",
        &gltf_json(
            r#""extensionsUsed":["KHR_draco_mesh_compression"],"extensionsRequired":["KHR_draco_mesh_compression"],"#,
        ),
    );
    let e = Scene::import(&p, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("draco.gltf") && e.contains("KHR_draco_mesh_compression"), "{e}");
}

#[test]
fn our_own_glb_export_imports_back() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bed.glb");
    let mesh = posa::export::MeshExport {
        name: "bed_frame".into(),
        positions: vec![Vec3::ZERO, Vec3::X, Vec3::Z, Vec3::new(1.0, 0.0, 1.0)],
        triangles: vec![[0, 2, 1], [1, 2, 3]],
        base_color: [0.3, 0.3, 0.3, 1.0],
        ..Default::default()
    };
    posa::export::write_glb(&p, &[mesh]).unwrap();
    let s = Scene::import(&p, &ImportOptions::default()).unwrap();
    assert_eq!(label_of(&s, "bed_frame"), "bed");
    assert_eq!(s.triangles.len(), 2);
}

fn lcg(seed: &mut u64) -> f32 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*seed >> 40) as f32 / (1u64 << 24) as f32
}

fn random_soup(n: usize, seed: u64) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut s = seed;
    let mut v = Vec::new();
    let mut t = Vec::new();
    for i in 0..n {
        let c = Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 4.0;
        for _ in 0..3 {
            v.push(c + (Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) - 0.5) * 0.3);
        }
        t.push([3 * i as u32, 3 * i as u32 + 1, 3 * i as u32 + 2]);
    }
    (v, t)
}

#[test]
fn nearest_triangle_matches_brute_force() {
    let (v, t) = random_soup(2000, 7);
    let bvh = TriangleBvh::build(&v, &t);
    assert_eq!(bvh.len(), 2000);
    let mut s = 99u64;
    for _ in 0..300 {
        let q = Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 5.0 - 0.5;
        let bd = t
            .iter()
            .map(|tri| {
                let [a, b, c] = tri.map(|k| Vec3A::from(v[k as usize]));
                (closest_on_triangle(Vec3A::from(q), a, b, c) - Vec3A::from(q)).length()
            })
            .fold(f32::MAX, f32::min);
        let n = bvh.nearest(q, f32::INFINITY).unwrap();
        assert!((n.distance - bd).abs() < 1e-5, "{} vs {bd}", n.distance);
        assert!((n.point - q).length() - n.distance < 1e-5);
        // a bounded query that cannot reach the mesh finds nothing
        if bd > 1e-4 {
            assert!(bvh.nearest(q, bd * 0.5).is_none());
        }
    }
}

#[test]
fn ray_casts_match_brute_force() {
    let (v, t) = random_soup(1500, 3);
    let bvh = TriangleBvh::build(&v, &t);
    let mut s = 5u64;
    let mut hits = 0;
    for _ in 0..300 {
        let o = Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 4.0;
        let d = (Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) - 0.5).normalize();
        // brute force, Moller-Trumbore
        let mut best = f32::INFINITY;
        for tri in &t {
            let [a, b, c] = tri.map(|k| v[k as usize]);
            let (e1, e2) = (b - a, c - a);
            let pv = d.cross(e2);
            let det = e1.dot(pv);
            if det.abs() < 1e-12 {
                continue;
            }
            let tv = o - a;
            let u = tv.dot(pv) / det;
            let qv = tv.cross(e1);
            let w = d.dot(qv) / det;
            let tt = e2.dot(qv) / det;
            if u >= 0.0 && w >= 0.0 && u + w <= 1.0 && tt > 0.0 && tt < best {
                best = tt;
            }
        }
        match bvh.ray_cast(o, d, 100.0) {
            Some(h) => {
                hits += 1;
                assert!((h.t - best).abs() < 1e-4, "{} vs {best}", h.t);
                assert!((h.point - (o + d * h.t)).length() < 1e-5);
            }
            None => assert!(best.is_infinite(), "missed a hit at {best}"),
        }
    }
    assert!(hits > 30, "{hits}");
    assert!(TriangleBvh::build(&[], &[]).ray_cast(Vec3::ZERO, Vec3::X, 1.0).is_none());
}

const PLY_ASCII: &str = "ply
format ascii 1.0
comment a floor quad and a chair triangle, object ids per face
element vertex 7
property float x
property float y
property float z
element face 2
property list uchar int vertex_indices
property int object_id
end_header
0 0 0
2 0 0
2 0 2
0 0 2
1 0 1
1.5 0 1
1 0.5 1
4 0 1 2 3 7
3 4 5 6 12
";

#[test]
fn ply_parts_come_from_ids_and_names_files() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "scan.ply", PLY_ASCII);
    let s = Scene::import(&p, &ImportOptions::default()).unwrap();
    assert_eq!(s.parts.len(), 2);
    assert_eq!(s.triangles.len(), 3, "the quad is fanned into two triangles");
    assert!(s.parts.iter().all(|p| p.label == posa::scene::labels::UNLABELED));
    write(dir.path(), "scan.names.json", r#"{"7": "floor", "12": "office_chair"}"#);
    let s = Scene::import(&p, &ImportOptions::default()).unwrap();
    assert_eq!(label_of(&s, "floor"), "floor");
    assert_eq!(label_of(&s, "office_chair"), "chair");
    assert_eq!(s.parts[1].names, vec!["office_chair", "object_id_12"]);
}

#[test]
fn binary_ply_with_per_vertex_labels() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty ushort label\nelement face 2\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
    for (p, l) in [([0f32, 0., 0.], 3u16), ([1., 0., 0.], 3), ([0., 1., 0.], 3), ([5., 0., 0.], 9)]
    {
        for c in p {
            bytes.extend(c.to_le_bytes());
        }
        bytes.extend(l.to_le_bytes());
    }
    for f in [[0u32, 1, 2], [3, 1, 2]] {
        bytes.push(3);
        for i in f {
            bytes.extend(i.to_le_bytes());
        }
    }
    let p = dir.path().join("scannet.ply");
    std::fs::write(&p, &bytes).unwrap();
    let s = Scene::import(&p, &ImportOptions::default()).unwrap();
    let names: Vec<&str> = s.parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["label_3", "label_9"]);
    assert_eq!(s.vertices.len(), 6, "each part holds the vertices it uses");

    // truncated data and out-of-range indices are errors naming the file
    let cut = dir.path().join("cut.ply");
    std::fs::write(&cut, &bytes[..bytes.len() - 7]).unwrap();
    let e = Scene::import(&cut, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("cut.ply"), "{e}");
    let mut bad = bytes.clone();
    let n = bad.len();
    bad[n - 4..].copy_from_slice(&77u32.to_le_bytes());
    let oob = dir.path().join("oob.ply");
    std::fs::write(&oob, &bad).unwrap();
    let e = Scene::import(&oob, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("oob.ply") && e.contains("77") && e.contains("out of range"), "{e}");
    let junk =
        write(dir.path(), "junk.ply", "ply\nformat ascii 1.0\nelement vertex two\nend_header\n");
    assert!(
        Scene::import(&junk, &ImportOptions::default())
            .unwrap_err()
            .to_string()
            .contains("junk.ply")
    );
}

/// The demo room's GLB damaged in 300 ways, one to three numbers of its JSON each (accessor
/// indices, component types, counts): every import gives a scene or an error naming the file,
/// never a panic.
#[test]
fn mutated_gltf_files_give_errors_not_panics() {
    let glb =
        std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mutated.glb");
    let mut state = 7u64;
    let (mut errors, mut panics) = (0, Vec::new());
    for k in 0..300 {
        let choices: Vec<u8> =
            (0..9).map(|_| posa::seed::splitmix_next(&mut state) as u8).collect();
        let bytes = posa::fuzzing::mutate_glb(&glb, &choices).expect("the demo room is a GLB");
        std::fs::write(&path, &bytes).unwrap();
        let options = ImportOptions { max_triangles: 200_000, ..Default::default() };
        match std::panic::catch_unwind(|| Scene::import(&path, &options)) {
            Ok(Ok(_)) => {}
            Ok(Err(e)) => {
                errors += 1;
                assert!(e.to_string().contains("mutated.glb"), "{e}");
            }
            Err(_) => panics.push(k),
        }
    }
    eprintln!("{errors} of 300 mutated files refused with an error");
    assert!(panics.is_empty(), "the import panicked on mutations {panics:?}");
    assert!(errors > 20, "only {errors} mutations were refused: the mutations do little");
}

/// The demo room's GLB with its JSON edited by `edit`.
fn demo_glb_with(edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let glb =
        std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb")).unwrap();
    let len = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let mut json: serde_json::Value = serde_json::from_slice(&glb[20..20 + len]).unwrap();
    edit(&mut json);
    let mut text = serde_json::to_string(&json).unwrap();
    while !text.len().is_multiple_of(4) {
        text.push(' ');
    }
    let rest = &glb[20 + len..];
    let mut out = b"glTF".to_vec();
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&((20 + text.len() + rest.len()) as u32).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(text.as_bytes());
    out.extend_from_slice(rest);
    out
}

#[test]
fn a_node_graph_that_is_not_a_tree_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("graph.glb");
    let import = |bytes: Vec<u8>| {
        std::fs::write(&path, bytes).unwrap();
        Scene::import(&path, &ImportOptions::default()).map(|_| ()).unwrap_err().to_string()
    };
    // the untouched file imports (the edits below are what is refused)
    std::fs::write(&path, demo_glb_with(|_| {})).unwrap();
    assert!(Scene::import(&path, &ImportOptions::default()).is_ok());
    // the root's first child lists the root as its child: a cycle
    let e = import(demo_glb_with(|j| {
        j["nodes"][0]["children"] = serde_json::json!([1]);
        j["nodes"][1]["children"] = serde_json::json!([0]);
    }));
    assert!(e.contains("graph.glb") && e.contains("cycle"), "{e}");
    // a node that is its own child
    let e = import(demo_glb_with(|j| j["nodes"][0]["children"] = serde_json::json!([0])));
    assert!(e.contains("its own child"), "{e}");
    // a node with two parents
    let e = import(demo_glb_with(|j| {
        j["nodes"][0]["children"] = serde_json::json!([2]);
        j["nodes"][1]["children"] = serde_json::json!([2]);
    }));
    assert!(e.contains("two parents"), "{e}");
    // a scene root that is also a child
    let e = import(demo_glb_with(|j| j["nodes"][0]["children"] = serde_json::json!([1])));
    assert!(e.contains("node 1 is a root of scene 0 and a child of node 0"), "{e}");
    // a child past the nodes
    let e = import(demo_glb_with(|j| j["nodes"][0]["children"] = serde_json::json!([99999])));
    assert!(e.contains("node 99999"), "{e}");
}
