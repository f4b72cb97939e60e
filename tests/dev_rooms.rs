//! The development rooms (`assets/rooms/`, real CC0 furniture from three sources, assembled by
//! `tools/furniture/`): they import in metres and y-up whatever their files' units and axes,
//! what they afford is found by geometry and agrees with the rooms' manifest (seats facing where
//! a person on them looks, beds' pillow ends), a ceiling named like the floor stays a ceiling,
//! and library poses placed in them use them plausibly.
//!
//! `guest_room` is held out: no test reads it.

use glam::{Vec2, Vec3};
use posa::body::DefaultBody;
use posa::bvh::TriangleBvh;
use posa::model::PosaModel;
use posa::place::*;
use posa::pose::PoseLibrary;
use posa::scene::{ImportOptions, Scene};
use posa::sdf::{Sdf, SdfSettings};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const ROOMS: [&str; 6] = ["bedroom", "living_room", "dining_room", "office", "bathroom", "studio"];

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/rooms")
}

fn manifest() -> &'static Value {
    static M: OnceLock<Value> = OnceLock::new();
    M.get_or_init(|| {
        serde_json::from_str(&std::fs::read_to_string(dir().join("manifest.json")).unwrap())
            .unwrap()
    })
}

fn entry(id: &str) -> &'static Value {
    manifest()["rooms"].as_array().unwrap().iter().find(|r| r["id"] == id).unwrap()
}

struct Loaded {
    scene: Scene,
    bvh: TriangleBvh,
    sdf: Sdf,
}

/// A room imported with the default options (units and up axis detected), its field at 3 cm
/// built in memory (no cache written into the repository).
fn load(id: &str) -> Loaded {
    let file = dir().join(entry(id)["files"][0].as_str().unwrap());
    let scene = Scene::import(&file, &ImportOptions::default()).unwrap();
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let settings = SdfSettings { voxel: 0.03, ..Default::default() };
    let sdf = Sdf::build(&scene, &bvh, settings, &|_| true).unwrap();
    Loaded { scene, bvh, sdf }
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect()
}

fn v3(v: &Value) -> Vec3 {
    Vec3::from_slice(&floats(v))
}

fn v2(v: &Value) -> Vec2 {
    let a = floats(v);
    // directions are (x, y, z) in the manifest, positions (x, z)
    if a.len() == 3 { Vec2::new(a[0], a[2]) } else { Vec2::new(a[0], a[1]) }
}

#[test]
fn rooms_import_in_metres_and_y_up_whatever_their_files_say() {
    for id in ROOMS {
        let r = load(id);
        let (lo, hi) = r.scene.bounds();
        let size = entry(id)["size_m"].as_array().unwrap();
        let want = Vec3::new(
            size[0].as_f64().unwrap() as f32,
            size[2].as_f64().unwrap() as f32,
            size[1].as_f64().unwrap() as f32,
        );
        // the walls' thickness may add up to 0.2 m
        let got = hi - lo;
        assert!(
            (got.x - want.x).abs() < 0.25
                && (got.y - want.y).abs() < 0.25
                && (got.z - want.z).abs() < 0.25,
            "{id}: extents {got}, manifest {want}"
        );
    }
}

#[test]
fn what_the_rooms_afford_agrees_with_their_manifest() {
    let seats = ["sofa", "armchair", "dining_chair", "office_chair", "stool", "bench", "toilet"];
    let (mut found, mut facing_ok, mut seats_total) = (0, 0, 0);
    let (mut beds, mut heads_ok) = (0, 0);
    for id in ROOMS {
        let r = load(id);
        let room = Affordances::find(&World { scene: &r.scene, bvh: &r.bvh, sdf: &r.sdf });
        assert!(room.floor.is_some_and(|f| f.abs() < 0.03), "{id}: floor {:?}", room.floor);
        for piece in entry(id)["pieces"].as_array().unwrap() {
            let cat = piece["category"].as_str().unwrap();
            let (lo, hi) = (v3(&piece["bbox_min_m"]), v3(&piece["bbox_max_m"]));
            let inside = |s: &Surface| {
                s.centre[0] > lo.x && s.centre[0] < hi.x && s.centre[1] > lo.z && s.centre[1] < hi.z
            };
            if seats.contains(&cat) {
                seats_total += 1;
                let seat = room
                    .of_kind(Kind::Seat)
                    .map(|(_, s)| s)
                    .filter(|s| inside(s))
                    .max_by(|a, b| a.area.total_cmp(&b.area));
                let Some(seat) = seat else {
                    eprintln!("{id}: no seat found on {}", piece["piece"]);
                    continue;
                };
                found += 1;
                if let Some(f) = piece.get("faces_dir").filter(|f| !f.is_null()) {
                    let slots = seat.seat_slots();
                    let ok =
                        slots.iter().all(|(_, d)| d.is_none_or(|d| Vec2::from(d).dot(v2(f)) > 0.7));
                    if ok {
                        facing_ok += 1;
                    } else {
                        eprintln!("{id}: {} faces {:?}, manifest {f}", piece["piece"], slots);
                    }
                }
            }
            if cat == "bed" {
                beds += 1;
                let bed = room.of_kind(Kind::Bed).map(|(_, s)| s).find(|s| inside(s));
                let bed =
                    bed.unwrap_or_else(|| panic!("{id}: no bed surface on {}", piece["piece"]));
                let end = bed.head_end.map(Vec2::from);
                if end.is_some_and(|e| e.dot(v2(&piece["pillow_dir"])) > 0.9) {
                    heads_ok += 1;
                } else {
                    eprintln!("{id}: head end {end:?}, manifest {}", piece["pillow_dir"]);
                }
            }
        }
    }
    // every bed is found with its pillow end; nearly every seat, facing the right way
    assert_eq!(heads_ok, beds, "beds");
    assert!(found as f32 >= 0.9 * seats_total as f32, "seats found {found} of {seats_total}");
    assert!(facing_ok as f32 >= 0.85 * found as f32, "seats facing right {facing_ok} of {found}");
}

#[test]
fn a_ceiling_named_like_the_floor_keeps_the_air_outside() {
    // the studio's ceiling is a part named `room_1_floor`, as some exporters write it
    let r = load("studio");
    let ceiling = posa::scene::labels::class_id("ceiling").unwrap();
    let named_floor = r
        .scene
        .parts
        .iter()
        .filter(|p| p.names.iter().any(|n| n.starts_with("room_1_floor")))
        .collect::<Vec<_>>();
    assert!(named_floor.len() >= 2, "the studio has its floor and its ceiling named alike");
    assert!(named_floor.iter().any(|p| p.label == ceiling), "the ceiling is labelled by its shape");
    // the air at standing height is outside; what is inside is about the furniture and walls
    let (lo, hi) = r.scene.bounds();
    let mut inside = 0;
    let mut total = 0;
    for ix in 1..40 {
        for iz in 1..40 {
            let p = Vec3::new(
                lo.x + (hi.x - lo.x) * ix as f32 / 40.0,
                2.1,
                lo.z + (hi.z - lo.z) * iz as f32 / 40.0,
            );
            total += 1;
            inside += usize::from(r.sdf.value(p) < 0.0);
        }
    }
    assert!(
        (inside as f32) < 0.05 * total as f32,
        "{inside} of {total} points at 2.1 m are inside"
    );
    assert!(r.sdf.inside_fraction() < 0.2, "inside share {}", r.sdf.inside_fraction());
}

#[test]
fn library_poses_use_the_development_rooms_plausibly() {
    let body = DefaultBody::bundled().unwrap();
    let model = PosaModel::bundled().unwrap();
    let lib = PoseLibrary::bundled().unwrap();
    let settings = PopulateSettings::default();
    let mut all = UseScore::default();
    for id in ROOMS {
        let r = load(id);
        let world = World { scene: &r.scene, bvh: &r.bvh, sdf: &r.sdf };
        let placer = Placer { world, body: &body, model: &model, settings: &settings };
        let mut score = UseScore::default();
        for (k, pose) in lib.poses().iter().enumerate() {
            let request = Request { name: pose.name.clone(), params: pose.to_params() };
            match place_one(&placer, &request, &[], k as u64, &|_| true).unwrap() {
                Outcome::Placed(p) => {
                    if !p.verdict.plausible {
                        eprintln!("{id}: {} {:?}", pose.name, p.verdict);
                    }
                    score.add(&p.verdict);
                    assert!(p.check.non_collision > 0.9, "{id}: {} {:?}", pose.name, p.check);
                }
                Outcome::Unplaced { reason, .. } => {
                    eprintln!("{id}: {} not placed: {reason}", pose.name);
                    score.judged += 1;
                }
            }
        }
        eprintln!("{id}: plausible use {:.2}", score.share());
        assert!(score.share() >= 0.95, "{id}: plausible use {:.2}", score.share());
        all.judged += score.judged;
        all.plausible += score.plausible;
    }
    assert!(all.share() >= 0.97, "over all rooms: plausible use {:.3}", all.share());
}

fn piece(id: &str, name: &str) -> &'static Value {
    entry(id)["pieces"].as_array().unwrap().iter().find(|p| p["piece"] == name).unwrap()
}

/// `pose` placed with `seed` on what lies within 0.5 m of a manifest piece (the search's
/// region around it).
fn place_near(r: &Loaded, pose: &str, seed: u64, at: Vec2) -> Box<Placed> {
    let body = DefaultBody::bundled().unwrap();
    let model = PosaModel::bundled().unwrap();
    let params = PoseLibrary::bundled().unwrap().get(pose).unwrap().to_params();
    let mut settings = PopulateSettings::default();
    settings.search.region = Some([at.x, at.y, 0.5]);
    let world = World { scene: &r.scene, bvh: &r.bvh, sdf: &r.sdf };
    let placer = Placer { world, body: &body, model: &model, settings: &settings };
    let request = Request { name: pose.into(), params };
    match place_one(&placer, &request, &[], seed, &|_| true).unwrap() {
        Outcome::Placed(p) => p,
        Outcome::Unplaced { reason, .. } => panic!("{pose} with seed {seed} not placed: {reason}"),
    }
}

#[test]
fn a_sitter_on_a_stool_higher_than_its_knees_sits_on_the_seat_top() {
    // the office's stool is 0.58 m high: the feet of a seated default body do not reach the
    // floor from it, and the energy's foot contacts would pull the body down beside it
    let r = load("office");
    let stool = piece("office", "polyhaven_painted_wooden_stool");
    let top = v3(&stool["bbox_max_m"]).y;
    let room = Affordances::find(&World { scene: &r.scene, bvh: &r.bvh, sdf: &r.sdf });
    for seed in 0..3 {
        let p = place_near(&r, "sit_upright", seed, v2(&stool["position_m"]));
        assert!(p.verdict.plausible, "seed {seed}: {:?}", p.verdict);
        let pelvis = Vec3::from(p.joints.pelvis);
        let seat = room.near(pelvis, &[Kind::Seat], 0.1, 0.35).expect("a seat under the pelvis");
        assert_eq!(seat.class, "stool", "seed {seed}");
        // the buttocks (the lowest points within 0.2 m of the pelvis) on the top, not below it
        let buttocks = p
            .vertices
            .iter()
            .filter(|v| Vec2::new(v.x - pelvis.x, v.z - pelvis.z).length() < 0.2)
            .map(|v| v.y)
            .fold(f32::INFINITY, f32::min);
        assert!((buttocks - top).abs() < 0.04, "seed {seed}: buttocks at {buttocks}, top {top}");
        // so the feet hang above the floor
        let lowest = p.vertices.iter().map(|v| v.y).fold(f32::INFINITY, f32::min);
        assert!(lowest > 0.05, "seed {seed}: lowest point {lowest}");
    }
}

#[test]
fn a_sitter_in_the_armchair_passes_the_check_between_its_arms() {
    // the bedroom's armchair: a deep seat on a solid base, arms either side, a loose pillow
    let r = load("bedroom");
    let chair = piece("bedroom", "kaykit_armchair");
    let (lo, hi) = (v3(&chair["bbox_min_m"]), v3(&chair["bbox_max_m"]));
    let room = Affordances::find(&World { scene: &r.scene, bvh: &r.bvh, sdf: &r.sdf });
    // the arms: the ledges inside the chair's box, either side of its seat
    let faces = v2(&chair["faces_dir"]);
    let side = Vec2::new(-faces.y, faces.x);
    let arms: Vec<f32> = room
        .of_kind(Kind::Ledge)
        .map(|(_, s)| Vec2::from(s.centre))
        .filter(|c| c.x > lo.x && c.x < hi.x && c.y > lo.z && c.y < hi.z)
        .map(|c| c.dot(side))
        .collect();
    let (a0, a1) =
        arms.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(arms.len() >= 2 && a1 - a0 > 0.5, "the armchair's arms: {arms:?}");
    for (pose, seed) in [("sit_upright", 0), ("sit_relaxed", 1), ("sit_upright", 2)] {
        let p = place_near(&r, pose, seed, v2(&chair["position_m"]));
        let settings = PopulateSettings::default();
        assert!(p.check.passes(&settings), "{pose} {seed}: {:?}", p.check);
        assert!(p.verdict.plausible, "{pose} {seed}: {:?}", p.verdict);
        let pelvis = Vec3::from(p.joints.pelvis);
        let across = Vec2::new(pelvis.x, pelvis.z).dot(side);
        assert!(across > a0 + 0.1 && across < a1 - 0.1, "{pose} {seed}: pelvis {pelvis}");
        assert!(pelvis.x > lo.x && pelvis.x < hi.x && pelvis.z > lo.z && pelvis.z < hi.z);
    }
}
