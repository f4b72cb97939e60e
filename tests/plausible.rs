//! What rooms afford and the judge of plausible use: surfaces found by geometry on the demo
//! room (the sofa's back, the bed's pillow end), pose categories read from joints, the judge
//! telling a seat from an armrest and a head at the pillows from one at the foot end, and
//! placement using the surfaces that suit a pose.

use glam::{Quat, Vec2, Vec3};
use posa::body::Body;
use posa::place::*;
use posa::pose::PoseLibrary;

mod common;
use common::room::{body, model, room};

fn world() -> World<'static> {
    let r = room();
    World { scene: &r.scene, bvh: &r.bvh, sdf: &r.sdf }
}

fn request(pose: &str) -> Request {
    let params = PoseLibrary::bundled().unwrap().get(pose).unwrap().to_params();
    Request { name: pose.into(), params }
}

fn place(pose: &str, seed: u64, support: Support) -> Box<Placed> {
    let mut s = PopulateSettings::default();
    s.search.support = support;
    let placer = Placer { world: world(), body: body(), model: model(), settings: &s };
    match place_one(&placer, &request(pose), &[], seed, &|_| true).unwrap() {
        Outcome::Placed(p) => p,
        Outcome::Unplaced { name, reason } => panic!("{name} not placed: {reason}"),
    }
}

#[test]
fn the_demo_rooms_surfaces_are_found_by_their_shape() {
    let room = Affordances::find(&world());
    let floor = room.floor.expect("the demo room has a floor");
    assert!(floor.abs() < 0.02, "floor at {floor}");
    // the bed: its top is a bed surface, the head end towards the pillows (-Z)
    let bed = room
        .of_kind(Kind::Bed)
        .map(|(_, s)| s)
        .find(|s| s.contains(1.2, 1.15, 0.0))
        .expect("the bed's top is a bed surface");
    let end = Vec2::from(bed.head_end.expect("the pillows mark the head end"));
    assert!(end.dot(Vec2::NEG_Y) > 0.9, "head end {end}");
    // the sofa: a seat with its back at +Z, seating three
    let sofa = room
        .of_kind(Kind::Seat)
        .map(|(_, s)| s)
        .find(|s| s.contains(3.6, 3.95, 0.0))
        .expect("the sofa's cushions are a seat");
    let back = Vec2::from(sofa.backrest.expect("the sofa has a backrest"));
    assert!(back.dot(Vec2::Y) > 0.9, "backrest {back}");
    // 1.7 m of cushions: a seat for three, too short to lie on
    assert!(!sofa.lie_able);
    let slots = sofa.seat_slots();
    assert_eq!(slots.len(), 3, "{slots:?}");
    for (p, facing) in &slots {
        assert!(Vec2::from(facing.unwrap()).dot(Vec2::NEG_Y) > 0.9);
        assert!(p[1] > sofa.centre[1], "set back towards the backrest");
    }
    // the sofa's arms are no seats
    let arm = room.under(Vec3::new(3.6 + 1.0, 1.0, 4.0), 1.0);
    assert!(arm.is_none_or(|s| s.kind != Kind::Seat), "{arm:?}");
}

#[test]
fn pose_categories_follow_the_joints_and_agree_with_the_library() {
    let lib = PoseLibrary::bundled().unwrap();
    for pose in lib.poses() {
        let posed = body().pose(&pose.to_params()).unwrap();
        let want = Category::of_family(&pose.family).expect("every family has a category");
        assert_eq!(Category::of(&posed), want, "{}", pose.name);
    }
}

#[test]
fn the_judge_tells_a_seat_from_an_armrest_and_the_pillows_from_the_foot_end() {
    let room = Affordances::find(&world());
    let sitter = place("sit_upright", 0, Support::Suited);
    assert!(sitter.verdict.plausible, "{:?}", sitter.verdict);
    assert_eq!(sitter.category, Category::Sit);
    // the same sitter lifted onto the sofa's arm: implausible
    let lift = |j: &Joints, by: Vec3| {
        let mut j = *j;
        for p in [
            &mut j.pelvis,
            &mut j.head,
            &mut j.left_hand,
            &mut j.right_hand,
            &mut j.left_foot,
            &mut j.right_foot,
        ] {
            *p = (Vec3::from(*p) + by).into();
        }
        j
    };
    let pelvis = Vec3::from(sitter.joints.pelvis);
    let arm_top = Vec3::new(3.6 + 1.0, 0.75, 4.0);
    let perched = lift(&sitter.joints, arm_top - pelvis);
    let v = judge(&room, Category::Sit, &perched, &sitter.vertices);
    assert!(!v.plausible, "{v:?}");

    let lier = place("lie_back", 0, Support::Suited);
    assert!(lier.verdict.plausible, "{:?}", lier.verdict);
    assert!(lier.verdict.support.starts_with("bed"), "{:?}", lier.verdict);
    // turned end for end about the pelvis: the head at the foot end
    let p = Vec3::from(lier.joints.pelvis);
    let turn = |q: [f32; 3]| {
        (Quat::from_rotation_y(std::f32::consts::PI) * (Vec3::from(q) - p) + p).into()
    };
    let mut reversed = lier.joints;
    reversed.head = turn(lier.joints.head);
    let v = judge(&room, Category::Lie, &reversed, &lier.vertices);
    assert!(!v.plausible && v.reason.contains("foot end"), "{v:?}");
}

#[test]
fn placement_uses_the_surfaces_that_suit_the_pose() {
    for (pose, support) in [
        ("sit_reclined", "seat"),
        ("lie_side", "bed"),
        ("stand_arms_down", "floor"),
        ("sit_floor", "floor"),
    ] {
        for seed in 0..2 {
            let p = place(pose, seed, Support::Suited);
            assert!(p.verdict.plausible, "{pose} seed {seed}: {:?}", p.verdict);
            assert!(p.verdict.support.starts_with(support), "{pose}: {:?}", p.verdict);
        }
    }
    // asked for the floor, a lier lies on it, and that is what was asked
    let p = place("lie_back", 0, Support::Floor);
    assert!(p.verdict.support.starts_with("floor"), "{:?}", p.verdict);
    assert!(p.verdict.plausible, "{:?}", p.verdict);
}

#[test]
fn a_room_without_seats_still_places_a_sitter_and_says_so() {
    // the demo room's floor alone: nothing to sit on
    let r = room();
    let floor = posa::scene::labels::class_id("floor").unwrap();
    let keep: Vec<usize> =
        (0..r.scene.triangles.len()).filter(|&t| r.scene.triangle_label(t) == floor).collect();
    let mut scene = r.scene.clone();
    scene.triangles = keep.iter().map(|&t| r.scene.triangles[t]).collect();
    scene.triangle_part = keep.iter().map(|&t| r.scene.triangle_part[t]).collect();
    let bvh = posa::bvh::TriangleBvh::build(&scene.vertices, &scene.triangles);
    let sdf =
        posa::sdf::Sdf::build(&scene, &bvh, posa::sdf::SdfSettings::default(), &|_| true).unwrap();
    let w = World { scene: &scene, bvh: &bvh, sdf: &sdf };
    let s = PopulateSettings::default();
    let placer = Placer { world: w, body: body(), model: model(), settings: &s };
    match place_one(&placer, &request("sit_upright"), &[], 0, &|_| true).unwrap() {
        Outcome::Placed(p) => {
            assert!(!p.verdict.plausible, "{:?}", p.verdict);
            assert!(p.verdict.reason.contains("floor"), "{:?}", p.verdict);
        }
        Outcome::Unplaced { reason, .. } => assert!(!reason.to_string().is_empty()),
    }
}

#[test]
fn exported_bodies_carry_their_main_joints_in_world_metres() {
    let p = place("stand_arms_down", 1, Support::Suited);
    let extras = body_extras(body(), &p.name, &p.params, Some(&p.terms), Some(&p.check));
    let j = &extras["joints"];
    let pelvis: Vec<f32> =
        j["pelvis"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect();
    assert!((Vec3::from_slice(&pelvis) - Vec3::from(p.joints.pelvis)).length() < 1e-4);
    // standing on the floor: the feet near it, the head well above
    let foot = j["left_foot"][1].as_f64().unwrap();
    let head = j["head"][1].as_f64().unwrap();
    assert!(foot < 0.2 && head > 1.4, "foot {foot}, head {head}");
    assert_eq!(extras["category"], "stand");
}
