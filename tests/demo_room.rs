//! The bundled demo room: it is what the generator makes, every part labels itself, and its
//! seats and beds are where a body would rest on them.

use glam::Vec3;
use posa::bvh::TriangleBvh;
use posa::scene::labels::{CLASSES, UNLABELED};
use posa::scene::{ImportOptions, Scene};
use std::path::Path;

fn room() -> Scene {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/demo_room.glb");
    Scene::import(&p, &ImportOptions::default()).expect("the demo room imports")
}

#[test]
fn the_asset_is_what_the_generator_makes() {
    let scene = room();
    let parts = posa::demo_room::demo_room();
    let names: Vec<&str> = parts.iter().map(|p| p.name.as_str()).collect();
    let imported: Vec<&str> = scene.parts.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, imported, "rebuild with `posa demo-room`");
    let tris: usize = parts.iter().map(|p| p.triangles.len()).sum();
    assert_eq!(scene.triangles.len(), tris, "no degenerate triangles, nothing lost");
}

#[test]
fn every_part_labels_itself() {
    let scene = room();
    assert!(scene.parts.iter().all(|p| p.label != UNLABELED), "{:?}", scene.warnings);
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    for class in ["floor", "wall", "bed", "sofa", "chair", "table", "stool", "cabinet", "cushion"] {
        assert!(scene.parts.iter().any(|p| CLASSES[p.label as usize] == class), "no {class}");
    }
    // what the model's semantic filter checks maps against: the classes above and no other
    let present = scene.classes_present();
    assert_eq!(present.len(), CLASSES.len());
    let named: Vec<&str> = (0..CLASSES.len()).filter(|&c| present[c]).map(|c| CLASSES[c]).collect();
    for class in ["floor", "wall", "bed", "sofa", "chair", "table", "stool", "cabinet", "cushion"] {
        assert!(named.contains(&class), "{class} missing from {named:?}");
    }
    assert!(!named.contains(&"toilet") && !named.contains(&"void"), "{named:?}");
    let (lo, hi) = scene.bounds();
    assert!((hi - lo - Vec3::new(6.0, 2.6, 4.5)).length() < 1e-4);
}

#[test]
fn surfaces_are_where_bodies_rest() {
    let scene = room();
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let down = |x: f32, z: f32| {
        let h = bvh.ray_cast(Vec3::new(x, 2.0, z), -Vec3::Y, 10.0).expect("hits something");
        (h.point.y, CLASSES[scene.triangle_label(h.triangle as usize) as usize])
    };
    let (y, c) = down(1.2, 1.3);
    assert_eq!(c, "bed");
    assert!((0.55..0.65).contains(&y), "mattress top at {y}");
    let (y, c) = down(3.2, 3.9);
    assert_eq!(c, "sofa");
    assert!((0.4..0.52).contains(&y), "sofa seat at {y}");
    let (y, c) = down(4.3, 1.5);
    assert_eq!(c, "table");
    assert!((0.74..0.78).contains(&y), "table top at {y}");
    let (y, c) = down(2.5, 2.9);
    assert_eq!(c, "stool");
    assert!((0.45..0.5).contains(&y), "stool top at {y}");
    let (y, c) = down(0.3, 3.8);
    assert_eq!(c, "floor");
    assert!(y.abs() < 1e-5);
    // the walls close the room: a horizontal ray from the middle hits a wall
    let h = bvh.ray_cast(Vec3::new(3.0, 1.5, 2.2), Vec3::X, 10.0).unwrap();
    assert_eq!(CLASSES[scene.triangle_label(h.triangle as usize) as usize], "wall");
}

#[test]
fn the_demo_room_field_has_an_exact_floor_and_solid_furniture() {
    use posa::sdf::{Sdf, SdfSettings};
    let scene = room();
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let sdf = Sdf::build(&scene, &bvh, SdfSettings::default(), &|_| true).unwrap();
    // the floor is open (nothing below it) but it is the ground: exact above, solid below
    let above = sdf.value(Vec3::new(3.0, 0.01, 2.4));
    assert!((above - 0.01).abs() < 2e-3, "1 cm above the floor reads {above}");
    assert!(sdf.value(Vec3::new(3.0, -0.01, 2.4)) < 0.0);
    // inside the mattress, the sofa seat and the cabinet
    assert!(sdf.value(Vec3::new(1.2, 0.5, 1.2)) < -0.05);
    assert!(sdf.value(Vec3::new(3.2, 0.22, 3.9)) < -0.08, "inside the sofa base");
    assert!(sdf.value(Vec3::new(5.72, 0.45, 0.9)) < -0.1);
    // the air of the room
    assert!(sdf.value(Vec3::new(3.0, 1.5, 2.4)) > 0.5);
    // and 1 cm above the mattress top (y = 0.6) is free, close to 0.01
    let v = sdf.value(Vec3::new(1.2, 0.61, 1.2));
    assert!((0.0..0.02).contains(&v), "{v}");
}
