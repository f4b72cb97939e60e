//! Feature maps on the demo room: the SDF and the exact (BVH) maps agree within a voxel, and a
//! body placed sitting on the sofa touches the sofa and the floor and nothing else.

use glam::Vec3;
use posa::body::DefaultBody;
use posa::bvh::TriangleBvh;
use posa::features::{CONTACT_DISTANCE, exact, from_sdf};
use posa::pose::PoseLibrary;
use posa::scene::labels::{CLASSES, VOID};
use posa::scene::{ImportOptions, Scene};
use posa::sdf::{Sdf, SdfSettings};
use std::path::Path;

/// The demo room with its BVH and its field at the default settings.
fn demo_room() -> (Scene, TriangleBvh, Sdf) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/demo_room.glb");
    let scene = Scene::import(&p, &ImportOptions::default()).unwrap();
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let sdf = Sdf::build(&scene, &bvh, SdfSettings::default(), &|_| true).unwrap();
    (scene, bvh, sdf)
}

#[test]
fn sitting_on_the_sofa_touches_sofa_and_floor() {
    let (scene, bvh, sdf) = demo_room();
    let body = DefaultBody::bundled().unwrap();
    let params = PoseLibrary::bundled().unwrap().get("sit_upright").unwrap().to_params();
    let (_, posed) = posa::body::place_on_ground(
        &body,
        &params,
        Vec3::new(3.15, 0.0, 3.82),
        std::f32::consts::PI,
    )
    .unwrap();

    let fast = from_sdf(&posed.vertices, &sdf);
    let sure = exact(&posed.vertices, &scene, &bvh, &sdf);
    let mut far = 0;
    for i in 0..posed.vertices.len() {
        let (a, b) = (fast.distance[i], sure.distance[i]);
        if (a - b).abs() > sdf.voxel {
            // trilinear interpolation bends only near creases of the distance function
            far += 1;
        }
        if !sure.contact[i] {
            assert_eq!(sure.class[i], VOID, "class 0 where not in contact");
        }
        assert_eq!(sure.contact[i], sure.distance[i] < CONTACT_DISTANCE);
    }
    assert!(far * 100 < posed.vertices.len(), "{far} vertices differ by more than a voxel");

    let touched: std::collections::BTreeSet<&str> =
        sure.class.iter().filter(|c| **c != VOID).map(|c| CLASSES[*c as usize]).collect();
    assert_eq!(touched, ["floor", "sofa"].into_iter().collect(), "{touched:?}");
    // the soles are on the floor, the buttocks on the seat
    let j = |n: &str| posed.body_joints[posa::body::smplx_joint_index(n).unwrap()];
    let near = |p: Vec3, class: &str| {
        posed.vertices.iter().enumerate().any(|(i, v)| {
            (*v - p).length() < 0.15 && sure.contact[i] && CLASSES[sure.class[i] as usize] == class
        })
    };
    assert!(near(j("left_foot"), "floor") && near(j("right_foot"), "floor"));
    assert!(near(j("pelvis") - Vec3::Y * 0.1, "sofa"));
}

#[test]
fn the_exact_map_is_the_nearest_triangle_of_an_unbounded_search_everywhere() {
    // `exact` starts each search at a radius from the field; what it finds must be what a
    // search without one finds, for points on and in furniture, in the air, under the floor
    // and outside the room
    let (scene, bvh, sdf) = demo_room();
    let (lo, hi) = scene.bounds();
    let mut state = 12345u64;
    let mut unit = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let pad = Vec3::splat(1.5);
    let points: Vec<Vec3> = (0..4000)
        .map(|_| {
            let t = Vec3::new(unit(), unit(), unit());
            (lo - pad) + t * (hi - lo + 2.0 * pad)
        })
        .collect();
    let map = exact(&points, &scene, &bvh, &sdf);
    for (i, p) in points.iter().enumerate() {
        let n = bvh.nearest(*p, f32::INFINITY).unwrap();
        assert_eq!(map.distance[i].abs(), n.distance, "point {p}");
        assert_eq!(map.distance[i] < 0.0, sdf.value(*p) < 0.0);
        let class = scene.triangle_label(n.triangle as usize);
        assert_eq!(map.class[i], if map.contact[i] { class } else { VOID }, "point {p}");
    }
}
