//! The pose library: every bundled pose loads and puts the default body in a plausible posture;
//! the captured poses are their cut frames retargeted and read as their family; bad pose files
//! give errors naming the file and the field.

use glam::Vec3;
use posa::body::{Body, DefaultBody, smplx_joint_index};
use posa::place::Category;
use posa::pose::bvh::Bvh;
use posa::pose::retarget::{CaptureUp, JointMap, pose_from_frame};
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
    assert_eq!(from_dir.poses().len(), PoseLibrary::designed().unwrap().poses().len());
}

fn manifest() -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/poses/captured/manifest.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn the_library_holds_a_hundred_poses_of_every_family() {
    let lib = PoseLibrary::bundled().unwrap();
    let designed = PoseLibrary::designed().unwrap().poses().len();
    let captured = PoseLibrary::captured().unwrap().poses().len();
    assert_eq!(lib.poses().len(), designed + captured);
    assert!(lib.poses().len() >= 100, "{} poses", lib.poses().len());
    let mut names = std::collections::BTreeSet::new();
    for p in lib.poses() {
        assert!(names.insert(p.name.clone()), "{} twice", p.name);
        assert!(!p.description.trim().is_empty(), "{} has no description", p.name);
        assert!(Category::of_family(&p.family).is_some(), "{}: family {}", p.name, p.family);
    }
    for family in ["standing", "sitting", "sitting_floor", "lying", "kneeling", "crouching"] {
        let n = lib.poses().iter().filter(|p| p.family == family).count();
        assert!(n >= 3, "only {n} {family} poses");
    }
    // the manifest names every captured pose, each with its source
    let m = manifest();
    let listed: Vec<&str> = m["clips"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|c| c["poses"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()))
        .collect();
    let captured = PoseLibrary::captured().unwrap();
    let shipped: Vec<&str> = captured.poses().iter().map(|p| p.name.as_str()).collect();
    assert_eq!(listed, shipped);
    assert!(m["licence"].as_str().unwrap().contains("mocap.cs.cmu.edu"));
}

#[test]
fn the_library_searches_by_words_and_family() {
    let lib = PoseLibrary::bundled().unwrap();
    let all = lib.matching("", None);
    assert_eq!(all.len(), lib.poses().len());
    let stools = lib.matching("STOOL", Some("sitting"));
    assert!(!stools.is_empty());
    for &i in &stools {
        let p = &lib.poses()[i];
        assert_eq!(p.family, "sitting");
        assert!(p.description.to_lowercase().contains("stool"), "{}", p.description);
    }
    // every word must match
    let both = lib.matching("lying side", None);
    assert!(!both.is_empty());
    assert!(both.iter().all(|&i| {
        let p = &lib.poses()[i];
        let t = format!("{} {} {}", p.name, p.family, p.description).to_lowercase();
        t.contains("lying") && t.contains("side")
    }));
    assert!(lib.matching("no such words here", None).is_empty());
    assert!(lib.families().contains(&"lying") && lib.families().contains(&"crouching"));
}

#[test]
fn the_captured_poses_are_their_cuts_retargeted_and_read_as_their_family() {
    let body = DefaultBody::bundled().unwrap();
    let lib = PoseLibrary::captured().unwrap();
    let cuts = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mocap/cmu_cuts");
    let m = manifest();
    let mut checked = 0;
    for clip in m["clips"].as_array().unwrap() {
        let file = cuts.join(format!("{}.bvh", clip["clip"].as_str().unwrap()));
        let bvh = Bvh::load(&file).unwrap();
        let map = JointMap::of(&bvh, &file).unwrap();
        let poses = clip["poses"].as_array().unwrap();
        assert_eq!(bvh.frames.len(), poses.len(), "{}", file.display());
        for (f, entry) in poses.iter().enumerate() {
            let name = entry["name"].as_str().unwrap();
            let fresh = pose_from_frame(&bvh, &map, f, CaptureUp::Y, &body, &file, name).unwrap();
            let shipped = lib.get(name).unwrap();
            let close = |a: Vec3, b: Vec3| (a - b).abs().max_element() < 1e-4;
            assert!(close(fresh.global_orient, shipped.global_orient), "{name}");
            for (a, b) in fresh.body_pose.iter().zip(&shipped.body_pose) {
                assert!(close(*a, *b), "{name}: {a} against {b}");
            }
            let posed = body.pose(&shipped.to_params()).unwrap();
            assert_eq!(
                Some(Category::of(&posed)),
                Category::of_family(&shipped.family),
                "{name} is labelled {} but reads as {:?}",
                shipped.family,
                Category::of(&posed)
            );
            checked += 1;
        }
    }
    assert_eq!(checked, lib.poses().len());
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
    for pose in PoseLibrary::designed().unwrap().poses() {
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
