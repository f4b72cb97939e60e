//! The body models through their public interface: posing, the rest-pose correction, SMPL-X's
//! forward pass against a hand computation, and bad input.

mod common;

use common::{Synthetic, chain_joints};
use glam::Vec3;
use posa::body::{Body, BodyError, BodyParams, DefaultBody, SmplxBody, smplx_joint_index};
use std::f32::consts::FRAC_PI_2;

fn default_body() -> DefaultBody {
    DefaultBody::bundled().expect("the bundled body loads")
}

fn angle_deg(a: Vec3, b: Vec3) -> f32 {
    a.normalize().dot(b.normalize()).clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn default_body_has_the_documented_size() {
    let b = default_body();
    assert_eq!(b.vertex_count(), 13718);
    assert_eq!(b.faces().len(), 27420);
    assert_eq!(b.joint_names().len(), 104);
    assert_eq!(b.shape_count(), 10);
    // world frame: y-up, about 1.61 m tall, facing +Z (the nose is the front-most point)
    let v = b.template();
    let (lo, hi) = v.iter().fold((Vec3::MAX, Vec3::MIN), |(l, h), p| (l.min(*p), h.max(*p)));
    assert!((hi.y - lo.y - 1.611).abs() < 0.01, "height {}", hi.y - lo.y);
    assert!(hi.z > -lo.z, "the front of the body should point to +Z");
}

#[test]
fn identity_pose_reproduces_the_template() {
    let b = default_body();
    let posed = b.pose_uncorrected(&BodyParams::default()).unwrap();
    let err = posed
        .vertices
        .iter()
        .zip(b.template())
        .map(|(a, t)| (*a - *t).length())
        .fold(0.0, f32::max);
    assert!(err < 1e-6, "max deviation {err} m");
    // the corrected zero pose (a T-pose) leaves everything off the arms exactly where it was
    let t = b.pose(&BodyParams::default()).unwrap();
    let arm: Vec<usize> = b
        .joint_names()
        .iter()
        .enumerate()
        .filter(|(_, n)| {
            ["upperarm", "lowerarm", "wrist", "finger", "metacarpal"]
                .iter()
                .any(|k| n.starts_with(k))
        })
        .map(|(i, _)| i)
        .collect();
    let mut unmoved = 0;
    for v in 0..b.vertex_count() {
        if b.skin().influences(v).all(|(j, _)| !arm.contains(&j)) {
            assert!((t.vertices[v] - b.template()[v]).length() < 1e-6, "vertex {v} moved");
            unmoved += 1;
        }
    }
    assert!(unmoved > 8000, "{unmoved}");
}

#[test]
fn zero_pose_is_a_t_pose_on_the_default_body() {
    let b = default_body();
    let t = b.pose(&BodyParams::default()).unwrap();
    let a = b.pose_uncorrected(&BodyParams::default()).unwrap();
    let j = |name: &str| smplx_joint_index(name).unwrap();
    for (s, e, w, dir) in [
        ("left_shoulder", "left_elbow", "left_wrist", Vec3::X),
        ("right_shoulder", "right_elbow", "right_wrist", -Vec3::X),
    ] {
        let upper = t.body_joints[j(e)] - t.body_joints[j(s)];
        let fore = t.body_joints[j(w)] - t.body_joints[j(e)];
        assert!(angle_deg(upper, dir) < 1.0, "upper arm {upper}");
        assert!(angle_deg(fore, dir) < 1.0, "forearm {fore}");
        // the data's own rest pose has the arms well down
        let rest = a.body_joints[j(e)] - a.body_joints[j(s)];
        let down = angle_deg(rest, dir);
        assert!((35.0..60.0).contains(&down), "A-pose arm {down} degrees below horizontal");
        // bone lengths are kept by the correction
        assert!((upper.length() - rest.length()).abs() < 1e-5);
    }
}

#[test]
fn elbow_bend_moves_only_forearm_and_hand_rigidly() {
    let b = default_body();
    let zero = b.pose(&BodyParams::default()).unwrap();
    let mut p = BodyParams::default();
    p.body_pose[smplx_joint_index("left_elbow").unwrap() - 1] = Vec3::new(0.0, -FRAC_PI_2, 0.0);
    let bent = b.pose(&p).unwrap();
    let elbow = b.joint_index("lowerarm01.L").unwrap();
    let mut below = vec![false; b.joint_names().len()];
    below[elbow] = true;
    for (j, &par) in b.joint_parents().iter().enumerate() {
        if par >= 0 && below[par as usize] {
            below[j] = true;
        }
    }
    let mut rigid = Vec::new();
    for v in 0..b.vertex_count() {
        let infl: Vec<_> = b.skin().influences(v).collect();
        if infl.iter().all(|(j, _)| !below[*j]) {
            assert_eq!(
                zero.vertices[v], bent.vertices[v],
                "vertex {v} is off the forearm but moved"
            );
        } else if infl.iter().all(|(j, _)| below[*j]) {
            rigid.push(v);
        }
    }
    assert!(rigid.len() > 1000, "{} forearm/hand vertices", rigid.len());
    let e0 = zero.joints[elbow];
    let e1 = bent.joints[elbow];
    assert!((e0 - e1).length() < 1e-6, "the elbow itself stays");
    for (k, &v) in rigid.iter().enumerate() {
        let d0 = (zero.vertices[v] - e0).length();
        let d1 = (bent.vertices[v] - e1).length();
        assert!((d0 - d1).abs() < 1e-5, "distance to the elbow changed by {}", d0 - d1);
        let w = rigid[(k * 7919) % rigid.len()];
        let p0 = (zero.vertices[v] - zero.vertices[w]).length();
        let p1 = (bent.vertices[v] - bent.vertices[w]).length();
        assert!((p0 - p1).abs() < 1e-5, "pair distance changed by {}", p0 - p1);
    }
    // the forearm now points forwards (+Z) and the hand moved far
    let wrist = smplx_joint_index("left_wrist").unwrap();
    let fore = bent.body_joints[wrist] - bent.body_joints[smplx_joint_index("left_elbow").unwrap()];
    assert!(angle_deg(fore, Vec3::Z) < 2.0, "forearm {fore}");
    assert!((bent.body_joints[wrist] - zero.body_joints[wrist]).length() > 0.2);
}

fn random_pose(seed: u64) -> BodyParams {
    let mut s = seed;
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((s >> 33) as f32 / (1u64 << 31) as f32) * 2.0 - 1.0
    };
    let mut p = BodyParams::default();
    for r in p.body_pose.iter_mut() {
        *r = Vec3::new(next(), next(), next()) * 0.6;
    }
    p.global_orient = Vec3::new(next(), next(), next());
    p.transl = Vec3::new(next(), next(), next());
    p
}

#[test]
fn joints_follow_the_transforms_of_the_mesh() {
    let b = default_body();
    let rest = b.pose_uncorrected(&BodyParams::default()).unwrap();
    for seed in 0..4 {
        let posed = b.pose(&random_pose(seed)).unwrap();
        let mut checked = 0;
        for v in (0..b.vertex_count()).step_by(7) {
            let infl: Vec<_> = b.skin().influences(v).collect();
            if infl.len() != 1 {
                continue;
            }
            let j = infl[0].0;
            // a vertex rigidly on joint j keeps its distance to j and to j's children
            for (c, &par) in b.joint_parents().iter().enumerate() {
                if c == j || par == j as i32 {
                    let d0 = (rest.vertices[v] - rest.joints[c]).length();
                    let d1 = (posed.vertices[v] - posed.joints[c]).length();
                    assert!(
                        (d0 - d1).abs() < 2e-5,
                        "seed {seed} vertex {v} joint {c}: {d0} vs {d1}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 500);
        // the skinning transforms carry the rest joints onto the posed joints
        for (c, &par) in b.joint_parents().iter().enumerate() {
            let a = if par < 0 { posed.transforms[c] } else { posed.transforms[par as usize] };
            assert!((a.transform_point3(rest.joints[c]) - posed.joints[c]).length() < 1e-5);
        }
    }
}

#[test]
fn shape_moves_mesh_and_joints_together() {
    let b = default_body();
    let mut p = BodyParams::default();
    let h = |p: &BodyParams| {
        let v = b.pose(p).unwrap().vertices;
        v.iter().map(|x| x.y).fold(f32::MIN, f32::max)
            - v.iter().map(|x| x.y).fold(f32::MAX, f32::min)
    };
    let h0 = h(&p);
    p.betas = vec![2.0];
    let h2 = h(&p);
    assert!(
        (h2 - h0).abs() > 0.02,
        "two standard deviations of the first component change the height: {h0} -> {h2}"
    );
    let posed = b.pose(&p).unwrap();
    // the pelvis joint stays inside the shaped body's hips
    let pelvis = posed.body_joints[0];
    let near = posed.vertices.iter().filter(|v| (**v - pelvis).length() < 0.2).count();
    assert!(near > 100);
}

#[test]
fn posing_the_same_body_again_reuses_buffers() {
    let b = default_body();
    let mut out = posa::body::PosedBody::default();
    b.pose_into(&random_pose(1), &mut out).unwrap();
    let first = out.vertices.clone();
    b.pose_into(&random_pose(2), &mut out).unwrap();
    b.pose_into(&random_pose(1), &mut out).unwrap();
    assert_eq!(first, out.vertices, "posing is deterministic and the cache is transparent");
}

#[test]
fn smplx_matches_a_hand_computed_lbs() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("SMPLX_NEUTRAL.npz");
    let mut joints = chain_joints();
    joints[16] = [0.2, 0.3, 0.0]; // left_shoulder
    joints[18] = [0.5, 0.3, 0.0]; // left_elbow
    joints[20] = [0.8, 0.3, 0.0]; // left_wrist
    let mut s = Synthetic::new(joints);
    s.extra.push(([0.7, 0.3, 0.02], vec![(18, 1.0)])); // vertex 55: on the forearm
    s.extra.push(([0.5, 0.3, 0.1], vec![(16, 0.5), (18, 0.5)])); // vertex 56: blended
    // shape 0 lifts everything by 0.1 per unit; expression 0 (component 10) pushes vertex 56 in z
    for v in 0..57 {
        s.shapedirs.push((0, v, [0.0, 0.1, 0.0]));
    }
    s.shapedirs.push((10, 56, [0.0, 0.0, 0.2]));
    // pose feature (elbow = joint 18, entry [0][0]) moves vertex 55
    s.posedirs.push(((18 - 1) * 9, 55, [0.0, 0.01, 0.0]));
    s.write(&path);

    let body = SmplxBody::load(&path).unwrap();
    assert_eq!(body.name(), "smplx-neutral");
    assert_eq!(body.vertex_count(), 57);
    assert_eq!(body.shape_count(), 10);
    assert_eq!(body.expression_count(), 10);
    let mut p = BodyParams {
        betas: vec![0.5],
        expression: vec![0.5],
        transl: Vec3::new(1.0, 0.0, -2.0),
        ..Default::default()
    };
    p.body_pose[18 - 1] = Vec3::new(0.0, -FRAC_PI_2, 0.0);
    let posed = body.pose(&p).unwrap();
    // by hand: shaped elbow e' = (0.5, 0.35, 0); vertex 55 shaped (0.7, 0.35, 0.02), pose blend
    // (R - I)[0][0] = cos(-90) - 1 = -1 so -0.01 in y; Ry(-90) maps (x, y, z) -> (-z, y, x):
    // (0.2, -0.01, 0.02) -> (-0.02, -0.01, 0.2); + e' + transl = (1.48, 0.34, -1.8)
    let v55 = posed.vertices[55];
    assert!((v55 - Vec3::new(1.48, 0.34, -1.8)).length() < 1e-5, "{v55}");
    // vertex 56 shaped (0.5, 0.35, 0.1 + 0.5 * 0.2 = 0.2): half by the unrotated shoulder,
    // half by the elbow: (0.5,0.35,0.2) and R(0, 0, 0.2) + e' = (0.3, 0.35, 0) -> mean + transl
    let v56 = posed.vertices[56];
    assert!((v56 - Vec3::new(1.4, 0.35, -1.9)).length() < 1e-5, "{v56}");
    // joints: the wrist is carried round the elbow, the elbow stays
    assert!((posed.body_joints[18] - Vec3::new(1.5, 0.35, -2.0)).length() < 1e-5);
    assert!((posed.body_joints[20] - Vec3::new(1.5, 0.35, -1.7)).length() < 1e-5);
}

#[test]
fn smplx_zero_pose_reproduces_its_template_and_hand_pca_maps_through_components() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("SMPLX_FEMALE.npz");
    let mut s = Synthetic::new(chain_joints());
    s.hands_mean[0] = 0.3; // mean hand: index1 bent
    s.write(&path);
    let flat = SmplxBody::load_with(
        &path,
        posa::body::smplx::SmplxOptions { flat_hand_mean: true, ..Default::default() },
    )
    .unwrap();
    let posed = flat.pose(&BodyParams::default()).unwrap();
    for (a, t) in posed.vertices.iter().zip(flat.template()) {
        assert!((*a - *t).length() < 1e-6);
    }
    // with the mean hand (SMPL-X's default) the left index finger's children move
    let meanhand = SmplxBody::load(&path).unwrap();
    let posed = meanhand.pose(&BodyParams::default()).unwrap();
    assert!((posed.joints[26] - flat.template()[26]).length() > 1e-3);
    // PCA components are the identity here, so coefficients are the axis-angles
    let hand =
        meanhand.hand_pose_from_pca(posa::body::smplx::Hand::Left, &[0.1, 0.2, 0.3, 0.4]).unwrap();
    assert_eq!(hand.len(), 15);
    assert_eq!(hand[0], Vec3::new(0.1, 0.2, 0.3));
    assert_eq!(hand[1], Vec3::new(0.4, 0.0, 0.0));
    assert!(meanhand.hand_pose_from_pca(posa::body::smplx::Hand::Left, &[0.0; 46]).is_err());
}

/// One pose drives either body the same way: SMPL-X built on the default body's T-posed
/// skeleton and the default body agree on every body joint for random poses.
#[test]
fn the_same_pose_drives_default_body_and_smplx_alike() {
    let b = default_body();
    let t = b.pose(&BodyParams::default()).unwrap();
    let mut joints = chain_joints();
    for (j, p) in t.body_joints.iter().enumerate() {
        joints[j] = p.to_array();
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("SMPLX_MALE.npz");
    Synthetic::new(joints).write(&path);
    let smplx = SmplxBody::load_with(
        &path,
        posa::body::smplx::SmplxOptions { flat_hand_mean: true, ..Default::default() },
    )
    .unwrap();
    for seed in 10..16 {
        let p = random_pose(seed);
        let a = b.pose(&p).unwrap();
        let s = smplx.pose(&p).unwrap();
        for j in 0..22 {
            let d = (a.body_joints[j] - s.body_joints[j]).length();
            assert!(d < 1e-4, "seed {seed}: joint {j} differs by {d} m");
        }
    }
}

fn assert_err_mentions(r: Result<impl Sized, BodyError>, words: &[&str]) {
    let msg = match r {
        Ok(_) => panic!("expected an error mentioning {words:?}"),
        Err(e) => e.to_string(),
    };
    for w in words {
        assert!(msg.contains(w), "`{msg}` should mention `{w}`");
    }
}

#[test]
fn bad_smplx_files_give_errors_naming_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.npz");
    Synthetic::new(chain_joints()).write(&good);
    let bytes = std::fs::read(&good).unwrap();

    // missing file
    assert_err_mentions(SmplxBody::load(&dir.path().join("nope.npz")), &["nope.npz"]);
    // truncated
    let cut = dir.path().join("cut.npz");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    assert_err_mentions(SmplxBody::load(&cut), &["cut.npz"]);
    // not a zip at all
    let junk = dir.path().join("junk.npz");
    std::fs::write(&junk, b"definitely not numpy").unwrap();
    assert_err_mentions(SmplxBody::load(&junk), &["junk.npz"]);

    // wrong schema: a required key missing
    use ndarray_npy::NpzWriter;
    let partial = dir.path().join("partial.npz");
    let mut z = NpzWriter::new(std::fs::File::create(&partial).unwrap());
    z.add_array("v_template", &ndarray::Array2::<f32>::zeros((4, 3))).unwrap();
    z.add_array("f", &ndarray::Array2::<i32>::zeros((1, 3))).unwrap();
    z.finish().unwrap();
    assert_err_mentions(SmplxBody::load(&partial), &["partial.npz", "shapedirs", "missing"]);

    // wrong shape, NaN, out-of-range index
    let write_with =
        |name: &str, edit: &dyn Fn(&mut ndarray::Array2<f32>, &mut ndarray::Array2<i64>)| {
            let p = dir.path().join(name);
            let mut v = ndarray::Array2::<f32>::zeros((55, 3));
            let mut f = ndarray::Array2::<i64>::zeros((1, 3));
            edit(&mut v, &mut f);
            let mut z = NpzWriter::new(std::fs::File::create(&p).unwrap());
            z.add_array("v_template", &v).unwrap();
            z.add_array("f", &f).unwrap();
            z.finish().unwrap();
            p
        };
    let nan = write_with("nan.npz", &|v, _| v[[3, 1]] = f32::NAN);
    assert_err_mentions(SmplxBody::load(&nan), &["nan.npz", "v_template", "non-finite"]);
    let oob = write_with("oob.npz", &|_, f| f[[0, 2]] = 999);
    assert_err_mentions(SmplxBody::load(&oob), &["oob.npz", "`f`", "999", "out of range"]);
    // a header that claims far more data than the file holds is refused before allocating
    let hostile = dir.path().join("hostile.npz");
    {
        use std::io::Write;
        let mut z = zip::ZipWriter::new(std::fs::File::create(&hostile).unwrap());
        z.start_file("v_template.npy", zip::write::SimpleFileOptions::default()).unwrap();
        let mut header =
            "{'descr': '<f4', 'fortran_order': False, 'shape': (100000000000, 3), }".to_string();
        while !(header.len() + 11).is_multiple_of(64) {
            header.push(' ');
        }
        header.push('\n');
        z.write_all(b"\x93NUMPY\x01\x00").unwrap();
        z.write_all(&(header.len() as u16).to_le_bytes()).unwrap();
        z.write_all(header.as_bytes()).unwrap();
        z.write_all(&[0u8; 12]).unwrap();
        z.finish().unwrap();
    }
    assert_err_mentions(SmplxBody::load(&hostile), &["hostile.npz", "v_template", "claims"]);

    let p = dir.path().join("shape.npz");
    let mut z = NpzWriter::new(std::fs::File::create(&p).unwrap());
    z.add_array("v_template", &ndarray::Array2::<f32>::zeros((5, 4))).unwrap();
    z.finish().unwrap();
    assert_err_mentions(SmplxBody::load(&p), &["shape.npz", "v_template", "shape"]);
}

#[test]
fn bad_parameters_are_refused() {
    let b = default_body();
    let mut p = BodyParams::default();
    p.body_pose[3] = Vec3::new(f32::NAN, 0.0, 0.0);
    assert_err_mentions(b.pose(&p), &["left_knee", "not finite"]);
    let p = BodyParams { betas: vec![0.0; 11], ..Default::default() };
    assert_err_mentions(b.pose(&p), &["11 shape coefficients"]);
    let p = BodyParams { transl: Vec3::new(0.0, f32::INFINITY, 0.0), ..Default::default() };
    assert_err_mentions(b.pose(&p), &["transl"]);
}

#[test]
fn the_asset_can_be_rebuilt_from_the_shared_data() {
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/body/default_body_adult.npz");
    if !src.exists() {
        eprintln!("skipped: {} is not here", src.display());
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("body.npz");
    let s = posa::body::convert::convert_anny(&src, &out).unwrap();
    assert_eq!((s.vertices, s.joints, s.shapes), (13718, 104, 10));
    let rebuilt = DefaultBody::load(&out).unwrap();
    let bundled = default_body();
    assert_eq!(rebuilt.template(), bundled.template());
    assert_eq!(rebuilt.skin().weights, bundled.skin().weights);
    assert_eq!(rebuilt.meta().smplx_body_joints, bundled.meta().smplx_body_joints);
}

#[test]
fn placing_on_the_ground_matches_posing_with_the_returned_parameters() {
    let b = default_body();
    let sit = posa::pose::PoseLibrary::bundled().unwrap().get("sit_upright").unwrap().to_params();
    let at = Vec3::new(1.5, 0.4, -2.0);
    let (params, placed) = posa::body::place_on_ground(&b, &sit, at, 0.7).unwrap();
    let again = b.pose(&params).unwrap();
    for (p, q) in placed.vertices.iter().zip(&again.vertices) {
        assert!((*p - *q).length() < 1e-5);
    }
    let lowest = placed.vertices.iter().map(|v| v.y).fold(f32::MAX, f32::min);
    assert!((lowest - at.y).abs() < 1e-5);
    let pelvis = placed.body_joints[0];
    assert!((pelvis.x - at.x).abs() < 1e-5 && (pelvis.z - at.z).abs() < 1e-5);
    assert!(posa::body::place_on_ground(&b, &sit, Vec3::NAN, 0.0).is_err());
}
