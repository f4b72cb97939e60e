//! Poses imported from motion capture (`posa::pose::bvh`, `posa::pose::retarget`, `posa poses
//! import`).

use glam::{EulerRot, Quat, Vec3};
use posa::body::{Body, BodyParams, DefaultBody, SMPLX_BODY_JOINTS, SMPLX_BODY_PARENTS};
use posa::place::Category;
use posa::pose::PoseLibrary;
use posa::pose::bvh::Bvh;
use posa::pose::retarget::{CaptureUp, JointMap, pose_from_frame};
use std::path::Path;

mod common;

/// CMU-style names of the 22 body joints, in SMPL-X order.
const CMU: [&str; 22] = [
    "Hips",
    "LeftUpLeg",
    "RightUpLeg",
    "Spine",
    "LeftLeg",
    "RightLeg",
    "Spine1",
    "LeftFoot",
    "RightFoot",
    "Spine2",
    "LeftToeBase",
    "RightToeBase",
    "Neck",
    "LeftShoulder",
    "RightShoulder",
    "Head",
    "LeftArm",
    "RightArm",
    "LeftForeArm",
    "RightForeArm",
    "LeftHand",
    "RightHand",
];

/// A BVH of the body's own skeleton (offsets in centimetres, CMU names, `prefix` before every
/// name) with one frame per pose: the rotations written as `Zrotation Yrotation Xrotation`.
fn bvh_of(body: &dyn Body, poses: &[BodyParams], prefix: &str) -> String {
    let rest = body.pose(&BodyParams::default()).unwrap().body_joints;
    let cm = 100.0;
    let children = |j: usize| -> Vec<usize> {
        (0..22).filter(|&k| SMPLX_BODY_PARENTS[k] == j as i32).collect()
    };
    fn write(
        j: usize,
        depth: usize,
        out: &mut String,
        rest: &[Vec3],
        children: &dyn Fn(usize) -> Vec<usize>,
        prefix: &str,
        cm: f32,
    ) {
        let pad = "  ".repeat(depth);
        let o = if j == 0 {
            rest[0] * cm
        } else {
            (rest[j] - rest[SMPLX_BODY_PARENTS[j] as usize]) * cm
        };
        let kind = if j == 0 { "ROOT" } else { "JOINT" };
        out.push_str(&format!("{pad}{kind} {prefix}{}\n{pad}{{\n", CMU[j]));
        out.push_str(&format!("{pad}  OFFSET {} {} {}\n", o.x, o.y, o.z));
        if j == 0 {
            out.push_str(&format!(
                "{pad}  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation\n"
            ));
        } else {
            out.push_str(&format!("{pad}  CHANNELS 3 Zrotation Yrotation Xrotation\n"));
        }
        let kids = children(j);
        for k in &kids {
            write(*k, depth + 1, out, rest, children, prefix, cm);
        }
        // end sites where the retarget reads a direction: the head's top, the hands' tips
        let end = match j {
            15 => Some(Vec3::Y * 20.0),
            20 | 21 => Some((rest[j] - rest[SMPLX_BODY_PARENTS[j] as usize]).normalize() * 15.0),
            _ if kids.is_empty() => Some(Vec3::Z * 5.0),
            _ => None,
        };
        if let Some(e) = end {
            out.push_str(&format!(
                "{pad}  End Site\n{pad}  {{\n{pad}    OFFSET {} {} {}\n{pad}  }}\n",
                e.x, e.y, e.z
            ));
        }
        out.push_str(&format!("{pad}}}\n"));
    }
    let mut out = String::from("HIERARCHY\n");
    write(0, 0, &mut out, &rest, &children, prefix, cm);
    out.push_str(&format!("MOTION\nFrames: {}\nFrame Time: 0.0333333\n", poses.len()));
    for p in poses {
        let mut values = vec![0.0, 0.0, 0.0];
        let mut rotations = vec![p.global_orient];
        rotations.extend(p.body_pose);
        // depth-first order, as written
        let mut order = Vec::new();
        fn visit(j: usize, order: &mut Vec<usize>, children: &dyn Fn(usize) -> Vec<usize>) {
            order.push(j);
            for k in children(j) {
                visit(k, order, children);
            }
        }
        visit(0, &mut order, &children);
        for j in order {
            let (z, y, x) = Quat::from_scaled_axis(rotations[j]).to_euler(EulerRot::ZYX);
            values.extend([z.to_degrees(), y.to_degrees(), x.to_degrees()]);
        }
        let line: Vec<String> = values.iter().map(|v| format!("{v:.6}")).collect();
        out.push_str(&line.join(" "));
        out.push('\n');
    }
    out
}

/// The largest distance between two joint sets, each about its pelvis, after the turn about +Y
/// that fits them best (the import drops the heading).
fn worst_joint_error(a: &[Vec3], b: &[Vec3]) -> f32 {
    let a: Vec<Vec3> = a.iter().map(|p| *p - a[0]).collect();
    let b: Vec<Vec3> = b.iter().map(|p| *p - b[0]).collect();
    let (mut s, mut c) = (0.0f32, 0.0f32);
    for (p, q) in a.iter().zip(&b) {
        s += q.z * p.x - q.x * p.z;
        c += q.x * p.x + q.z * p.z;
    }
    let turn = Quat::from_rotation_y(s.atan2(c));
    a.iter().zip(&b).map(|(p, q)| (*p - turn * *q).length()).fold(0.0, f32::max)
}

/// Library poses written as a capture of the body's own skeleton come back with every joint
/// where it was (within 5 mm), whatever the prefix on the names (Mixamo's `mixamorig:`).
#[test]
fn a_capture_of_the_body_itself_retargets_onto_its_joints() {
    let body = DefaultBody::bundled().unwrap();
    let lib = PoseLibrary::bundled().unwrap();
    let names = ["sit_upright", "lie_side", "reach_forward", "kneel", "stand_wave"];
    let poses: Vec<BodyParams> = names.iter().map(|n| lib.get(n).unwrap().to_params()).collect();
    for prefix in ["", "mixamorig:"] {
        let path = Path::new("self.bvh");
        let bvh = Bvh::parse(path, &bvh_of(&body, &poses, prefix)).unwrap();
        assert_eq!(bvh.frames.len(), names.len());
        let map = JointMap::of(&bvh, path).unwrap();
        for (f, truth) in poses.iter().enumerate() {
            let pose = pose_from_frame(&bvh, &map, f, CaptureUp::Y, &body, path, "x").unwrap();
            let got = body.pose(&pose.to_params()).unwrap();
            let want = body.pose(truth).unwrap();
            let e = worst_joint_error(&want.body_joints, &got.body_joints);
            assert!(e < 0.005, "{prefix}{}: a joint {:.1} mm off", names[f], e * 1000.0);
            assert_eq!(Category::of(&got), Category::of(&want), "{}", names[f]);
        }
    }
}

/// A z-up capture is read as z-up with `CaptureUp::Z`: the sitter still sits.
#[test]
fn a_z_up_capture_is_turned_upright() {
    let body = DefaultBody::bundled().unwrap();
    let lib = PoseLibrary::bundled().unwrap();
    let mut sit = lib.get("sit_upright").unwrap().to_params();
    // the whole capture tipped onto +Z up: +Y goes to +Z
    sit.global_orient = Vec3::X * std::f32::consts::FRAC_PI_2;
    let path = Path::new("z_up.bvh");
    let bvh = Bvh::parse(path, &bvh_of(&body, &[sit], "")).unwrap();
    let map = JointMap::of(&bvh, path).unwrap();
    let as_z = pose_from_frame(&bvh, &map, 0, CaptureUp::Z, &body, path, "z").unwrap();
    let as_y = pose_from_frame(&bvh, &map, 0, CaptureUp::Y, &body, path, "y").unwrap();
    assert_eq!(Category::of(&body.pose(&as_z.to_params()).unwrap()), Category::Sit);
    // read as y-up it is tipped onto its face: not a sitter
    assert_ne!(Category::of(&body.pose(&as_y.to_params()).unwrap()), Category::Sit);
}

/// A real capture (CMU subject 1, trial 8, in Character Creator names): the first frame stands,
/// the 800th sits on the climbing frame with its legs dangling.
#[test]
fn a_cmu_capture_in_character_creator_names_stands_then_sits() {
    let body = DefaultBody::bundled().unwrap();
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/mocap/cmu_01_08_two_frames.bvh"
    ));
    let bvh = Bvh::load(path).unwrap();
    let map = JointMap::of(&bvh, path).unwrap();
    let mapped = |role: &str| {
        map.roles
            .iter()
            .find(|(r, _)| *r == role)
            .and_then(|(_, j)| *j)
            .map(|j| bvh.joints[j].name.clone())
    };
    assert_eq!(mapped("left_hip").as_deref(), Some("CC_Base_L_Thigh"));
    assert_eq!(mapped("right_wrist").as_deref(), Some("CC_Base_R_Hand"));
    let category = |f: usize| {
        let p = pose_from_frame(&bvh, &map, f, CaptureUp::Y, &body, path, "cmu").unwrap();
        Category::of(&body.pose(&p.to_params()).unwrap())
    };
    assert_eq!(category(0), Category::Stand);
    assert_eq!(category(1), Category::Sit);
}

/// Bodies bent over with the trunk level are not lying: a crouch scooping something up (CMU
/// 2_06) is on the floor, a stander washing its legs (CMU 2_10) stands.
#[test]
fn bent_over_captures_are_not_read_as_lying() {
    let body = DefaultBody::bundled().unwrap();
    for (file, want) in
        [("cmu_02_06_frame_400.bvh", Category::Floor), ("cmu_02_10_frame_400.bvh", Category::Stand)]
    {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mocap").join(file);
        let bvh = Bvh::load(&path).unwrap();
        let map = JointMap::of(&bvh, &path).unwrap();
        let pose = pose_from_frame(&bvh, &map, 0, CaptureUp::Y, &body, &path, "x").unwrap();
        let posed = body.pose(&pose.to_params()).unwrap();
        let trunk = posed.body_joints[12] - posed.body_joints[0];
        assert!(trunk.normalize().y < 0.55, "{file}: the trunk is near level");
        assert_eq!(Category::of(&posed), want, "{file}");
    }
}

fn bvh_error(text: &str) -> String {
    Bvh::parse(Path::new("bad.bvh"), text).unwrap_err().to_string()
}

/// Broken files are errors that name the file and the problem; none panics or hangs.
#[test]
fn bad_captures_are_clear_errors() {
    let body = DefaultBody::bundled().unwrap();
    let lib = PoseLibrary::bundled().unwrap();
    let good = bvh_of(&body, &[lib.get("sit_upright").unwrap().to_params()], "");
    let cut = &good[..good.len() - 40];
    for (text, says) in [
        ("", "HIERARCHY"),
        ("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n", "CHANNELS"),
        (cut, "truncated"),
        (&good.replace("MOTION\nFrames: 1", "MOTION\nFrames: -3"), "Frames"),
        (&good.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation"), "unknown channel"),
        (&good.replacen("0.0333333\n0.000000", "0.0333333\nNaN", 1), "frame 0 holds NaN"),
        (&format!("{good} 1.0"), "after the 1 frames"),
        (&good.replacen("JOINT", "}\nJOINT", 1), "JOINT outside"),
    ] {
        let e = bvh_error(text);
        assert!(e.starts_with("bad.bvh: ") && e.contains(says), "{says}: {e}");
    }
    // deep nesting is bounded, not a stack overflow
    let deep = format!(
        "HIERARCHY\nROOT a\n{{\nOFFSET 0 0 0\nCHANNELS 0\n{}",
        "JOINT b\n{\nOFFSET 0 0 0\nCHANNELS 0\n".repeat(200)
    );
    assert!(bvh_error(&deep).contains("deeper than"));
    // a skeleton that is not a person's: every missing joint is listed
    let robot = good.replace("LeftForeArm", "Link7").replace("Head", "Sensor");
    let bvh = Bvh::parse(Path::new("robot.bvh"), &robot).unwrap();
    let e = JointMap::of(&bvh, Path::new("robot.bvh")).unwrap_err().to_string();
    assert!(e.contains("robot.bvh") && e.contains("left_elbow") && e.contains("head"), "{e}");
    assert!(e.contains("Link7"), "the skeleton's joints are listed: {e}");
    // a frame past the end
    let bvh = Bvh::parse(Path::new("one.bvh"), &good).unwrap();
    let map = JointMap::of(&bvh, Path::new("one.bvh")).unwrap();
    let e = pose_from_frame(&bvh, &map, 5, CaptureUp::Y, &body, Path::new("one.bvh"), "x")
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame 5") && e.contains("1 frames"), "{e}");
}

/// `posa poses import` writes pose files that the library format reads and `posa place` uses;
/// an unknown skeleton fails with exit code 1 and the file named.
#[test]
fn the_cli_imports_frames_as_pose_files() {
    let dir = tempfile::tempdir().unwrap();
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/mocap/cmu_01_08_two_frames.bvh");
    let out = dir.path().join("poses");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_posa"))
        .args(["poses", "import", file, "--every", "1", "--name", "cmu_climb", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}{}", String::from_utf8_lossy(&o.stderr));
    let sit = posa::pose::Pose::load(&out.join("cmu_climb_f00001.json")).unwrap();
    assert_eq!(sit.family, "sitting");
    assert!(sit.description.contains("cmu_01_08_two_frames.bvh"));
    let stand = posa::pose::Pose::load(&out.join("cmu_climb_f00000.json")).unwrap();
    assert_eq!(stand.family, "standing");
    assert!(SMPLX_BODY_JOINTS.len() == 22 && text.contains("left_hip=CC_Base_L_Thigh"), "{text}");
    // a skeleton with no person's joints
    let robot = dir.path().join("robot.bvh");
    std::fs::write(&robot, common::ROBOT_BVH).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_posa"))
        .args(["poses", "import"])
        .arg(&robot)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("robot.bvh") && err.contains("left_hip") && !err.contains("panicked"),
        "{err}"
    );
}
