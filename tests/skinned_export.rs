//! Bodies exported as skinned meshes: the skin read back from the file (joint nodes, inverse
//! bind matrices, `JOINTS_n`/`WEIGHTS_n`) reproduces the placed body's vertices, the bind pose
//! is the model's rest pose, the Khronos validator finds no error, and a skin that does not fit
//! its mesh is refused before anything is written.

use glam::Vec3;
use posa::body::{Body, BodyError, BodyParams, DefaultBody, PosedBody, SmplxBody};
use posa::export::{BodySkin, MeshExport, Populated, SkinError, read_exported, write_populated};
use std::path::{Path, PathBuf};

mod common;

/// Three placed people: a sitter turned and moved, a lier on its side, a captured pose with a
/// shape of its own.
fn people() -> Vec<BodyParams> {
    let library = posa::pose::PoseLibrary::bundled().unwrap();
    let mut out = Vec::new();
    for (name, at, orient) in [
        ("sit_upright", Vec3::new(1.0, 0.45, 1.5), Vec3::new(0.0, 2.5, 0.0)),
        ("lie_side", Vec3::new(3.0, 0.6, 2.0), Vec3::new(0.3, -1.0, 1.2)),
        ("kneel_23_03_2", Vec3::new(-0.5, 0.3, 0.2), Vec3::new(0.0, -0.7, 0.0)),
    ] {
        let mut p = library.get(name).unwrap().to_params();
        p.transl = at;
        p.global_orient = orient;
        if name.starts_with("kneel") {
            p.betas = vec![0.8, -0.5, 0.3];
        }
        out.push(p);
    }
    out
}

fn mesh(body: &dyn Body, params: &BodyParams, i: usize) -> MeshExport {
    MeshExport {
        name: format!("person_{i}"),
        positions: body.pose(params).unwrap().vertices,
        triangles: body.faces().to_vec(),
        colors: None,
        base_color: [0.8, 0.6, 0.5, 1.0],
        extras: Some(serde_json::json!({ "posa": { "kind": "body" } })),
    }
}

fn write(dir: &Path, file: &str, body: &dyn Body, people: &[BodyParams]) -> PathBuf {
    let bodies: Vec<MeshExport> =
        people.iter().enumerate().map(|(i, p)| mesh(body, p, i)).collect();
    let skins: Vec<Option<BodySkin>> =
        people.iter().map(|p| Some(BodySkin::of(body, p).unwrap())).collect();
    let path = dir.join(file);
    write_populated(
        &path,
        &Populated { scene: None, bodies: &bodies, body_textures: &[], body_skins: &skins },
    )
    .unwrap();
    path
}

/// The largest distance between the bodies read back and the bodies posed.
fn worst_error(path: &Path, body: &dyn Body, people: &[BodyParams]) -> f32 {
    let read = read_exported(path).unwrap();
    let bodies: Vec<_> = read.bodies().collect();
    assert_eq!(bodies.len(), people.len());
    let mut worst = 0.0f32;
    for (node, params) in bodies.iter().zip(people) {
        assert!(node.skinned, "{} is not skinned", node.name);
        let posed = body.pose(params).unwrap();
        assert_eq!(node.positions.len(), posed.vertices.len());
        for (a, b) in node.positions.iter().zip(&posed.vertices) {
            worst = worst.max(a.distance(*b));
        }
    }
    worst
}

#[test]
fn the_skin_read_back_gives_the_placed_bodies() {
    let body = DefaultBody::bundled().unwrap();
    let people = people();
    let dir = tempfile::tempdir().unwrap();
    for file in ["people.glb", "people.gltf"] {
        let path = write(dir.path(), file, &body, &people);
        let worst = worst_error(&path, &body, &people);
        assert!(worst < 1e-4, "{file}: a skinned vertex is {worst} m from the posed one");
    }
    common::validate_gltf(&[dir.path().join("people.glb")]);

    // the file holds one skin per person, over every rig joint, as glTF readers see it
    let gltf = gltf::Gltf::open(dir.path().join("people.glb")).unwrap();
    assert_eq!(gltf.document.skins().count(), people.len());
    for skin in gltf.document.skins() {
        assert_eq!(skin.joints().count(), body.joint_names().len());
        assert!(skin.skeleton().is_some());
    }
}

#[test]
fn the_bind_pose_is_the_models_rest_pose() {
    // the default body has no pose-dependent corrections: its bind mesh is its rest mesh
    let body = DefaultBody::bundled().unwrap();
    for params in people().into_iter().filter(|p| p.betas.is_empty()) {
        let skin = BodySkin::of(&body, &params).unwrap();
        let worst = skin
            .bind_positions
            .iter()
            .zip(body.template())
            .map(|(a, b)| a.distance(*b))
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "a bind vertex is {worst} m from the rest template");
        // the joints' bind positions are the rest skeleton's, wherever the body was placed
        let rest = body.pose(&BodyParams::default()).unwrap();
        let inverse = rest.transforms.iter().map(|a| a.inverse());
        for ((p, j), a) in skin.rest_joints.iter().zip(&rest.joints).zip(inverse) {
            let expected = a.transform_point3(*j);
            assert!(p.distance(expected) < 1e-4, "a bind joint at {p}, the rest one at {expected}");
        }
    }
}

#[test]
fn an_smplx_body_exports_skinned_too() {
    let dir = tempfile::tempdir().unwrap();
    let npz = dir.path().join("smplx.npz");
    common::smplx_like_default_body(&npz);
    let body = SmplxBody::load(&npz).unwrap();
    let people = people();
    let path = write(dir.path(), "smplx_people.glb", &body, &people);
    let worst = worst_error(&path, &body, &people);
    assert!(worst < 1e-4, "a skinned vertex is {worst} m from the posed one");
    common::validate_gltf(&[path]);
}

/// A body model without a skinning table (a user's own [`Body`]).
struct Unskinned(DefaultBody);

impl Body for Unskinned {
    fn name(&self) -> &str {
        "unskinned"
    }
    fn template(&self) -> &[Vec3] {
        self.0.template()
    }
    fn faces(&self) -> &[[u32; 3]] {
        self.0.faces()
    }
    fn joint_names(&self) -> &[String] {
        self.0.joint_names()
    }
    fn joint_parents(&self) -> &[i32] {
        self.0.joint_parents()
    }
    fn shape_count(&self) -> usize {
        self.0.shape_count()
    }
    fn pose_into(&self, params: &BodyParams, out: &mut PosedBody) -> Result<(), BodyError> {
        self.0.pose_into(params, out)
    }
}

#[test]
fn a_skin_that_cannot_be_written_is_refused_and_nothing_is_written() {
    let body = DefaultBody::bundled().unwrap();
    let params = people().remove(0);
    assert_eq!(
        BodySkin::of(&Unskinned(DefaultBody::bundled().unwrap()), &params),
        Err(SkinError::NoSkin("unskinned".into()))
    );
    let bad_params = BodyParams { transl: Vec3::new(f32::NAN, 0.0, 0.0), ..params.clone() };
    assert!(matches!(BodySkin::of(&body, &bad_params), Err(SkinError::Pose(_))));

    let dir = tempfile::tempdir().unwrap();
    let good = BodySkin::of(&body, &params).unwrap();
    let mut short = good.clone();
    short.bind_positions.pop();
    let mut nan = good.clone();
    nan.rotations[3] = glam::Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0);
    let mut missing_joint = good;
    missing_joint.influences[10][0].0 = 60_000;
    for (k, skin) in [short, nan, missing_joint].into_iter().enumerate() {
        let path = dir.path().join(format!("bad_{k}.glb"));
        let e = write_populated(
            &path,
            &Populated {
                scene: None,
                bodies: &[mesh(&body, &params, 0)],
                body_textures: &[],
                body_skins: &[Some(skin)],
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("bad_") && e.contains("person_0") && e.contains("skin"), "{e}");
        assert!(!path.exists(), "a refused export left {}", path.display());
    }
}
