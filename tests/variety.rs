//! Variety for populations: adult heights, mirrored and nearby poses, seeded and repeatable.

use glam::Vec3;
use posa::body::{Body, DefaultBody, smplx_joint_index};
use posa::pose::PoseLibrary;
use posa::pose::variety::{
    MAX_HEIGHT, MIN_HEIGHT, PALETTE, Variety, adult_shape, look, mirrored, standing_height, vary,
};
use rand::SeedableRng;
use rand::rngs::StdRng;

#[test]
fn shapes_stand_adult_heights_with_adult_spread() {
    let body = DefaultBody::bundled().unwrap();
    let mut rng = StdRng::seed_from_u64(5);
    let heights: Vec<f32> = (0..120)
        .map(|_| {
            let (betas, h) = adult_shape(&body, &mut rng).unwrap();
            // the height it reports is the height it stands
            assert!((standing_height(&body, &betas).unwrap() - h).abs() < 1e-4);
            h
        })
        .collect();
    assert!(heights.iter().all(|h| (MIN_HEIGHT - 0.01..=MAX_HEIGHT + 0.01).contains(h)));
    let mean = heights.iter().sum::<f32>() / heights.len() as f32;
    let sd =
        (heights.iter().map(|h| (h - mean).powi(2)).sum::<f32>() / heights.len() as f32).sqrt();
    // an even mix of men (1.755) and women (1.625): mean 1.69, spread about 0.09
    assert!((1.66..1.72).contains(&mean), "mean {mean}");
    assert!((0.06..0.12).contains(&sd), "spread {sd}");
    assert!(heights.iter().any(|h| *h < 1.6) && heights.iter().any(|h| *h > 1.8));
}

#[test]
fn a_mirrored_pose_swaps_the_sides_and_twice_is_the_pose() {
    let body = DefaultBody::bundled().unwrap();
    let wave = PoseLibrary::bundled().unwrap().get("stand_wave").unwrap().to_params();
    let m = mirrored(&wave);
    let back = mirrored(&m);
    for (a, b) in back.body_pose.iter().zip(&wave.body_pose) {
        assert!((*a - *b).length() < 1e-6);
    }
    let j = |p: &posa::body::BodyParams, n: &str| {
        body.pose(p).unwrap().body_joints[smplx_joint_index(n).unwrap()]
    };
    let flip = |v: Vec3| Vec3::new(-v.x, v.y, v.z);
    let pelvis = j(&wave, "pelvis");
    for (a, b) in [("right_wrist", "left_wrist"), ("left_ankle", "right_ankle"), ("head", "head")] {
        let mirrored_at = j(&m, b) - j(&m, "pelvis");
        let was = flip(j(&wave, a) - pelvis);
        assert!((mirrored_at - was).length() < 0.01, "{a}: {was} against {b} {mirrored_at}");
    }
}

#[test]
fn variety_is_seeded_per_person_and_changes_only_what_it_is_asked_to() {
    let body = DefaultBody::bundled().unwrap();
    let sit = PoseLibrary::bundled().unwrap().get("sit_upright").unwrap().to_params();
    let all = Variety { shape: true, pose: true, look: true };
    let a = vary(&body, &sit, all, 3, 7).unwrap();
    assert_eq!(a, vary(&body, &sit, all, 3, 7).unwrap());
    assert_ne!(a.betas, vary(&body, &sit, all, 3, 8).unwrap().betas);
    assert_ne!(a.betas, vary(&body, &sit, all, 4, 7).unwrap().betas);
    let shape_only =
        vary(&body, &sit, Variety { shape: true, ..Default::default() }, 3, 7).unwrap();
    assert_eq!(shape_only.body_pose, sit.body_pose);
    assert!(!shape_only.betas.is_empty());
    let pose_only = vary(&body, &sit, Variety { pose: true, ..Default::default() }, 3, 7).unwrap();
    assert_eq!(pose_only.betas, sit.betas);
    // within the neighbourhood: no joint turns by more than about 15 degrees beyond a mirror
    let near = |p: &posa::body::BodyParams| {
        p.body_pose.iter().zip(&sit.body_pose).all(|(x, y)| (*x - *y).length() < 0.26)
    };
    let mirror = mirrored(&sit);
    let mirror_near =
        pose_only.body_pose.iter().zip(&mirror.body_pose).all(|(x, y)| (*x - *y).length() < 0.26);
    assert!(near(&pose_only) || mirror_near);
    assert_eq!(vary(&body, &sit, Variety::default(), 3, 7).unwrap(), sit);
    assert_eq!(look(0), PALETTE[0]);
    assert_eq!(look(PALETTE.len() + 2), PALETTE[2]);
}
