//! The pose library: every bundled pose loads and puts the default body in a plausible posture;
//! bad pose files give errors naming the file and the field.

use glam::Vec3;
use posa::body::{Body, DefaultBody, smplx_joint_index};
use posa::pose::{BUNDLED_POSE_FILES, Pose, PoseLibrary};
use std::path::Path;

#[test]
fn the_bundled_list_is_the_folder() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/poses");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".json"))
        .collect();
    on_disk.sort();
    let mut bundled: Vec<String> = BUNDLED_POSE_FILES.iter().map(|s| s.to_string()).collect();
    bundled.sort();
    assert_eq!(on_disk, bundled, "assets/poses and BUNDLED_POSE_FILES must list the same files");
    let from_dir = PoseLibrary::load_dir(&dir).unwrap();
    assert_eq!(from_dir.poses().len(), PoseLibrary::bundled().unwrap().poses().len());
}

#[test]
fn the_library_covers_what_artists_need() {
    let lib = PoseLibrary::bundled().unwrap();
    for name in [
        "stand_arms_down",
        "walk_stance",
        "reach_forward",
        "lean_back",
        "sit_upright",
        "sit_relaxed",
        "sit_reclined",
        "sit_floor",
        "kneel",
        "lie_back",
        "lie_side",
        "lie_front",
    ] {
        assert!(lib.get(name).is_some(), "missing {name}");
    }
    assert!(lib.poses().iter().filter(|p| p.family == "standing").count() >= 4);
    for p in lib.poses() {
        assert!(!p.description.is_empty(), "{} has no description", p.name);
        // the file format round-trips
        let again = Pose::from_json(Path::new("x.json"), &p.to_json()).unwrap();
        assert!(again.body_pose.iter().zip(&p.body_pose).all(|(a, b)| (*a - *b).length() < 1e-5));
    }
}

struct Posture {
    height: f32,
    pelvis_above_floor: f32,
    head_above_pelvis: f32,
    thigh_from_vertical_deg: f32,
    trunk_from_vertical_deg: f32,
}

fn posture(body: &DefaultBody, pose: &Pose) -> Posture {
    let posed = body.pose(&pose.to_params()).unwrap();
    assert!(posed.vertices.iter().all(|v| v.is_finite()), "{}", pose.name);
    let lo = posed.vertices.iter().map(|v| v.y).fold(f32::MAX, f32::min);
    let hi = posed.vertices.iter().map(|v| v.y).fold(f32::MIN, f32::max);
    let j = |n: &str| posed.body_joints[smplx_joint_index(n).unwrap()];
    let thigh = ((j("left_knee") - j("left_hip")) + (j("right_knee") - j("right_hip"))) * 0.5;
    let trunk = j("neck") - j("pelvis");
    let from_vertical = |d: Vec3| d.normalize().dot(-Vec3::Y).clamp(-1.0, 1.0).acos().to_degrees();
    Posture {
        height: hi - lo,
        pelvis_above_floor: j("pelvis").y - lo,
        head_above_pelvis: j("head").y - j("pelvis").y,
        thigh_from_vertical_deg: from_vertical(thigh),
        trunk_from_vertical_deg: 180.0 - from_vertical(trunk),
    }
}

#[test]
fn every_pose_puts_the_body_in_its_family_posture() {
    let body = DefaultBody::bundled().unwrap();
    for pose in PoseLibrary::bundled().unwrap().poses() {
        let p = posture(&body, pose);
        let name = &pose.name;
        match pose.family.as_str() {
            "standing" | "walking" | "leaning" | "reaching" => {
                assert!(p.height > 1.5, "{name}: height {}", p.height);
                assert!(p.pelvis_above_floor > 0.75, "{name}: pelvis {}", p.pelvis_above_floor);
                assert!(
                    p.thigh_from_vertical_deg < 30.0,
                    "{name}: thigh {}",
                    p.thigh_from_vertical_deg
                );
                assert!(
                    p.trunk_from_vertical_deg < 25.0,
                    "{name}: trunk {}",
                    p.trunk_from_vertical_deg
                );
            }
            "sitting" => {
                assert!(
                    (0.35..0.65).contains(&p.pelvis_above_floor),
                    "{name}: pelvis {}",
                    p.pelvis_above_floor
                );
                assert!(
                    (55.0..110.0).contains(&p.thigh_from_vertical_deg),
                    "{name}: thigh {}",
                    p.thigh_from_vertical_deg
                );
                assert!(p.head_above_pelvis > 0.45, "{name}: head {}", p.head_above_pelvis);
            }
            "sitting_floor" => {
                assert!(p.pelvis_above_floor < 0.25, "{name}: pelvis {}", p.pelvis_above_floor);
                assert!(p.head_above_pelvis > 0.5, "{name}: head {}", p.head_above_pelvis);
            }
            "kneeling" => {
                assert!(
                    (0.4..0.75).contains(&p.pelvis_above_floor),
                    "{name}: pelvis {}",
                    p.pelvis_above_floor
                );
                assert!(
                    p.thigh_from_vertical_deg < 20.0,
                    "{name}: thigh {}",
                    p.thigh_from_vertical_deg
                );
            }
            "lying" => {
                assert!(p.height < 0.6, "{name}: {} m high", p.height);
                assert!(
                    (70.0..110.0).contains(&p.trunk_from_vertical_deg),
                    "{name}: trunk {}",
                    p.trunk_from_vertical_deg
                );
                assert!(p.head_above_pelvis.abs() < 0.2, "{name}: head {}", p.head_above_pelvis);
            }
            other => panic!("{name}: unknown family {other}"),
        }
    }
}

fn pose_error(text: &str) -> String {
    Pose::from_json(Path::new("poses/bad.json"), text).unwrap_err().to_string()
}

#[test]
fn bad_pose_files_name_the_file_and_the_field() {
    let e = pose_error(r#"{"name":"x","body_pose":{"left_elbw":[0,1,0]}}"#);
    assert!(
        e.contains("poses/bad.json") && e.contains("left_elbw") && e.contains("unknown joint"),
        "{e}"
    );
    let e = pose_error(r#"{"name":"x","body_pose":{"left_elbow":[0,1e999,0]}}"#);
    assert!(e.contains("poses/bad.json"), "{e}");
    let e = pose_error(r#"{"name":"x","body_pose":{"left_elbow":[0,1e30,0]}}"#);
    assert!(e.contains("body_pose.left_elbow") && e.contains("non-finite or absurd"), "{e}");
    let e = pose_error(r#"{"name":"x","body_pose":{"pelvis":[0,1,0]}}"#);
    assert!(e.contains("global_orient"), "{e}");
    let e = pose_error(r#"{"name":"x","body_pose":{"left_elbow":[0,1]}}"#);
    assert!(e.contains("poses/bad.json"), "{e}");
    let e = pose_error(r#"{"name":"","body_pose":{}}"#);
    assert!(e.contains("name"), "{e}");
    let e = pose_error(r#"{"name":"x","body_pos":{}}"#);
    assert!(e.contains("body_pos"), "{e}");
    let lib = PoseLibrary::bundled().unwrap();
    let e = lib.resolve("no_such_pose").unwrap_err().to_string();
    assert!(e.contains("no_such_pose") && e.contains("sit_upright"), "{e}");
}
