//! `posa place`, `posa populate` and `posa eval` end to end on the demo room.

use std::path::Path;
use std::process::Command;

mod common;

fn posa(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_posa")).args(args).output().expect("runs")
}

/// Runs `posa` and checks that it succeeded; its standard output.
fn posa_ok(args: &[&str]) -> String {
    let o = posa(args);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{}\n{stdout}", String::from_utf8_lossy(&o.stderr));
    stdout
}

const ROOM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes/demo_room.glb");

/// A JSON report a command wrote.
fn read_json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn validate(files: &[&Path]) {
    common::validate_gltf(files);
}

#[test]
fn populate_exports_a_scene_that_reads_back_and_validates() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("populated.glb");
    let gltf = dir.path().join("populated.gltf");
    let report = dir.path().join("report.json");
    let png = dir.path().join("populated.png");
    let stdout = posa_ok(&[
        "populate",
        ROOM,
        "--poses",
        "sit_upright,stand_wave,lie_back",
        "--seed",
        "4",
        "--out",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
        "--preview",
        png.to_str().unwrap(),
    ]);
    assert!(stdout.contains("3 of 3 placed"), "{stdout}");
    let r: serde_json::Value = read_json(&report);
    let bodies = r["bodies"].as_array().unwrap();
    assert_eq!(bodies.len(), 3);
    for b in bodies {
        assert_eq!(b["placed"], true, "{b}");
        assert!(b["energy"]["total"].as_f64().unwrap().is_finite());
        assert!(b["check"]["non_collision"].as_f64().unwrap() >= 0.9);
        assert!(b["timing_ms"]["total_ms"].as_f64().unwrap() > 0.0);
        assert!(b["candidates"].as_u64().unwrap() >= 10);
    }
    assert!(r["summary"]["plausibility"]["contact"].as_f64().unwrap() > 0.99);
    assert!(png.exists());

    // read back: the bodies with their parameters, the room's parts
    let back = posa::export::read_exported(&out).unwrap();
    let people: Vec<_> = back.bodies().collect();
    assert_eq!(people.len(), 3);
    assert_eq!(people[0].extras["posa"]["pose"], "sit_upright");
    let params: posa::body::BodyParams =
        serde_json::from_value(people[0].extras["posa"]["params"].clone()).unwrap();
    assert_eq!(
        params.transl.to_array().map(|v| v as f64),
        [0, 1, 2].map(|i| { bodies[0]["params"]["transl"][i].as_f64().unwrap() as f32 as f64 })
    );
    assert_eq!(people[0].vertex_count, 13718);
    assert_eq!(back.scene_parts().count(), 70);

    // the same as .gltf + .bin, and both pass the Khronos validator
    let o = posa(&["populate", ROOM, "--poses", "kneel", "--out", gltf.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.path().join("populated.bin").exists());
    validate(&[&out, &gltf]);
}

/// `--settle`: a sitter given standing on the sofa's seat (its lowest point on the cushion's
/// top, 0.43 m) sits down on it, feet on the floor; without it, the local refinement leaves it
/// up on the sofa.
#[test]
fn place_settle_sits_down_a_sitter_given_standing_on_the_seat() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("placed.glb");
    let place = |settle: bool| {
        let report = dir.path().join(format!("placed_{settle}.json"));
        let mut args = vec![
            "place",
            ROOM,
            "--pose",
            "sit_upright",
            "--at",
            "3.15,0.43,3.85,3.14159",
            "--out",
            out.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ];
        if settle {
            args.push("--settle");
        }
        posa_ok(&args);
        let r: serde_json::Value = read_json(&report);
        r["bodies"][0].clone()
    };
    let touched = |b: &serde_json::Value| -> Vec<String> {
        b["touches"].as_array().unwrap().iter().map(|t| t[0].as_str().unwrap().into()).collect()
    };
    let settled = place(true);
    let t = touched(&settled);
    assert!(t.contains(&"floor".into()) && t.contains(&"sofa".into()), "{settled}");
    let height = |b: &serde_json::Value| b["params"]["transl"][1].as_f64().unwrap();
    assert!(height(&settled) < 0.6, "{settled}");
    let plain = place(false);
    assert!(!touched(&plain).contains(&"floor".into()), "{plain}");
    assert!(height(&plain) > height(&settled) + 0.2, "{plain}");
    validate(&[&out]);
}

#[test]
fn place_refines_a_rough_placement_and_eval_scores() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("placed.glb");
    let report = dir.path().join("placed.json");
    // standing 20 cm above the floor: it comes down onto it
    posa_ok(&[
        "place",
        ROOM,
        "--pose",
        "stand_arms_down",
        "--at",
        "3,0.2,2,0.5",
        "--betas",
        "1.5,-0.5",
        "--out",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    let r: serde_json::Value = read_json(&report);
    let b = &r["bodies"][0];
    assert_eq!(b["check"]["contact"], 1.0, "{b}");
    assert_eq!(b["touches"][0][0], "floor", "{b}");
    assert_eq!(b["params"]["betas"], serde_json::json!([1.5, -0.5]), "{b}");
    validate(&[&out]);

    let eval = dir.path().join("eval.json");
    let stdout = posa_ok(&[
        "eval",
        ROOM,
        "--poses",
        "sit_upright,stand_wave",
        "--samples",
        "2",
        "--clusters",
        "3",
        "--population",
        "--report",
        eval.to_str().unwrap(),
    ]);
    assert!(stdout.contains("non-collision") && stdout.contains("entropy"), "{stdout}");
    let e: serde_json::Value = read_json(&eval);
    assert_eq!(e["plausibility"]["samples"], 4);
    assert_eq!(e["population"]["overlapping_pairs"], 0);
    assert_eq!(e["diversity"]["k"], 3);
    // every placement carries its main joints in world metres: a sitter's pelvis above its
    // feet, a stander's head above its pelvis
    for p in e["per_pose"].as_array().unwrap() {
        let placed = p["placements"].as_array().unwrap();
        assert_eq!(placed.len(), 2, "{p}");
        for q in placed {
            let y = |joint: &str| q["joints"][joint][1].as_f64().unwrap();
            assert!(y("head") > y("pelvis") && y("pelvis") > y("left_foot"), "{q}");
            assert!(q["support"].as_str().is_some() && q["energy"].as_f64().is_some(), "{q}");
        }
    }
}

#[test]
fn bad_placement_input_is_an_error_not_a_panic() {
    let cases: [(&[&str], &str); 5] = [
        (&["populate", ROOM, "--poses", "no_such_pose", "--out", "/tmp/x.glb"], "no_such_pose"),
        (
            &["populate", "/nonexistent/room.glb", "--poses", "kneel", "--out", "/tmp/x.glb"],
            "room.glb",
        ),
        (&["place", ROOM, "--pose", "kneel", "--at", "1,2", "--out", "/tmp/x.glb"], "--at"),
        (&["place", ROOM, "--pose", "kneel", "--at", "1,nan,2,0", "--out", "/tmp/x.glb"], "--at"),
        (&["populate", ROOM, "--poses", "kneel", "--out", "/tmp/x.stl"], "extension"),
    ];
    for (args, needle) in cases {
        let o = posa(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle) && !err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn populate_with_a_scan_exports_the_scan_not_the_proxy() {
    let dir = tempfile::tempdir().unwrap();
    let scan = dir.path().join("cube.obj");
    // any topology: a 40 cm cube at the proxy's pelvis height
    let mut obj = String::new();
    for k in 0..8 {
        let x = if k & 1 == 0 { -0.2 } else { 0.2 };
        let y = if k & 2 == 0 { 0.7 } else { 1.1 };
        let z = if k & 4 == 0 { -0.2 } else { 0.2 };
        obj += &format!("v {x} {y} {z}\n");
    }
    obj += "f 1 2 4\nf 1 4 3\nf 5 7 8\nf 5 8 6\nf 1 5 6\nf 1 6 2\nf 3 4 8\nf 3 8 7\nf 1 3 7\nf 1 7 5\nf 2 6 8\nf 2 8 4\n";
    std::fs::write(&scan, obj).unwrap();
    let out = dir.path().join("scan.glb");
    let o = posa(&[
        "populate",
        ROOM,
        "--poses",
        "stand_arms_down",
        "--count",
        "2",
        "--scan",
        scan.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let back = posa::export::read_exported(&out).unwrap();
    let people: Vec<_> = back.bodies().collect();
    assert_eq!(people.len(), 2);
    for p in &people {
        assert_eq!(p.vertex_count, 8, "{}", p.name);
        assert!(p.name.starts_with("cube_stand_arms_down"), "{}", p.name);
        assert!(p.extras["posa"]["scan"].as_str().unwrap().ends_with("cube.obj"));
    }
    validate(&[&out]);
    let o = posa(&[
        "populate",
        ROOM,
        "--poses",
        "kneel,lie_back",
        "--scan",
        scan.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("one pose"));
}

/// A body parameter file (an SMPL-X fit's `.npz`, or the `params` JSON an export keeps) drives
/// the proxy: its pose and shape are kept, the placement replaces its own.
#[test]
fn a_parameter_file_is_a_proxy() {
    use ndarray::{Array1, Array2};
    use ndarray_npy::NpzWriter;
    let dir = tempfile::tempdir().unwrap();
    let lib = posa::pose::PoseLibrary::bundled().unwrap();
    let sit = lib.get("sit_upright").unwrap().to_params();
    let npz = dir.path().join("fit.npz");
    {
        let mut w = NpzWriter::new(std::fs::File::create(&npz).unwrap());
        let pose: Vec<f32> = sit.body_pose.iter().flat_map(|r| r.to_array()).collect();
        w.add_array("body_pose", &Array2::from_shape_vec((1, 63), pose).unwrap()).unwrap();
        w.add_array("global_orient", &Array1::from(sit.global_orient.to_array().to_vec())).unwrap();
        w.add_array("betas", &Array2::from_shape_vec((1, 2), vec![0.8f32, -0.4]).unwrap()).unwrap();
        w.add_array("transl", &Array1::from(vec![10.0f32, 0.0, 10.0])).unwrap();
        w.finish().unwrap();
    }
    let out = dir.path().join("fit.glb");
    let report = dir.path().join("fit.json");
    let o = posa(&[
        "populate",
        ROOM,
        "--poses",
        npz.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = read_json(&report);
    let b = &r["bodies"][0];
    assert_eq!(b["pose"], "fit");
    assert_eq!(b["params"]["betas"], serde_json::json!([0.8f32, -0.4f32]), "{b}");
    let placed: posa::body::BodyParams = serde_json::from_value(b["params"].clone()).unwrap();
    assert_eq!(placed.body_pose, sit.body_pose);
    assert!(placed.transl.x < 7.0, "placed inside the 6 m room, not at the file's 10 m");

    // the JSON an export keeps works the same way; a broken file names itself
    let json = dir.path().join("again.json");
    std::fs::write(&json, serde_json::to_string(&b["params"]).unwrap()).unwrap();
    let o = posa(&[
        "place",
        ROOM,
        "--pose",
        json.to_str().unwrap(),
        "--at",
        "5.2,0,3.1,-1.57",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bad = dir.path().join("bad.npz");
    std::fs::write(&bad, b"not a zip").unwrap();
    let o =
        posa(&["populate", ROOM, "--poses", bad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.npz") && !err.contains("panicked"), "{err}");
}

/// A user's own SMPL-X body (here a synthetic file of the real schema, 3485 vertices: SMPL-X
/// itself is licensed) is populated through the correspondence with the default body: the
/// sitter on a seat, the stander on the floor, and the export holds the SMPL-X meshes.
#[test]
fn populate_places_a_users_smplx_body() {
    let dir = tempfile::tempdir().unwrap();
    let npz = dir.path().join("SMPLX_NEUTRAL.npz");
    common::smplx_like_default_body(&npz);
    let out = dir.path().join("smplx.glb");
    let report = dir.path().join("smplx.json");
    let stdout = posa_ok(&[
        "populate",
        ROOM,
        "--poses",
        "sit_upright,stand_arms_down",
        "--smplx",
        npz.to_str().unwrap(),
        "--seed",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    eprintln!("{stdout}");
    assert!(
        stdout.contains("3485 vertices, paired with the default body's in the T-pose"),
        "{stdout}"
    );
    assert!(stdout.contains("2 of 2 placed"), "{stdout}");
    let r: serde_json::Value = read_json(&report);
    let seats = ["chair", "sofa", "seating", "stool", "bed", "cushion"];
    for b in r["bodies"].as_array().unwrap() {
        assert_eq!(b["placed"], true, "{b}");
        assert!(b["body"].as_str().unwrap().contains("smplx"), "{b}");
        // the map it was placed with (with seed 2 the sitter's first map only found placements
        // sunk too deep into the sofa for this rigidly skinned body, and a retry's map served)
        assert!(b["map_seed"].is_u64(), "{b}");
        assert!(b["check"]["non_collision"].as_f64().unwrap() >= 0.9, "{b}");
        let touched: Vec<&str> =
            b["touches"].as_array().unwrap().iter().map(|t| t[0].as_str().unwrap()).collect();
        assert!(touched.contains(&"floor"), "{b}");
        if b["pose"] == "sit_upright" {
            assert!(touched.iter().any(|t| seats.contains(t)), "{touched:?}");
        }
    }
    let (doc, _, _) = gltf::import(&out).unwrap();
    let counts: Vec<usize> = doc
        .meshes()
        .flat_map(|m| m.primitives().map(|p| p.get(&gltf::Semantic::Positions).unwrap().count()))
        .collect();
    assert_eq!(counts.iter().filter(|&&n| n == 3485).count(), 2, "{counts:?}");
    validate(&[&out]);

    // a file that is not an SMPL-X model is an error that names it
    let bad = dir.path().join("broken.npz");
    std::fs::write(&bad, b"not a zip").unwrap();
    let o = posa(&[
        "populate",
        ROOM,
        "--poses",
        "sit_upright",
        "--smplx",
        bad.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("broken.npz"));
}

/// Clothed scans with no pose given: `fit-scan` writes a proxy that reads back as body
/// parameters, and `populate --scan` fits each scan's proxy itself and places it as the pose
/// the scan has (a sitting scan on a seat, a standing one on the floor), exporting the scans.
#[test]
fn scans_are_fitted_and_placed_as_the_pose_they_have() {
    let dir = tempfile::tempdir().unwrap();
    let scans = dir.path().join("scans");
    let report = dir.path().join("set.json");
    let o = posa(&[
        "fit-scan-eval",
        "--count",
        "6",
        "--seed",
        "3",
        "--scans",
        scans.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains("| all | 6 |"), "{out}");
    let set: serde_json::Value = read_json(&report);
    let family = |i: usize| set["cases"][i]["family"].as_str().unwrap().to_string();
    let sitter = (0..6).find(|&i| family(i) == "sitting").expect("a sitting case");
    let stander = (0..6).find(|&i| family(i) == "standing").expect("a standing case");
    let scan = |i: usize| scans.join(format!("case_{i}.glb"));

    let proxy = dir.path().join("proxy.json");
    let o = posa(&["fit-scan", scan(sitter).to_str().unwrap(), "--out", proxy.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("mm from the body on average"), "{said}");
    let params = posa::body::params_file::read_params(&proxy).unwrap();
    assert!(params.body_pose.iter().any(|r| r.length() > 0.5), "a bent pose");

    let room = dir.path().join("room.glb");
    let o = posa(&[
        "populate",
        ROOM,
        "--scan",
        scan(sitter).to_str().unwrap(),
        "--scan",
        scan(stander).to_str().unwrap(),
        "--out",
        room.to_str().unwrap(),
    ]);
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(said.contains("proxy fitted from"), "{said}");
    assert!(said.contains("sits on a seat") && said.contains("stands on the floor"), "{said}");
    let back = posa::export::read_exported(&room).unwrap();
    let people: Vec<_> = back.bodies().collect();
    assert_eq!(people.len(), 2);
    assert!(people.iter().all(|p| p.extras["posa"]["scan"].as_str().is_some()));
    validate(&[&room]);

    // a scan that is no person is refused, naming it
    let o = posa(&["fit-scan", ROOM, "--out", proxy.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("demo_room.glb") && err.contains("whole room"), "{err}");
}

/// The clothed stand-ins of `assets/scans/` (rigged characters posed with their own skeletons,
/// none made from the default body) are placed in a development room as people in their poses
/// would be: the sitters on seats, the lier on a bed or sofa, the stander on the floor, each
/// touching its support.
#[test]
fn clothed_characters_are_placed_in_a_development_room_as_their_poses_are() {
    let dir = tempfile::tempdir().unwrap();
    let scans = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scans/");
    let room = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/rooms/studio.glb");
    let out = dir.path().join("studio.glb");
    let report = dir.path().join("studio.json");
    let scan = |f: &str| format!("{scans}{f}");
    let (a, b, c, d) = (
        scan("casual_man_sitting.glb"),
        scan("formal_woman_sitting.glb"),
        scan("casual_woman_lying.glb"),
        scan("suit_man_standing.glb"),
    );
    let said = posa_ok(&[
        "populate",
        room,
        "--seed",
        "3",
        "--scan",
        &a,
        "--scan",
        &b,
        "--scan",
        &c,
        "--scan",
        &d,
        "--out",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    let line = |name: &str| {
        said.lines().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("{name}: {said}"))
    };
    assert!(line("casual_man_sitting").contains("sits on a seat"), "{said}");
    assert!(line("formal_woman_sitting").contains("sits on a seat"), "{said}");
    let lier = line("casual_woman_lying");
    assert!(lier.contains("lies on a bed") || lier.contains("lies on a sofa"), "{said}");
    assert!(line("suit_man_standing").contains("stands on the floor"), "{said}");
    for name in
        ["casual_man_sitting", "formal_woman_sitting", "casual_woman_lying", "suit_man_standing"]
    {
        assert!(line(name).contains("contact 1"), "{name} touches nothing: {said}");
    }
    let back = posa::export::read_exported(&out).unwrap();
    assert_eq!(back.bodies().count(), 4);
    validate(&[&out]);
}

/// `populate --preview`'s overview looks into a room whose walls are solid boxes: the walls
/// between the room's middle and the camera are left out, so a red crate in the middle, lower
/// than the walls, is seen there as well as from the top.
#[test]
fn the_preview_overview_looks_into_a_room_with_solid_walls() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("room.mtl"),
        "newmtl plaster\nKd 0.7 0.7 0.7\nnewmtl red\nKd 1 0 0\nnewmtl wood\nKd 0.5 0.4 0.3\n",
    )
    .unwrap();
    let mut obj = String::from("mtllib room.mtl\n");
    let mut n = 0;
    let mut cuboid = |obj: &mut String, name: &str, mat: &str, lo: [f32; 3], hi: [f32; 3]| {
        for i in 0..8 {
            let p = [0, 1, 2].map(|k| if (i >> k) & 1 == 0 { lo[k] } else { hi[k] });
            *obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
        }
        *obj += &format!("o {name}\nusemtl {mat}\n");
        for q in
            [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
        {
            let [a, b, c, d] = q.map(|i| i + n + 1);
            *obj += &format!("f {a} {b} {c}\nf {a} {c} {d}\n");
        }
        n += 8;
    };
    cuboid(&mut obj, "floor", "wood", [-1.7, -0.1, -1.7], [1.7, 0.0, 1.7]);
    cuboid(&mut obj, "wall_north", "plaster", [-1.7, 0.0, -1.7], [1.7, 3.0, -1.5]);
    cuboid(&mut obj, "wall_south", "plaster", [-1.7, 0.0, 1.5], [1.7, 3.0, 1.7]);
    cuboid(&mut obj, "wall_west", "plaster", [-1.7, 0.0, -1.5], [-1.5, 3.0, 1.5]);
    cuboid(&mut obj, "wall_east", "plaster", [1.5, 0.0, -1.5], [1.7, 3.0, 1.5]);
    cuboid(&mut obj, "crate", "red", [-0.25, 0.0, -0.25], [0.25, 0.5, 0.25]);
    let room = dir.path().join("room.obj");
    std::fs::write(&room, obj).unwrap();
    let png = dir.path().join("preview.png");
    posa_ok(&[
        "populate",
        room.to_str().unwrap(),
        "--poses",
        "stand_arms_down",
        "--scale",
        "1",
        "--up",
        "y",
        "--out",
        dir.path().join("out.glb").to_str().unwrap(),
        "--preview",
        png.to_str().unwrap(),
    ]);
    let img = image::open(&png).unwrap().to_rgb8();
    let red_in = |x0: u32, x1: u32| {
        (x0..x1)
            .flat_map(|x| (0..img.height()).map(move |y| (x, y)))
            .filter(|&(x, y)| {
                let p = img.get_pixel(x, y).0;
                p[0] > 120 && p[1] < 60 && p[2] < 60
            })
            .count()
    };
    let half = img.width() / 2;
    let (iso, top) = (red_in(0, half), red_in(half, img.width()));
    assert!(top > 200, "the crate from the top: {top} red pixels");
    assert!(iso > 200, "the crate in the overview: {iso} red pixels (top view {top})");
}

#[test]
fn suggest_ranks_the_poses_that_use_the_surface_pointed_at() {
    let dir = tempfile::tempdir().unwrap();
    let poses = "stand_arms_down,sit_upright,lie_back,kneel,sit_relaxed";
    // (spot, the category the first suggestion must have, the support it must use)
    let cases = [
        ("3.95,0.45,0.77", "sit", "seat/chair"),
        ("1.2,0.6,1.2", "lie", "bed/bed"),
        ("2.5,0.0,3.3", "", "floor/floor"),
    ];
    for (at, category, support) in cases {
        let report = dir.path().join("suggest.json");
        let out = dir.path().join("suggest.glb");
        let said = posa_ok(&[
            "suggest",
            ROOM,
            "--at",
            at,
            "--top",
            "2",
            "--poses",
            poses,
            "--out",
            out.to_str().unwrap(),
            "--report",
            report.to_str().unwrap(),
        ]);
        assert!(said.contains("the best 2"), "{said}");
        let r: serde_json::Value = read_json(&report);
        let ranking = r["ranking"].as_array().unwrap();
        assert_eq!(ranking.len(), 5, "every pose is ranked");
        let first = &ranking[0];
        assert_eq!(first["rank"], 1);
        assert_eq!(first["use"]["plausible"], true, "{first}");
        assert_eq!(first["use"]["support"], support, "at {at}: {first}");
        if !category.is_empty() {
            assert_eq!(first["category"], category, "at {at}: {first}");
        }
        // the energies rise within the plausible ones on that surface
        let on: Vec<f64> = ranking
            .iter()
            .filter(|e| e["use"]["support"] == support && e["use"]["plausible"] == true)
            .map(|e| e["energy"]["total"].as_f64().unwrap())
            .collect();
        assert!(on.windows(2).all(|w| w[0] <= w[1]), "{on:?}");
        validate(&[&out]);
    }
}

#[test]
fn suggest_refuses_a_bad_spot_or_radius() {
    for (args, needle) in [
        (vec!["--at", "1,2"], "--at"),
        (vec!["--at", "1,nan,2"], "--at"),
        (vec!["--at", "1,0,2", "--radius", "10"], "--radius"),
        (vec!["--at", "1,0,2", "--top", "0"], "--top"),
    ] {
        let mut a = vec!["suggest", ROOM, "--poses", "kneel"];
        a.extend(args);
        let o = posa(&a);
        assert!(!o.status.success());
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(needle), "{e}");
    }
}

#[test]
fn populate_varies_shape_pose_and_look_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("varied.glb");
    let report = dir.path().join("varied.json");
    posa_ok(&[
        "populate",
        ROOM,
        "--poses",
        "stand_arms_down",
        "--count",
        "3",
        "--vary",
        "shape,pose,look",
        "--seed",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    let r: serde_json::Value = read_json(&report);
    let bodies = r["bodies"].as_array().unwrap();
    assert_eq!(bodies.len(), 3);
    let betas: Vec<&serde_json::Value> = bodies.iter().map(|b| &b["params"]["betas"]).collect();
    assert!(betas[0] != betas[1] && betas[1] != betas[2], "{betas:?}");
    validate(&[&out]);
    // the bodies are plain colours from the palette, not contact colours
    let (doc, _, _) = gltf::import(&out).unwrap();
    let colours: Vec<[f32; 4]> = doc
        .meshes()
        .filter(|m| m.name().is_some_and(|n| n.starts_with("stand_arms_down")))
        .map(|m| {
            m.primitives().next().unwrap().material().pbr_metallic_roughness().base_color_factor()
        })
        .collect();
    assert_eq!(colours.len(), 3, "{colours:?}");
    assert!(colours.iter().all(|c| posa::pose::variety::PALETTE.contains(c)), "{colours:?}");
    assert!(colours[0] != colours[1]);
    let e = posa(&[
        "populate",
        ROOM,
        "--poses",
        "kneel",
        "--vary",
        "shape",
        "--betas",
        "1",
        "--out",
        "/tmp/x.glb",
    ]);
    assert!(String::from_utf8_lossy(&e.stderr).contains("--betas"));
}

#[test]
fn populate_on_fills_the_named_seats_and_beds() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("filled.glb");
    let report = dir.path().join("filled.json");
    posa_ok(&[
        "populate",
        ROOM,
        "--on",
        "bed:1,chair:2",
        "--out",
        out.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    let r: serde_json::Value = read_json(&report);
    let bodies = r["bodies"].as_array().unwrap();
    assert_eq!(bodies.len(), 3);
    let supports: Vec<&str> = bodies.iter().filter_map(|b| b["use"]["support"].as_str()).collect();
    assert!(supports.contains(&"bed/bed"), "{supports:?}");
    assert!(supports.iter().filter(|s| s.starts_with("seat/")).count() >= 1, "{supports:?}");
    validate(&[&out]);
    let e = posa(&["populate", ROOM, "--on", "bathtub", "--out", "/tmp/x.glb"]);
    assert!(!e.status.success());
    assert!(String::from_utf8_lossy(&e.stderr).contains("bathtub"));
}

#[test]
fn populate_skinned_writes_rigged_people_that_skin_to_the_placed_bodies() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain.glb");
    let skinned = dir.path().join("skinned.glb");
    let poses = "sit_upright,lie_back,stand_wave";
    for (out, extra) in [(&plain, None), (&skinned, Some("--skinned"))] {
        let mut args = vec!["populate", ROOM, "--poses", poses, "--out", out.to_str().unwrap()];
        args.extend(extra);
        posa_ok(&args);
    }
    let plain = posa::export::read_exported(&plain).unwrap();
    let read = posa::export::read_exported(&skinned).unwrap();
    let (a, b): (Vec<_>, Vec<_>) = (plain.bodies().collect(), read.bodies().collect());
    assert_eq!(a.len(), 3);
    assert_eq!(b.len(), 3);
    for (p, s) in a.iter().zip(&b) {
        assert!(!p.skinned && s.skinned, "{} / {}", p.name, s.name);
        assert!(!s.extras["posa"]["params"].is_null());
        assert_eq!(p.extras["posa"]["params"], s.extras["posa"]["params"]);
        let worst = p.positions.iter().zip(&s.positions).map(|(x, y)| x.distance(*y));
        let worst = worst.fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "{}: a skinned vertex is {worst} m from the plain export's", s.name);
    }
    // the room is the same, unskinned
    assert_eq!(plain.scene_parts().count(), read.scene_parts().count());
    assert!(read.scene_parts().all(|n| !n.skinned));
    validate(&[skinned.as_path()]);

    // the preview of the file as read back shows the skinned people
    let png = dir.path().join("rigged.png");
    let stdout =
        posa_ok(&["scene", "preview", skinned.to_str().unwrap(), "--out", png.to_str().unwrap()]);
    assert!(stdout.contains("3 people (3 skinned)"), "{stdout}");
    let picture = image::open(&png).unwrap().to_rgb8();
    let background = *picture.get_pixel(0, 0);
    let drawn = picture.pixels().filter(|p| **p != background).count();
    assert!(drawn > picture.len() / 3 / 10, "the preview is nearly empty");
    // a file that is not a glTF is named in the error
    let bad = dir.path().join("not_a.glb");
    std::fs::write(&bad, b"not a glTF").unwrap();
    let o = posa(&["scene", "preview", bad.to_str().unwrap(), "--out", png.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && stderr.contains("not_a.glb"), "{stderr}");
}
