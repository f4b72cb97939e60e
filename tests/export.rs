//! Export of a populated scene (the demo room and two posed bodies) as `.glb` and `.gltf` +
//! `.bin`, read back with the `gltf` crate, with `read_exported` and as a scene.

use glam::{Mat4, Vec3};
use posa::body::{Body, DefaultBody, place_on_ground};
use posa::export::{MeshExport, Populated, read_exported, scene_meshes, write_populated};
use posa::scene::labels::{CLASSES, class_id};
use posa::scene::{ImportOptions, LabelSource, Scene};
use std::path::{Path, PathBuf};
use std::process::Command;

const ROOM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb");

/// The class the relabelled part gets by hand.
const HAND_SET: &str = "stool";

/// The demo room with its first part relabelled by hand, and two bodies sitting upright (the
/// second with contact colours).
fn populated() -> (Scene, usize, Vec<MeshExport>) {
    let mut scene = Scene::import(Path::new(ROOM), &ImportOptions::default()).unwrap();
    let relabelled = 0;
    let label = class_id(HAND_SET).unwrap();
    assert_ne!(scene.parts[relabelled].label, label, "the hand-set class must differ");
    scene.set_part_label(relabelled, label).unwrap();

    let body = DefaultBody::bundled().unwrap();
    let library = posa::pose::PoseLibrary::bundled().unwrap();
    let params = library.get("sit_upright").unwrap().to_params();
    let mut bodies = Vec::new();
    for (k, (at, yaw)) in
        [(Vec3::new(1.0, 0.0, 1.5), 0.0), (Vec3::new(3.0, 0.0, 2.0), 2.5)].into_iter().enumerate()
    {
        let (placed, posed) = place_on_ground(&body, &params, at, yaw).unwrap();
        let colors = (k == 1).then(|| {
            posed
                .vertices
                .iter()
                .map(|v| if v.y < 0.05 { [235, 80, 160] } else { [60, 90, 220] })
                .collect()
        });
        bodies.push(MeshExport {
            name: format!("person_{}", k + 1),
            positions: posed.vertices,
            triangles: body.faces().to_vec(),
            colors,
            base_color: [0.8, 0.62, 0.52, 1.0],
            extras: Some(serde_json::json!({ "posa": {
                "kind": "body",
                "body": body.name(),
                "pose": "sit_upright",
                "params": placed,
            }})),
        });
    }
    (scene, relabelled, bodies)
}

/// Writes the populated room as `name` (.glb or .gltf) in `dir`.
fn export(dir: &Path, name: &str, scene: &Scene, bodies: &[MeshExport]) -> PathBuf {
    let path = dir.join(name);
    write_populated(
        &path,
        &Populated { scene: Some(scene), bodies, body_textures: &[], body_skins: &[] },
    )
    .unwrap();
    path
}

#[test]
fn glb_and_gltf_read_back_with_the_gltf_crate() {
    let (scene, _, bodies) = populated();
    let parts = scene_meshes(&scene);
    assert_eq!(parts.len(), scene.parts.len(), "every demo-room part has triangles");
    let expected: Vec<&MeshExport> = parts.iter().chain(&bodies).collect();
    let dir = tempfile::tempdir().unwrap();
    for name in ["room.glb", "room.gltf"] {
        let path = export(dir.path(), name, &scene, &bodies);
        if name.ends_with(".gltf") {
            assert!(dir.path().join("room.bin").exists(), "the buffer sits beside the .gltf");
        }
        let (doc, buffers, _) = gltf::import(&path).expect("a readable glTF");
        let roots: Vec<_> = doc.default_scene().unwrap().nodes().collect();
        let root_names: Vec<_> = roots.iter().map(|n| n.name().unwrap()).collect();
        assert_eq!(root_names, ["demo_room", "people"], "{name}");
        let mut mesh_nodes = Vec::new();
        for root in &roots {
            assert_eq!(root.transform().matrix(), Mat4::IDENTITY.to_cols_array_2d());
            assert!(root.mesh().is_none());
            mesh_nodes.extend(root.children());
        }
        assert_eq!(mesh_nodes.len(), expected.len(), "{name}: one node per part and body");
        for (node, want) in mesh_nodes.iter().zip(&expected) {
            assert_eq!(node.name(), Some(want.name.as_str()), "{name}");
            assert_eq!(
                node.transform().matrix(),
                Mat4::IDENTITY.to_cols_array_2d(),
                "{name}: node `{}` is in world coordinates",
                want.name
            );
            assert_eq!(node.children().count(), 0);
            let mesh = node.mesh().unwrap();
            assert_eq!(mesh.primitives().count(), 1);
            let prim = mesh.primitives().next().unwrap();
            let reader = prim.reader(|b| Some(&buffers[b.index()]));
            let positions: Vec<Vec3> = reader.read_positions().unwrap().map(Vec3::from).collect();
            assert_eq!(positions.len(), want.positions.len(), "{name}: `{}`", want.name);
            assert_eq!(positions, want.positions, "{name}: `{}`", want.name);
            let indices = reader.read_indices().unwrap().into_u32().count();
            assert_eq!(indices, want.triangles.len() * 3, "{name}: `{}`", want.name);
            let colors = reader.read_colors(0).map(|c| c.into_rgb_u8().collect::<Vec<_>>());
            assert_eq!(colors.as_ref(), want.colors.as_ref(), "{name}: `{}`", want.name);
            let base = prim.material().pbr_metallic_roughness().base_color_factor();
            assert_eq!(base, want.base_color, "{name}: `{}`", want.name);
        }
    }
}

#[test]
fn read_exported_round_trips_the_bodies_and_parts() {
    let (scene, relabelled, bodies) = populated();
    let dir = tempfile::tempdir().unwrap();
    for name in ["room.glb", "room.gltf"] {
        let path = export(dir.path(), name, &scene, &bodies);
        let e = read_exported(&path).unwrap();
        let kinds: Vec<&str> = e.nodes.iter().map(|n| n.kind.as_str()).collect();
        assert_eq!(kinds.first(), Some(&"scene"), "{name}");
        assert!(kinds.contains(&"people"), "{name}");
        let back: Vec<_> = e.bodies().collect();
        assert_eq!(back.len(), bodies.len(), "{name}");
        for (b, want) in back.iter().zip(&bodies) {
            assert_eq!(b.name, want.name);
            // serde_json without its `float_roundtrip` feature may read a 17-digit number back
            // one f64 ulp off: the parameters are f32, and as f32 they round trip exactly
            assert_eq!(
                as_f32(&b.extras),
                as_f32(want.extras.as_ref().unwrap()),
                "{name}: extras round trip"
            );
            assert_eq!(b.vertex_count, want.positions.len());
            assert_eq!(b.transform, Mat4::IDENTITY);
            assert_eq!(b.positions, want.positions, "{name}: world positions");
            // the parameters come back as the body's own type
            let params: posa::body::BodyParams =
                serde_json::from_value(b.extras["posa"]["params"].clone()).unwrap();
            let want: posa::body::BodyParams =
                serde_json::from_value(want.extras.as_ref().unwrap()["posa"]["params"].clone())
                    .unwrap();
            assert_eq!(params, want);
        }
        let parts: Vec<_> = e.scene_parts().collect();
        assert_eq!(parts.len(), scene.parts.len(), "{name}");
        let counts = scene.part_triangle_counts();
        for (i, (n, p)) in parts.iter().zip(&scene.parts).enumerate() {
            assert_eq!(n.name, p.name);
            assert!(n.vertex_count >= 3 && counts[i] > 0);
            assert_eq!(n.extras["posa"]["label"], CLASSES[p.label as usize]);
            let source = if i == relabelled { "override" } else { "name" };
            assert_eq!(n.extras["posa"]["label_source"], source, "part `{}`", p.name);
        }
    }
}

/// A JSON value with every number read as f32 (what the parameters are).
fn as_f32(v: &serde_json::Value) -> serde_json::Value {
    use serde_json::Value;
    match v {
        Value::Number(n) if n.is_f64() => serde_json::json!(n.as_f64().unwrap() as f32),
        Value::Array(a) => Value::Array(a.iter().map(as_f32).collect()),
        Value::Object(o) => Value::Object(o.iter().map(|(k, v)| (k.clone(), as_f32(v))).collect()),
        other => other.clone(),
    }
}

#[test]
fn reimport_gives_the_room_alone_with_hand_set_labels() {
    let (scene, relabelled, bodies) = populated();
    let dir = tempfile::tempdir().unwrap();
    for name in ["room.glb", "room.gltf"] {
        let path = export(dir.path(), name, &scene, &bodies);
        let back = Scene::import(&path, &ImportOptions::default()).unwrap();
        assert_eq!(back.parts.len(), scene.parts.len(), "{name}: the bodies were skipped");
        assert_eq!(back.triangles.len(), scene.triangles.len(), "{name}");
        assert_eq!(back.part_triangle_counts(), scene.part_triangle_counts(), "{name}");
        assert_eq!(back.bounds(), scene.bounds(), "{name}");
        for (b, p) in back.parts.iter().zip(&scene.parts) {
            assert_eq!(b.name, p.name, "{name}");
            assert_eq!(b.names, p.names, "{name}: the names round trip");
            assert_eq!(b.label, p.label, "{name}: `{}`", p.name);
            assert_eq!(b.label_source, p.label_source, "{name}: `{}`", p.name);
            assert_eq!(b.base_color, p.base_color, "{name}: `{}`", p.name);
        }
        let r = &back.parts[relabelled];
        assert_eq!(CLASSES[r.label as usize], HAND_SET);
        assert_eq!(r.label_source, LabelSource::Override);
        assert!(!back.warnings.iter().any(|w| w.contains("class")), "{:?}", back.warnings);
    }
}

#[test]
fn an_unknown_hand_set_class_warns_and_falls_back_to_the_names() {
    let (scene, relabelled, bodies) = populated();
    let dir = tempfile::tempdir().unwrap();
    let path = export(dir.path(), "room.gltf", &scene, &bodies);
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let part_name = &scene.parts[relabelled].name;
    let mut edited = 0;
    for node in doc["nodes"].as_array_mut().unwrap() {
        if node["name"] == part_name.as_str() {
            node["extras"]["posa"]["label"] = "spaceship".into();
            edited += 1;
        }
    }
    assert_eq!(edited, 1);
    std::fs::write(&path, serde_json::to_string(&doc).unwrap()).unwrap();
    let back = Scene::import(&path, &ImportOptions::default()).unwrap();
    let original = Scene::import(Path::new(ROOM), &ImportOptions::default()).unwrap();
    let r = &back.parts[relabelled];
    assert_eq!(r.label, original.parts[relabelled].label, "labelled from its names");
    assert!(matches!(r.label_source, LabelSource::Name { .. }));
    assert!(
        back.warnings.iter().any(|w| w.contains(part_name.as_str()) && w.contains("spaceship")),
        "{:?}",
        back.warnings
    );
}

/// The populated exports pass the Khronos glTF validator with zero errors (the `.gltf` with
/// its `.bin` loaded). CI installs it (`.ci/run`); elsewhere the test says how to and passes
/// only when it is absent outside CI.
#[test]
fn populated_exports_pass_the_khronos_validator() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let script = root.join("tools/gltf/validate.mjs");
    if !root.join("tools/gltf/node_modules/gltf-validator").exists() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must install the validator: npm ci --prefix tools/gltf"
        );
        eprintln!("skipped: run `npm ci --prefix tools/gltf` to install the glTF validator");
        return;
    }
    let (scene, _, bodies) = populated();
    let dir = tempfile::tempdir().unwrap();
    let files = [
        export(dir.path(), "room.glb", &scene, &bodies),
        export(dir.path(), "room.gltf", &scene, &bodies),
    ];
    // validate.mjs hands the validator the file's bytes alone, which cannot load a .gltf's
    // .bin: it checks the .glb, and the .gltf is checked below with its .bin loaded
    let o = Command::new("node").arg(&script).arg(&files[0]).output().expect("node runs");
    let report = String::from_utf8_lossy(&o.stdout);
    eprintln!("{report}");
    assert!(o.status.success(), "the validator found errors:\n{report}");
    assert_eq!(report.matches(": 0 errors").count(), 1, "{report}");

    let with_resources = r#"
        import { readFileSync } from 'node:fs';
        import { dirname, join } from 'node:path';
        import validator from 'gltf-validator';
        const f = process.argv[1];
        const r = await validator.validateBytes(new Uint8Array(readFileSync(f)), {
            externalResourceFunction: (uri) => Promise.resolve(
                new Uint8Array(readFileSync(join(dirname(f), decodeURIComponent(uri))))),
        });
        const loaded = r.info.resources.filter(x => x.storage === 'external').length;
        console.log(`${f}: ${r.issues.numErrors} errors, ${r.issues.numWarnings} warnings, ${loaded} external resources`);
        for (const m of r.issues.messages.filter(m => m.severity <= 1)) console.log(`  ${m.code} ${m.pointer ?? ''}: ${m.message}`);
        process.exit(r.issues.numErrors ? 1 : 0);
    "#;
    let o = Command::new("node")
        .current_dir(root.join("tools/gltf"))
        .args(["--input-type=module", "-e", with_resources])
        .arg(&files[1])
        .output()
        .expect("node runs");
    let report = String::from_utf8_lossy(&o.stdout);
    eprintln!("{report}{}", String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "the validator found errors:\n{report}");
    assert!(report.contains(": 0 errors") && report.contains(" 1 external resources"), "{report}");
}

#[test]
fn bad_input_names_the_file_and_leaves_nothing_behind() {
    let (scene, _, mut bodies) = populated();
    bodies[1].positions[7] = Vec3::new(f32::NAN, 0.0, 0.0);
    let dir = tempfile::tempdir().unwrap();
    for name in ["bad.glb", "bad.gltf", "bad.stl"] {
        let path = dir.path().join(name);
        let e = write_populated(
            &path,
            &Populated {
                scene: Some(&scene),
                bodies: &bodies,
                body_textures: &[],
                body_skins: &[],
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains(name), "{e}");
        if name.ends_with(".stl") {
            assert!(e.contains("unknown extension"), "{e}");
        } else {
            assert!(e.contains("person_2") && e.contains("not finite"), "{e}");
        }
    }
    // nothing at all
    let e = write_populated(
        &dir.path().join("empty.glb"),
        &Populated { scene: None, bodies: &[], body_textures: &[], body_skins: &[] },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("empty.glb") && e.contains("nothing"), "{e}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "no file left behind");

    // reading back what is not a glTF names the file
    let junk = dir.path().join("junk.glb");
    std::fs::write(&junk, b"not a glTF at all").unwrap();
    let e = read_exported(&junk).unwrap_err();
    assert!(matches!(e, posa::export::ExportError::Read { .. }));
    assert!(e.to_string().contains("junk.glb"), "{e}");
    let e = read_exported(&dir.path().join("missing.gltf")).unwrap_err().to_string();
    assert!(e.contains("missing.gltf"), "{e}");
    // a .gltf whose buffer is missing
    let lone = dir.path().join("lone.gltf");
    write_populated(
        &lone,
        &Populated { scene: None, bodies: &bodies[..1], body_textures: &[], body_skins: &[] },
    )
    .unwrap();
    std::fs::remove_file(dir.path().join("lone.bin")).unwrap();
    let e = read_exported(&lone).unwrap_err().to_string();
    assert!(e.contains("lone.gltf") && e.contains("buffers"), "{e}");
    // a buffer uri that is not UTF-8 once percent-decoded (the gltf crate would panic on it)
    let text = std::fs::read_to_string(&lone).unwrap().replace("lone.bin", "%FF.bin");
    std::fs::write(&lone, text).unwrap();
    let e = read_exported(&lone).unwrap_err().to_string();
    assert!(e.contains("lone.gltf") && e.contains("%FF.bin"), "{e}");
    let e = Scene::import(&lone, &ImportOptions::default()).unwrap_err().to_string();
    assert!(e.contains("lone.gltf") && e.contains("%FF.bin"), "{e}");
}

#[test]
fn a_failed_export_leaves_the_previous_file_intact() {
    let (scene, _, bodies) = populated();
    let dir = tempfile::tempdir().unwrap();
    let glb = export(dir.path(), "room.glb", &scene, &bodies);
    let gltf = export(dir.path(), "room.gltf", &scene, &bodies);
    let bin = dir.path().join("room.bin");
    let before = [&glb, &gltf, &bin].map(|p| std::fs::read(p).unwrap());

    let mut bad = bodies.clone();
    bad[0].positions[0] = Vec3::splat(f32::INFINITY);
    for path in [&glb, &gltf] {
        assert!(
            write_populated(
                path,
                &Populated {
                    scene: Some(&scene),
                    bodies: &bad,
                    body_textures: &[],
                    body_skins: &[]
                }
            )
            .is_err()
        );
    }
    let after = [&glb, &gltf, &bin].map(|p| std::fs::read(p).unwrap());
    assert!(before == after, "a refused export changes nothing");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3, "no temporary file is left");

    // a write that fails half way (the .bin cannot be written: a folder is in its place)
    // leaves the previous .gltf as it was
    let other = dir.path().join("other.gltf");
    std::fs::write(&other, b"previous").unwrap();
    std::fs::create_dir(dir.path().join("other.bin")).unwrap();
    let e = write_populated(
        &other,
        &Populated { scene: Some(&scene), bodies: &bodies, body_textures: &[], body_skins: &[] },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("other.bin"), "{e}");
    assert_eq!(std::fs::read(&other).unwrap(), b"previous");
}

#[test]
fn bodies_alone_and_plain_meshes_as_gltf() {
    let (_, _, bodies) = populated();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("people only.gltf");
    write_populated(
        &path,
        &Populated { scene: None, bodies: &bodies, body_textures: &[], body_skins: &[] },
    )
    .unwrap();
    let e = read_exported(&path).unwrap();
    assert_eq!(e.bodies().count(), 2);
    assert_eq!(e.scene_parts().count(), 0);
    // the buffer's file name is percent-encoded in the uri and found again
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("people%20only.bin"), "{text}");
    let (doc, _, _) = gltf::import(&path).unwrap();
    assert_eq!(doc.meshes().count(), 2);
    let s = Scene::import(&path, &ImportOptions::default()).unwrap_err().to_string();
    assert!(s.contains("no triangles"), "only bodies: no room to import: {s}");

    // write_meshes writes .gltf too
    let flat = dir.path().join("flat.gltf");
    posa::export::write_meshes(&flat, &bodies[..1]).unwrap();
    let (doc, buffers, _) = gltf::import(&flat).unwrap();
    let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
    let n = prim.reader(|b| Some(&buffers[b.index()])).read_positions().unwrap().count();
    assert_eq!(n, bodies[0].positions.len());
}

/// The scene's own hierarchy (glTF group nodes above the parts) survives an export and a
/// re-import, and a second export nests the same way.
#[test]
fn the_scene_hierarchy_round_trips() {
    use posa::scene::{LabelSource, Part, Scene};
    let quad = |x: f32| {
        vec![
            glam::Vec3::new(x, 0.0, 0.0),
            glam::Vec3::new(x + 0.5, 0.0, 0.0),
            glam::Vec3::new(x + 0.5, 0.5, 0.0),
        ]
    };
    let mut scene = Scene { path: "nested.glb".into(), ..Default::default() };
    let layout: [(&str, &[&str]); 4] = [
        ("floor", &[]),
        ("chair_a", &["furniture", "chairs"]),
        ("table", &["furniture"]),
        ("chair_b", &["furniture", "chairs"]),
    ];
    for (k, (name, groups)) in layout.iter().enumerate() {
        let base = scene.vertices.len() as u32;
        scene.vertices.extend(quad(k as f32));
        scene.triangles.push([base, base + 1, base + 2]);
        scene.triangle_part.push(k as u32);
        scene.parts.push(Part {
            name: name.to_string(),
            names: vec![name.to_string()],
            label: 0,
            label_source: LabelSource::Unlabeled,
            base_color: [0.5, 0.5, 0.5, 1.0],
            groups: groups.iter().map(|g| g.to_string()).collect(),
        });
    }
    let dir = tempfile::tempdir().unwrap();
    let first = dir.path().join("nested.glb");
    posa::export::write_populated(
        &first,
        &posa::export::Populated {
            scene: Some(&scene),
            bodies: &[],
            body_textures: &[],
            body_skins: &[],
        },
    )
    .unwrap();
    // the file's tree: nested -> [floor, furniture -> [chairs -> [chair_a, chair_b], table]]
    let (doc, _, _) = gltf::import(&first).unwrap();
    let root = doc.scenes().next().unwrap().nodes().next().unwrap();
    assert_eq!(root.name(), Some("nested"));
    let names = |n: gltf::Node| {
        n.children().map(|c| c.name().unwrap_or("").to_string()).collect::<Vec<_>>()
    };
    assert_eq!(names(root.clone()), ["floor", "furniture"]);
    let furniture = root.children().nth(1).unwrap();
    assert_eq!(names(furniture.clone()), ["chairs", "table"]);
    assert_eq!(names(furniture.children().next().unwrap()), ["chair_a", "chair_b"]);
    // re-imported, every part keeps its groups; exported again, the same tree
    let back = Scene::import(&first, &posa::scene::ImportOptions::default()).unwrap();
    let groups: Vec<(String, Vec<String>)> =
        back.parts.iter().map(|p| (p.name.clone(), p.groups.clone())).collect();
    let mut expected: Vec<(String, Vec<String>)> = layout
        .iter()
        .map(|(n, g)| (n.to_string(), g.iter().map(|s| s.to_string()).collect()))
        .collect();
    let mut got = groups.clone();
    expected.sort();
    got.sort();
    assert_eq!(got, expected);
    let second = dir.path().join("again.glb");
    posa::export::write_populated(
        &second,
        &posa::export::Populated {
            scene: Some(&back),
            bodies: &[],
            body_textures: &[],
            body_skins: &[],
        },
    )
    .unwrap();
    let (doc2, _, _) = gltf::import(&second).unwrap();
    let root2 = doc2.scenes().next().unwrap().nodes().next().unwrap();
    let furniture2 = root2.children().find(|c| c.name() == Some("furniture")).unwrap();
    assert_eq!(names(furniture2.children().next().unwrap()), ["chair_a", "chair_b"]);
}
