//! Monocular fitting (`posa::fit`): the camera, the keypoint reader and its bad input, the pose
//! prior, and fits from clean and noisy keypoints.

use glam::{Vec2, Vec3};
use posa::body::{Body, BodyParams};
use posa::fit::eval::{SetSettings, errors, errors_of, make_case, pose_generator, procrustes};
use posa::fit::prior::{PriorSettings, training_poses};
use posa::fit::{
    Camera, ContactMode, FitError, FitSettings, Fitter, KEYPOINTS, Keypoints, PosePrior,
};
use posa::place::World;
use posa::pose::PoseLibrary;
use std::path::Path;
use std::sync::OnceLock;

mod common;
use common::room::{body, model, room};

fn prior() -> &'static PosePrior {
    static PRIOR: OnceLock<PosePrior> = OnceLock::new();
    PRIOR.get_or_init(|| PosePrior::bundled().unwrap())
}

fn fitter() -> Fitter<'static> {
    Fitter::new(body(), model(), prior()).unwrap()
}

fn camera_at(pos: Vec3, target: Vec3) -> Camera {
    Camera::look_at([1000.0, 1000.0, 640.0, 360.0], [1280, 720], pos, target, Vec3::Y).unwrap()
}

/// Clean keypoints of a body: every landmark projected, confidence 0.9.
fn clean_keypoints(camera: &Camera, params: &BodyParams) -> Keypoints {
    let posed = body().pose(params).unwrap();
    let pts = fitter().landmarks().positions(&posed);
    Keypoints {
        points: std::array::from_fn(|i| camera.project(pts[i]).unwrap()),
        confidence: [0.9; KEYPOINTS],
    }
}

#[test]
fn the_camera_projects_and_unprojects_and_round_trips_its_file() {
    let cam = camera_at(Vec3::new(1.0, 1.6, 0.5), Vec3::new(3.0, 0.9, 3.0));
    // looking at the target puts it at the principal point
    let c = cam.project(Vec3::new(3.0, 0.9, 3.0)).unwrap();
    assert!((c - Vec2::new(640.0, 360.0)).length() < 1e-2, "{c}");
    // a point above the target appears above the centre (image y grows downwards)
    assert!(cam.project(Vec3::new(3.0, 1.4, 3.0)).unwrap().y < 360.0);
    for (px, depth) in [(Vec2::new(10.0, 700.0), 0.7), (Vec2::new(1200.0, 33.0), 5.0)] {
        let p = cam.unproject(px, depth);
        assert!((cam.to_camera(p).z - depth).abs() < 1e-4);
        assert!((cam.project(p).unwrap() - px).length() < 1e-2);
        let ray = cam.ray(px);
        assert!(ray.dot((p - cam.position).normalize()) > 1.0 - 1e-6);
        // the projection's Jacobian against central differences
        let (_, du, dv) = cam.project_with_jacobian(p).unwrap();
        for k in 0..3 {
            let mut h = Vec3::ZERO;
            h[k] = 1e-3;
            let fd = (cam.project(p + h).unwrap() - cam.project(p - h).unwrap()) / 2e-3;
            assert!((fd.x - du[k]).abs() < 1e-2 * (1.0 + du[k].abs()), "{fd} {du}");
            assert!((fd.y - dv[k]).abs() < 1e-2 * (1.0 + dv[k].abs()), "{fd} {dv}");
        }
    }
    assert!(cam.project(cam.position - cam.forward()).is_none(), "behind the camera");
    let again = Camera::from_json(Path::new("c.json"), &cam.to_json()).unwrap();
    assert!((again.rotation - cam.rotation).abs_diff_eq(glam::Mat3::ZERO, 1e-6));
    assert_eq!((again.position, again.fx, again.width), (cam.position, cam.fx, cam.width));
}

fn keypoint_error(text: &str) -> String {
    match Keypoints::from_json(Path::new("frame_0001_keypoints.json"), text) {
        Ok(_) => panic!("accepted {text}"),
        Err(e) => {
            let m = e.to_string();
            assert!(m.contains("frame_0001_keypoints.json"), "{m}");
            m
        }
    }
}

fn flat(f: impl Fn(usize) -> [String; 3]) -> String {
    (0..KEYPOINTS).flat_map(f).collect::<Vec<_>>().join(",")
}

#[test]
fn bad_keypoint_files_are_clear_errors() {
    let ok = |i: usize| [format!("{}", 100 + 10 * i), "200".to_string(), "0.8".to_string()];
    let good = format!(r#"{{"people":[{{"pose_keypoints_2d":[{}]}}]}}"#, flat(ok));
    assert_eq!(Keypoints::from_json(Path::new("k.json"), &good).unwrap().detected(), 25);
    assert!(keypoint_error(r#"{"people":[]}"#).contains("no person"));
    assert!(keypoint_error(r#"{"version":1.3}"#).contains("no `people`"));
    assert!(keypoint_error(r#"{"people":[{"pose_keypoints_2d":[1,2"#).contains("not JSON"));
    let nan = good.replacen("200", "NaN", 1);
    assert!(keypoint_error(&nan).contains("NaN"));
    let null = good.replacen("200", "null", 1);
    assert!(keypoint_error(&null).contains("not a number"), "{}", keypoint_error(&null));
    let high = good.replacen("0.8", "1.5", 1);
    let m = keypoint_error(&high);
    assert!(m.contains("confidence 1.5 is outside 0..=1") && m.contains("Nose"), "{m}");
    let negative =
        flat(|i| if i == 2 { [ok(i)[0].clone(), "7".into(), "-0.1".into()] } else { ok(i) });
    let negative = format!(r#"{{"people":[{{"pose_keypoints_2d":[{negative}]}}]}}"#);
    let m = keypoint_error(&negative);
    assert!(m.contains("keypoint 2 (RShoulder): confidence -0.1"), "{m}");
    let short = r#"{"people":[{"pose_keypoints_2d":[1,2,0.5,3,4,0.5]}]}"#;
    assert!(keypoint_error(short).contains("has 6 numbers; BODY_25 has 75"));
    let coco = format!(r#"{{"people":[{{"pose_keypoints_2d":[{}]}}]}}"#, vec!["0"; 54].join(","));
    assert!(keypoint_error(&coco).contains("COCO"));
    let few = flat(|i| if i < 3 { ok(i) } else { ["0".into(), "0".into(), "0".into()] });
    let few = format!(r#"{{"people":[{{"pose_keypoints_2d":[{few}]}}]}}"#);
    assert!(keypoint_error(&few).contains("3 detected keypoints"));
    match Keypoints::load(Path::new("/nonexistent/kp.json")) {
        Err(FitError::Io { path, .. }) => assert_eq!(path, Path::new("/nonexistent/kp.json")),
        other => panic!("{other:?}"),
    }
    // of two people, the one with the larger total confidence
    let faint = flat(|i| [format!("{i}"), "1".into(), "0.1".into()]);
    let two = format!(
        r#"{{"people":[{{"pose_keypoints_2d":[{faint}]}},{{"pose_keypoints_2d":[{}]}}]}}"#,
        flat(ok)
    );
    let k = Keypoints::from_json(Path::new("k.json"), &two).unwrap();
    assert_eq!(k.confidence[0], 0.8);
}

#[test]
fn bad_cameras_are_clear_errors() {
    let bad = |text: &str| match Camera::from_json(Path::new("cam.json"), text) {
        Ok(_) => panic!("accepted {text}"),
        Err(e) => {
            let m = e.to_string();
            assert!(m.starts_with("cam.json"), "{m}");
            m
        }
    };
    let base =
        r#""width":1280,"height":720,"fx":1000,"fy":1000,"cx":640,"cy":360,"position":[1,1.5,1]"#;
    assert!(bad(&format!("{{{base}}}")).contains("needs `look_at` or `rotation`"));
    assert!(bad(&format!("{{{base},\"look_at\":[1,1.5,1]}}")).contains("camera's position"));
    assert!(
        bad(&format!("{{{base},\"rotation\":[[1,0,0],[0,2,0],[0,0,1]]}}")).contains("rotation")
    );
    assert!(bad(&format!("{{{base},\"look_at\":[3,1,3]")).contains("not a camera file"));
    assert!(
        bad(&base
            .replace("1000,\"fy\"", "-5,\"fy\"")
            .replace("\"width", "{\"width")
            .replace("[1,1.5,1]", "[1,1.5,1],\"look_at\":[3,1,3]}"))
        .contains("fx")
    );
    assert!(bad(&format!("{{{base},\"look_at\":[3,NaN,3]}}")).contains("NaN"));
    let (lo, hi) = room().scene.bounds();
    let p = Path::new("cam.json");
    // inside the room looking in: fine
    camera_at(Vec3::new(1.0, 1.6, 1.0), Vec3::new(3.0, 0.8, 3.0)).check_sees(p, lo, hi).unwrap();
    // outside the room looking away from it
    let away = camera_at(Vec3::new(-1.0, 1.6, 2.0), Vec3::new(-5.0, 1.6, 2.0));
    let m = away.check_sees(p, lo, hi).unwrap_err().to_string();
    assert!(m.contains("points away") && m.starts_with("cam.json"), "{m}");
    // far behind the scene
    let far = camera_at(Vec3::new(3.0, 1.6, 80.0), Vec3::new(3.0, 1.0, 2.0));
    assert!(far.check_sees(p, lo, hi).unwrap_err().to_string().contains("outside the scene"));
}

fn random_pose(seed: u64) -> [Vec3; 21] {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    std::array::from_fn(|_| {
        Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
    })
}

#[test]
fn the_pose_prior_prefers_library_poses_to_random_ones() {
    // the poses the prior is fitted from (the captured ones are not among them)
    let lib = PoseLibrary::designed().unwrap();
    let check = |prior: &PosePrior, what: &str| {
        let worst_library =
            lib.poses().iter().map(|p| prior.energy(&p.body_pose)).fold(f64::MIN, f64::max);
        let best_random = (0..50).map(|s| prior.energy(&random_pose(s))).fold(f64::MAX, f64::min);
        assert!(
            worst_library < best_random,
            "{what}: the worst library pose scores {worst_library}, the best random one {best_random}"
        );
        for p in lib.poses() {
            let nll = prior.negative_log_likelihood(&p.body_pose);
            assert!(nll < prior.negative_log_likelihood(&random_pose(7)), "{what}: {}", p.name);
        }
    };
    assert!(prior().components.len() >= 4, "{}", prior().source);
    check(prior(), "the shipped prior");
    // a small prior fitted here, from the library and 60 generator poses
    let data = training_poses(body(), 60, 3, &|_| {}).unwrap();
    let settings = PriorSettings { components: 3, iterations: 20, ..Default::default() };
    let small = PosePrior::fit(&data, &settings, "test".into()).unwrap();
    check(&small, "a prior fitted in the test");
    // its file round trip keeps the energies
    let again = PosePrior::from_json(Path::new("p.json"), &small.to_json()).unwrap();
    let pose = random_pose(11);
    assert!((again.energy(&pose) - small.energy(&pose)).abs() < 1e-6 * small.energy(&pose).abs());
    assert!(
        PosePrior::from_json(Path::new("p.json"), "{}").unwrap_err().to_string().contains("p.json")
    );
}

#[test]
fn procrustes_undoes_a_similarity_and_errors_are_zero_on_the_truth() {
    let posed = body()
        .pose(&PoseLibrary::bundled().unwrap().get("sit_upright").unwrap().to_params())
        .unwrap();
    let src: Vec<glam::DVec3> = posed.body_joints.iter().map(|p| p.as_dvec3()).collect();
    let q = glam::DQuat::from_euler(glam::EulerRot::YXZ, 0.7, -0.3, 0.2);
    let dst: Vec<glam::DVec3> =
        src.iter().map(|p| q * *p * 1.3 + glam::DVec3::new(1.0, 2.0, -3.0)).collect();
    let aligned = procrustes(&src, &dst);
    let worst = aligned.iter().zip(&dst).map(|(a, b)| (*a - *b).length()).fold(0.0, f64::max);
    assert!(worst < 1e-9, "{worst}");
    let e = errors(&posed.body_joints, &posed.vertices, &posed.body_joints, &posed.vertices);
    assert!(e.values().iter().all(|v| *v < 1e-3) && e.pelvis == 0.0, "{e:?}");
    // a body moved 10 cm has no pelvis-aligned error, but a 100 mm pelvis error and world
    // PJE and V2V
    let moved: Vec<Vec3> = posed.vertices.iter().map(|v| *v + Vec3::X * 0.1).collect();
    let mj: Vec<Vec3> = posed.body_joints.iter().map(|v| *v + Vec3::X * 0.1).collect();
    let e = errors(&posed.body_joints, &posed.vertices, &mj, &moved);
    assert!(e.aligned_pje < 1e-3 && e.aligned_v2v < 1e-3 && e.p_pje < 1e-3, "{e:?}");
    for world in [e.pelvis, e.pje, e.v2v] {
        assert!((world - 100.0).abs() < 1e-3, "{e:?}");
    }
}

/// A body of known pose and translation seen from a known camera, clean keypoints, RGB only:
/// the fit recovers the pose (pelvis-aligned joints) and the translation.
#[test]
fn a_fit_from_clean_keypoints_recovers_the_pose_and_translation() {
    let lib = PoseLibrary::bundled().unwrap();
    let mut truth = lib.get("stand_wave").unwrap().to_params();
    // not a library pose: the left knee and elbow bent, the head turned, an arm raised
    let j = |n: &str| posa::body::smplx_joint_index(n).unwrap() - 1;
    truth.body_pose[j("left_knee")] += Vec3::new(0.35, 0.0, 0.0);
    truth.body_pose[j("left_elbow")] += Vec3::new(0.0, -0.5, 0.0);
    truth.body_pose[j("head")] += Vec3::new(0.0, 0.4, 0.0);
    truth.body_pose[j("right_shoulder")] += Vec3::new(0.0, 0.0, 0.4);
    truth.global_orient = Vec3::new(0.0, 2.4, 0.0);
    truth.transl = Vec3::new(3.0, 0.0, 2.5);
    let posed = body().pose(&truth).unwrap();
    let camera = camera_at(Vec3::new(1.2, 1.5, 0.6), posed.body_joints[0]);
    let k = clean_keypoints(&camera, &truth);
    let settings = FitSettings { contacts: ContactMode::None, ..Default::default() };
    let f = fitter().fit(&camera, &k, None, &settings, &mut |_| true).unwrap();
    let e = errors_of(body(), &truth, &f).unwrap();
    eprintln!("clean keypoints: {e:?}");
    assert!(e.aligned_pje < 25.0 && e.p_pje < 20.0, "{e:?}");
    assert!(e.pelvis < 50.0 && e.pje < 60.0, "{e:?}");
    let reproj = f.stage1.reprojection / 25.0;
    // under 3 px RMS: the pose prior (20 in the last round) keeps the pose a little off
    // exact keypoints, which the joint errors above bound
    assert!(reproj < 9.0, "mean squared re-projection error {reproj} px²");
    assert!(f.timing.total_ms < 20_000.0);
}

/// Noisy, partly occluded keypoints of bodies the population search placed in the demo room:
/// every mode gives a fit near the truth, and POSA's stage 2 brings the vertices its map puts in
/// contact nearer the scene than the RGB-only fit has them.
#[test]
fn fits_from_noisy_keypoints_in_the_room_land_near_the_truth() {
    let r = room();
    let world = World { scene: &r.scene, bvh: &r.bvh, sdf: &r.sdf };
    let fitter = fitter();
    let generator = pose_generator(body(), 5, 20).unwrap();
    let settings = SetSettings { seed: 5, ..Default::default() };
    let cases: Vec<_> = (0..20)
        .filter_map(|i| {
            make_case(&world, body(), model(), fitter.landmarks(), &generator, i, &settings)
                .unwrap()
        })
        .take(3)
        .collect();
    assert_eq!(cases.len(), 3);
    // mean distance to the scene of some vertices of a fitted body
    let gap = |vertices: &[Vec3], set: &[u32]| {
        set.iter().map(|&i| r.sdf.value(vertices[i as usize]).abs()).sum::<f32>() / set.len() as f32
    };
    for case in &cases {
        assert!(case.keypoints.detected() >= 6);
        let fit = |mode| {
            let s = FitSettings { contacts: mode, ..Default::default() };
            let f = fitter.fit(&case.camera, &case.keypoints, Some(&r.sdf), &s, &mut |_| true);
            let f = f.unwrap();
            let e = errors_of(body(), &case.truth, &f).unwrap();
            eprintln!("{} {mode:?}: {e:?}", case.name);
            assert!(e.aligned_pje < 150.0 && e.p_pje < 100.0 && e.pelvis < 600.0, "{mode:?} {e:?}");
            assert!(f.params.validate(10, 0).is_ok());
            f
        };
        let rgb = fit(ContactMode::None);
        assert!(rgb.stage2.is_none() && rgb.contact_vertices.is_empty());
        let prox = fit(ContactMode::Prox);
        assert!(prox.stage2.is_some_and(|t| t.contact > 0.0));
        // POSA's term is not robust: every vertex of its map ends nearer the scene
        let posa = fit(ContactMode::Posa);
        assert!(posa.stage2.is_some_and(|t| t.contact > 0.0));
        let (with, without) = (
            gap(&posa.vertices, &posa.contact_vertices),
            gap(&rgb.vertices, &posa.contact_vertices),
        );
        assert!(with < without, "contact vertices {with} m from the scene, {without} m without");
    }
}

fn posa(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_posa")).args(args).output().expect("runs")
}

/// `posa fit-eval` writes a set that `posa fit` reads; `posa fit` exports the fit and reports
/// it, and refuses bad input with a message naming the file, not a panic.
#[test]
fn the_cli_makes_a_set_fits_a_case_and_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_string_lossy().into_owned();
    let room = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb");
    let set = d("set");
    let o = posa(&["fit-eval", "--scene", room, "--count", "1", "--seed", "3", "--out", &set]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("| posa |") && out.contains("| prox |") && out.contains("| none |"),
        "{out}"
    );
    let case = std::fs::read_dir(&set).unwrap().next().unwrap().unwrap().path();
    let cam = case.join("camera.json").to_string_lossy().into_owned();
    let kp = case.join("keypoints.json").to_string_lossy().into_owned();
    let (glb, report) = (d("fit.glb"), d("fit.json"));
    let args = ["fit", "--scene", room, "--camera", &cam, "--keypoints", &kp, "--out", &glb];
    let o = posa(&[&args[..], &["--report", &report]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["fit"]["contacts"], "posa");
    assert!(r["fit"]["stage2"]["contact"].as_f64().unwrap() >= 0.0);
    let back = posa::export::read_exported(Path::new(&glb)).unwrap();
    let bodies: Vec<_> = back.bodies().collect();
    assert_eq!(bodies.len(), 1);
    assert_eq!(bodies[0].vertex_count, body().vertex_count());
    assert!(back.scene_parts().count() > 10);
    // bad input: the message names the file, the exit code is 1, nothing panics
    let nobody = d("nobody.json");
    std::fs::write(&nobody, r#"{"people":[]}"#).unwrap();
    let away = d("away.json");
    std::fs::write(
        &away,
        r#"{"width":1280,"height":720,"fx":1000,"fy":1000,"cx":640,"cy":360,
            "position":[-1,1.6,2],"look_at":[-5,1.6,2]}"#,
    )
    .unwrap();
    for (camera, keypoints, file) in [(&cam, &nobody, &nobody), (&away, &kp, &away)] {
        let o = posa(&[
            "fit",
            "--scene",
            room,
            "--camera",
            camera,
            "--keypoints",
            keypoints,
            "--out",
            &glb,
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains(file.as_str()) && !err.contains("panicked"), "{err}");
    }
}

/// The evaluation's intervals: a constant has a zero-width interval, a sample's interval holds
/// its statistic, a wider spread gives a wider interval, and a paired comparison counts the
/// cases each side wins.
#[test]
fn bootstrap_intervals_hold_their_estimate_and_widen_with_the_spread() {
    use posa::fit::stats::{bootstrap, mean, median, paired};
    let flat = bootstrap(&[5.0; 40], mean, 1);
    assert_eq!((flat.estimate, flat.low, flat.high), (5.0, 5.0, 5.0));
    let narrow: Vec<f64> = (0..60).map(|i| 10.0 + (i % 7) as f64 * 0.1).collect();
    let wide: Vec<f64> = (0..60).map(|i| 10.0 + (i % 7) as f64 * 3.0).collect();
    for (data, statistic) in [(&narrow, mean as fn(&[f64]) -> f64), (&wide, median)] {
        let i = bootstrap(data, statistic, 7);
        assert!(i.low <= i.estimate && i.estimate <= i.high, "{i:?}");
    }
    let (n, w) = (bootstrap(&narrow, mean, 3), bootstrap(&wide, mean, 3));
    assert!(w.high - w.low > 10.0 * (n.high - n.low), "{n:?} {w:?}");
    // the same seed gives the same interval
    assert_eq!(bootstrap(&wide, mean, 3), w);
    let better: Vec<f64> = wide.iter().enumerate().map(|(i, v)| v - 1.0 - (i % 2) as f64).collect();
    let p = paired(&better, &wide, 5);
    assert_eq!((p.a_better, p.cases), (60, 60));
    assert!(p.mean.high < 0.0 && (p.mean.estimate + 1.5).abs() < 1e-9, "{p:?}");
}

/// `posa fit-eval` with two seeds: one folder per set, the world, aligned and Procrustes errors
/// in every row, the intervals and the paired differences in the report.
#[test]
fn the_cli_pools_several_sets_and_prints_intervals() {
    let dir = tempfile::tempdir().unwrap();
    let room = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb");
    let out = dir.path().join("sets");
    let report = dir.path().join("report.json");
    let o = posa(&[
        "fit-eval",
        "--scene",
        room,
        "--count",
        "2",
        "--seed",
        "4,5",
        "--modes",
        "none,posa",
        "--out",
        &out.to_string_lossy(),
        "--report",
        &report.to_string_lossy(),
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{text}{}", String::from_utf8_lossy(&o.stderr));
    for set in ["demo_room-seed4", "demo_room-seed5"] {
        assert_eq!(std::fs::read_dir(out.join(set)).unwrap().count(), 2, "{set}");
        assert!(text.contains(&format!("| {set} |")), "{text}");
    }
    assert!(text.contains("| method | PJE | V2V | aligned PJE |"), "{text}");
    assert!(text.contains("| posa - none |"), "{text}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["cases"].as_array().unwrap().len(), 4);
    for row in r["tables"]["rows"].as_array().unwrap() {
        for name in ["PJE", "V2V", "aligned PJE", "p.PJE", "pelvis"] {
            let m = &row[name]["mean"];
            let (lo, est, hi) = (
                m["low"].as_f64().unwrap(),
                m["estimate"].as_f64().unwrap(),
                m["high"].as_f64().unwrap(),
            );
            assert!(lo <= est && est <= hi && est > 0.0, "{name}: {m}");
        }
    }
    for case in r["cases"].as_array().unwrap() {
        let e = &case["results"]["posa"]["errors"];
        // a body off by its pelvis error cannot have world joints closer than the aligned ones
        // by more than that error
        let (w, a, p) = (
            e["pje"].as_f64().unwrap(),
            e["aligned_pje"].as_f64().unwrap(),
            e["pelvis"].as_f64().unwrap(),
        );
        assert!(w <= a + p + 1e-6 && a <= w + p + 1e-6, "{e}");
    }
    assert_eq!(r["tables"]["paired"].as_array().unwrap().len(), 3);
}

mod scans {
    //! The body proxy fitted to clothed scans (`posa::fit::scan`).
    use super::prior;
    use glam::Vec3;
    use posa::body::DefaultBody;
    use posa::fit::scan_eval::{Garment, dressed_set, score_case};
    use posa::fit::{ScanFitSettings, ScanFitter};
    use std::path::Path;

    /// Dressed bodies of known pose (each garment once) are fitted close to their truth: the
    /// pelvis within a few centimetres, the joints within a few more.
    #[test]
    fn dressed_bodies_are_fitted_close_to_their_pose() {
        let body = DefaultBody::bundled().unwrap();
        let settings = ScanFitSettings::default();
        let fitter = ScanFitter::new(&body, prior(), settings.body_points).unwrap();
        let cases = dressed_set(&body, 4, 7).unwrap();
        let garments: Vec<Garment> = cases.iter().map(|c| c.garment).collect();
        assert_eq!(garments, Garment::ALL.to_vec());
        let mut mpjpe = Vec::new();
        for case in &cases {
            let (fit, r) = score_case(&fitter, &body, case, &settings).unwrap();
            assert!(fit.seconds < 30.0);
            assert!(r.pelvis_mm < 60.0, "{r:?}");
            assert!(fit.error.outside_share < 0.3, "{r:?}");
            mpjpe.push(r.mpjpe_mm);
        }
        mpjpe.sort_by(f32::total_cmp);
        assert!(mpjpe[1] < 40.0, "MPJPE (mm) {mpjpe:?}");
    }

    /// Scans nobody could wear are refused with an error naming the file: empty, not finite,
    /// 100 m tall, a whole room, or a shape no library pose comes near.
    #[test]
    fn bad_scans_are_refused_with_the_file_named() {
        let body = DefaultBody::bundled().unwrap();
        let settings = ScanFitSettings::default();
        let fitter = ScanFitter::new(&body, prior(), settings.body_points).unwrap();
        let fit = |name: &str, v: &[Vec3], t: &[[u32; 3]]| {
            fitter
                .fit(Path::new(name), v, t, &settings, &mut |_| {})
                .map(|_| ())
                .unwrap_err()
                .to_string()
        };
        let e = fit("empty.obj", &[], &[]);
        assert!(e.contains("empty.obj") && e.contains("no triangles"), "{e}");
        let tri = [Vec3::ZERO, Vec3::X, Vec3::new(f32::NAN, 1.0, 0.0)];
        let e = fit("nan.obj", &tri, &[[0, 1, 2]]);
        assert!(e.contains("nan.obj") && e.contains("not finite"), "{e}");
        let tall = [Vec3::ZERO, Vec3::X, Vec3::new(0.0, 100.0, 0.0)];
        let e = fit("tall.obj", &tall, &[[0, 1, 2]]);
        assert!(e.contains("tall.obj") && e.contains("100.0 m across"), "{e}");
        let room = posa::scene::Scene::import(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/demo_room.glb"),
            &Default::default(),
        )
        .unwrap();
        let e = fit("room.glb", &room.vertices, &room.triangles);
        assert!(e.contains("room.glb") && e.contains("a whole room"), "{e}");
        // a ball 1.6 m across: a person fits inside, and follows nothing
        let (v, t) = ball(0.8, Vec3::new(0.0, 0.9, 0.0));
        let e = fit("ball.obj", &v, &t);
        assert!(e.contains("ball.obj") && e.contains("no library pose comes near"), "{e}");
    }

    /// A UV sphere (outward triangles).
    fn ball(r: f32, c: Vec3) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let (rings, segs) = (16u32, 32u32);
        let mut v = Vec::new();
        for i in 0..=rings {
            let th = i as f32 / rings as f32 * std::f32::consts::PI;
            for j in 0..segs {
                let ph = j as f32 / segs as f32 * std::f32::consts::TAU;
                v.push(c + Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin()) * r);
            }
        }
        let at = |i: u32, j: u32| i * segs + j % segs;
        let mut t = Vec::new();
        for i in 0..rings {
            for j in 0..segs {
                t.push([at(i, j), at(i, j + 1), at(i + 1, j)]);
                t.push([at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)]);
            }
        }
        (v, t)
    }
}
