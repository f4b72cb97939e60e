//! Filling seats and beds by class or part name: targets parse, places follow the furniture,
//! every placed person uses the place it was given, and a target the room lacks is an error
//! naming what it has.

use glam::Vec2;
use posa::body::Body;
use posa::place::fill::{PLACE_RADIUS, Target, fill, places};
use posa::place::*;
use posa::pose::PoseLibrary;
use posa::scene::labels::CLASSES;

mod common;
use common::room::{body, model, room};

fn world() -> World<'static> {
    let r = room();
    World { scene: &r.scene, bvh: &r.bvh, sdf: &r.sdf }
}

#[test]
fn targets_parse_and_bad_ones_are_refused() {
    assert_eq!(
        Target::parse("Sofa:3").unwrap(),
        Target { name: "sofa".into(), count: Some(3), part: None }
    );
    assert_eq!(Target::parse("bed").unwrap().count, Some(1));
    assert_eq!(Target::parse("chair:all").unwrap().count, None);
    for bad in ["sofa:0", "sofa:x", ":3", "sofa:-1", "sofa:100000"] {
        let e = Target::parse(bad).unwrap_err().to_string();
        assert!(e.contains(bad), "{e}");
    }
}

#[test]
fn places_follow_the_furniture_and_a_missing_class_names_what_is_there() {
    let w = world();
    let room = Affordances::find(&w);
    let chairs = places(&room, w.scene, &Target::parse("chair:all").unwrap()).unwrap();
    // the demo room's four dining chairs and its armchair, one place each
    assert!(chairs.len() >= 5, "{chairs:?}");
    assert!(chairs.iter().all(|p| p.category == Category::Sit));
    let two = places(&room, w.scene, &Target::parse("chair:2").unwrap()).unwrap();
    assert_eq!(two.len(), 2);
    assert_ne!(two[0].surface, two[1].surface, "two chairs, not two places on one");
    let bed = places(&room, w.scene, &Target::parse("bed:all").unwrap()).unwrap();
    assert!(!bed.is_empty() && bed.iter().all(|p| p.category == Category::Lie));
    let e = places(&room, w.scene, &Target::parse("bathtub").unwrap()).unwrap_err().to_string();
    assert!(e.contains("bathtub") && e.contains("sofa") && e.contains("chair"), "{e}");
}

#[test]
fn every_person_filled_in_uses_the_place_it_was_given() {
    let w = world();
    let settings = PopulateSettings::default();
    let placer = Placer { world: w, body: body(), model: model(), settings: &settings };
    let lib = PoseLibrary::bundled().unwrap();
    let poses: Vec<Request> = ["sit_upright", "lie_back"]
        .iter()
        .map(|n| Request { name: n.to_string(), params: lib.get(n).unwrap().to_params() })
        .collect();
    let categories: Vec<Category> =
        poses.iter().map(|r| Category::of(&body().pose(&r.params).unwrap())).collect();
    let targets = [Target::parse("bed:1").unwrap(), Target::parse("chair:3").unwrap()];
    let filled = fill(&placer, &targets, &poses, &categories, &|_, _, _| true).unwrap();
    assert_eq!(filled.len(), 4);
    let mut placed = 0;
    for (place, outcome) in &filled {
        let Outcome::Placed(p) = outcome else { continue };
        placed += 1;
        assert_eq!(p.category, place.category, "{}", p.name);
        assert!(p.verdict.plausible, "{}: {}", p.name, p.verdict.reason);
        let pelvis = Vec2::new(p.joints.pelvis[0], p.joints.pelvis[2]);
        assert!(
            (pelvis - Vec2::from(place.at)).length() < PLACE_RADIUS + 0.35,
            "{} at {pelvis}, its place {:?}",
            p.name,
            place.at
        );
    }
    assert!(placed >= 3, "{placed} of 4 placed");
    // a seat with only lying poses to give is an error, not a wrong pose
    let e = fill(&placer, &targets[1..], &poses[1..], &categories[1..], &|_, _, _| true)
        .unwrap_err()
        .to_string();
    assert!(e.contains("sit"), "{e}");
}

#[test]
fn a_part_target_takes_that_parts_places_only() {
    let w = world();
    let room = Affordances::find(&w);
    let index = |name: &str| w.scene.parts.iter().position(|p| p.name == name).unwrap() as u32;
    let seat = index("sofa_seat_1");
    let on_seat = places(&room, w.scene, &Target::part(seat, "sofa_seat_1")).unwrap();
    assert!(!on_seat.is_empty());
    assert!(on_seat.iter().all(|p| room.surfaces[p.surface].part == seat), "{on_seat:?}");
    // one chair of the room's chairs: its place alone
    let chairs = places(&room, w.scene, &Target::parse("chair:all").unwrap()).unwrap();
    let one = room.surfaces[chairs[0].surface].part;
    let on_one = places(&room, w.scene, &Target::part(one, "a chair")).unwrap();
    assert!(on_one.len() < chairs.len(), "{} chairs, {} on one", chairs.len(), on_one.len());
    assert!(on_one.iter().all(|p| room.surfaces[p.surface].part == one));
    let wall = w.scene.parts.iter().position(|p| CLASSES[p.label as usize] == "wall").unwrap();
    let e = places(&room, w.scene, &Target::part(wall as u32, "the wall")).unwrap_err().to_string();
    assert!(e.contains("the wall") && e.contains("no seat or bed top"), "{e}");
}
