//! Placed bodies as obstacles (`posa::place::obstacle`): how well the capsules cover the default
//! body (measured against its closed mesh), distances away from it, the gradient, overlaps of
//! two bodies, and bad input.
//!
//! The coverage figures (printed with `--nocapture`) on the default body, default settings
//! (radius quantile 0.9, two pieces per bone): 93% of the vertices inside or on the capsules,
//! 96% of the points 1 cm under the skin inside, none more than 5.3 cm outside; of the points
//! 2 cm outside the skin 40% fall inside the capsules, of those 5 cm outside 4-7%.

use glam::Vec3;
use posa::body::{Body, BodyParams, DefaultBody, PosedBody};
use posa::place::obstacle::{
    BodyObstacle, Capsule, CapsuleFit, FitSettings, MeshVolume, ObstacleError, penetrating_vertices,
};
use posa::pose::PoseLibrary;
use std::collections::HashMap;

fn body() -> DefaultBody {
    DefaultBody::bundled().expect("the bundled body loads")
}

fn pose(name: &str) -> BodyParams {
    PoseLibrary::bundled().unwrap().get(name).unwrap().to_params()
}

/// Area-weighted vertex normals (outwards on the default body).
fn normals(v: &[Vec3], faces: &[[u32; 3]]) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; v.len()];
    for t in faces {
        let [a, b, c] = t.map(|i| v[i as usize]);
        let w = (b - a).cross(c - a);
        for i in t {
            n[*i as usize] += w;
        }
    }
    // every vertex of the default body has triangles of non-zero area
    n.iter().map(|x| x.try_normalize().unwrap_or(Vec3::Y)).collect()
}

fn shifted(posed: &PosedBody, by: Vec3) -> PosedBody {
    let mut p = posed.clone();
    for v in p.vertices.iter_mut().chain(&mut p.joints).chain(&mut p.body_joints) {
        *v += by;
    }
    p
}

/// Points `delta` off the skin along the normal (outwards for a positive `delta`), kept where
/// the mesh agrees they are `delta` away on that side (not across a crease into another limb).
fn offset_points(
    posed: &PosedBody,
    normals: &[Vec3],
    mesh: &MeshVolume,
    delta: f32,
) -> Vec<(Vec3, f32)> {
    posed
        .vertices
        .iter()
        .zip(normals)
        .filter_map(|(v, n)| {
            let p = *v + *n * delta;
            let inside = mesh.contains(p);
            let d = mesh.surface_distance(p, 2.0 * delta.abs()).unwrap_or(2.0 * delta.abs());
            (inside == (delta < 0.0) && d >= 0.8 * delta.abs()).then_some((p, d))
        })
        .collect()
}

#[test]
fn the_default_body_mesh_is_closed() {
    // MeshVolume's parity test is exact only on a closed mesh
    let b = body();
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    for t in b.faces() {
        for k in 0..3 {
            let (x, y) = (t[k], t[(k + 1) % 3]);
            *edges.entry((x.min(y), x.max(y))).or_default() += 1;
        }
    }
    assert!(edges.values().all(|&c| c == 2), "every edge has two triangles");
}

#[test]
fn capsules_cover_the_body_without_much_air() {
    let b = body();
    for name in ["sit_upright", "stand_arms_down", "lie_side", "stand_arms_crossed"] {
        let posed = b.pose(&pose(name)).unwrap();
        let o = BodyObstacle::from_posed(&b, &[], &posed).unwrap();
        let n = normals(&posed.vertices, b.faces());
        let mesh = MeshVolume::new(&posed.vertices, b.faces());
        let d: Vec<f32> = posed.vertices.iter().map(|v| o.signed_distance(*v).0).collect();
        let on = d.iter().filter(|&&x| x <= 0.0).count() as f32 / d.len() as f32;
        let worst = d.iter().copied().fold(f32::MIN, f32::max);
        let share_inside = |pts: &[(Vec3, f32)]| {
            pts.iter().filter(|(p, _)| o.signed_distance(*p).0 <= 0.0).count() as f32
                / pts.len() as f32
        };
        let in1 = share_inside(&offset_points(&posed, &n, &mesh, -0.01));
        let out2 = share_inside(&offset_points(&posed, &n, &mesh, 0.02));
        let out5 = share_inside(&offset_points(&posed, &n, &mesh, 0.05));
        println!(
            "{name}: {} capsules; vertices inside or on {on:.3}, at most {worst:.3} m outside; \
             1 cm inside: {in1:.3} inside; 2 cm outside: {out2:.3} inside; 5 cm outside: \
             {out5:.3} inside",
            o.capsules().len()
        );
        assert_eq!(o.capsules().len(), 47, "21 bones in two pieces and 5 leaf extensions");
        assert!(on > 0.9, "{name}: {on}");
        assert!(in1 > 0.94, "{name}: {in1}");
        assert!(worst < 0.06, "{name}: {worst}");
        assert!(out5 < 0.1, "{name}: {out5}");
        assert!(out2 < 0.5, "{name}: {out2}");
    }
}

#[test]
fn a_looser_quantile_covers_more_and_is_fatter() {
    let b = body();
    let posed = b.pose(&pose("sit_upright")).unwrap();
    let cover = |q: f32| {
        let s = FitSettings { radius_quantile: q, ..FitSettings::default() };
        let o = CapsuleFit::new(&b, &[], &s).unwrap().obstacle(&posed).unwrap();
        let volume: f32 = o.capsules().iter().map(|c| c.radius).sum();
        let on = posed.vertices.iter().filter(|v| o.signed_distance(**v).0 <= 0.0).count();
        (on, volume)
    };
    let (on_lo, vol_lo) = cover(0.8);
    let (on_hi, vol_hi) = cover(0.95);
    assert!(on_hi > on_lo && vol_hi > vol_lo, "{on_lo} {on_hi} {vol_lo} {vol_hi}");
}

#[test]
fn points_ten_centimetres_away_are_outside_at_about_that_distance() {
    let b = body();
    let posed = b.pose(&pose("sit_upright")).unwrap();
    let o = BodyObstacle::from_posed(&b, &[], &posed).unwrap();
    let n = normals(&posed.vertices, b.faces());
    let mesh = MeshVolume::new(&posed.vertices, b.faces());
    let pts = offset_points(&posed, &n, &mesh, 0.10);
    assert!(pts.len() > 5000, "{}", pts.len());
    let mut err: Vec<f32> = pts.iter().map(|(p, d)| (o.signed_distance(*p).0 - d).abs()).collect();
    let nearest = pts.iter().map(|(p, _)| o.signed_distance(*p).0).fold(f32::MAX, f32::min);
    err.sort_by(f32::total_cmp);
    let (p50, p95) = (err[err.len() / 2], err[err.len() * 95 / 100]);
    println!(
        "10 cm out: |capsule - mesh distance| median {p50:.3} p95 {p95:.3}; nearest {nearest:.3}"
    );
    // the capsules sit a little outside the skin, so they read a little nearer
    assert!(nearest > 0.01, "every point 10 cm away is outside: {nearest}");
    assert!(p50 < 0.025 && p95 < 0.055, "{p50} {p95}");
}

#[test]
fn the_field_is_the_minimum_of_the_capsules_and_its_gradient_matches_differences() {
    let b = body();
    let posed = b.pose(&pose("sit_upright")).unwrap();
    let o = BodyObstacle::from_posed(&b, &[], &posed).unwrap();
    let h = 1e-3;
    let mut smooth = 0;
    let mut agree = 0;
    for (k, v) in posed.vertices.iter().enumerate().step_by(7) {
        // points around the skin, inside and out
        let p = *v + Vec3::new(0.03, -0.02, 0.04) * (((k % 5) as f32) - 2.0);
        let (d, g) = o.signed_distance(p);
        let brute = o.capsules().iter().map(|c| c.signed_distance(p)).fold(f32::MAX, f32::min);
        assert!((d - brute).abs() < 1e-5, "{d} {brute}");
        assert!((g.length() - 1.0).abs() < 1e-4, "unit gradient {g}");
        let fd = Vec3::new(
            o.signed_distance(p + Vec3::X * h).0 - o.signed_distance(p - Vec3::X * h).0,
            o.signed_distance(p + Vec3::Y * h).0 - o.signed_distance(p - Vec3::Y * h).0,
            o.signed_distance(p + Vec3::Z * h).0 - o.signed_distance(p - Vec3::Z * h).0,
        ) / (2.0 * h);
        // away from seams between capsules the differences are a unit vector
        if (fd.length() - 1.0).abs() < 0.01 {
            smooth += 1;
            if (fd - g).length() < 0.02 {
                agree += 1;
            }
        }
    }
    println!("gradient: {agree} of {smooth} smooth points agree");
    assert!(smooth > 1500, "{smooth}");
    assert!(agree as f32 > 0.99 * smooth as f32, "{agree} of {smooth}");
}

#[test]
fn the_capped_field_is_the_field_cut_at_the_cap() {
    let b = body();
    let posed = b.pose(&pose("stand_arms_down")).unwrap();
    let o = BodyObstacle::from_posed(&b, &[], &posed).unwrap();
    let (lo, hi) = o.aabb();
    for c in o.capsules() {
        for p in [c.a, c.b] {
            assert!(p.cmpge(lo).all() && p.cmple(hi).all());
        }
    }
    for cap in [0.2, 0.0, -0.02] {
        check_capped(&o, cap);
    }
    // far away: the box answers
    let far = hi + Vec3::splat(5.0);
    assert_eq!(o.signed_distance_capped(far, 0.2), (0.2, Vec3::ZERO));
    assert!(o.may_touch(lo, hi, 0.0));
    assert!(!o.may_touch(hi + Vec3::splat(0.5), hi + Vec3::splat(1.0), 0.1));
    assert!(o.may_touch(hi + Vec3::splat(0.5), hi + Vec3::splat(1.0), 0.6));
    // at cap 0, points inside are found (a penetration-only penalty uses this)
    let inside = posed.vertices.iter().filter(|v| o.signed_distance_capped(**v, 0.0).0 < 0.0);
    assert!(inside.count() > posed.vertices.len() / 2);
}

fn check_capped(o: &BodyObstacle, cap: f32) {
    let (lo, hi) = o.aabb();
    let mut below = 0;
    for k in 0..2000 {
        let t = k as f32 / 2000.0;
        let p = lo.lerp(hi, t) + Vec3::new(0.3 * (t * 400.0).sin(), 0.1, 0.3 * (t * 310.0).cos());
        let (d, g) = o.signed_distance(p);
        let (dc, gc) = o.signed_distance_capped(p, cap);
        assert!((dc - d.min(cap)).abs() < 1e-6, "{d} {dc}");
        if d < cap {
            assert_eq!(g, gc);
        } else {
            assert_eq!(gc, Vec3::ZERO);
        }
        assert!(o.box_distance(p) <= d.max(0.0) + 1e-5);
        below += (d < cap) as usize;
    }
    assert!(below > 50, "cap {cap}: {below} points below it");
}

#[test]
fn two_bodies_apart_do_not_overlap_and_shifted_by_ten_centimetres_do() {
    let b = body();
    let posed = b.pose(&pose("sit_upright")).unwrap();
    let o = BodyObstacle::from_posed(&b, &[], &posed).unwrap();
    let mesh = MeshVolume::new(&posed.vertices, b.faces());

    let apart = shifted(&posed, Vec3::new(1.5, 0.0, 0.0));
    assert_eq!(penetrating_vertices(&apart.vertices, &o, 0.0), 0);
    assert_eq!(mesh.penetrating_vertices(&apart.vertices, 0.0), 0);
    let o2 = BodyObstacle::from_posed(&b, &[], &apart).unwrap();
    assert_eq!(penetrating_vertices(&posed.vertices, &o2, 0.0), 0);

    let near = shifted(&posed, Vec3::new(0.1, 0.0, 0.0));
    let caps = penetrating_vertices(&near.vertices, &o, 0.01);
    let exact = mesh.penetrating_vertices(&near.vertices, 0.01);
    println!("shifted 10 cm: {caps} vertices 1 cm inside the capsules, {exact} inside the mesh");
    assert!(exact > 1000, "{exact}");
    assert!(caps > 1000, "{caps}");
}

#[test]
fn the_same_fit_serves_another_pose_and_the_rigless_fit_works() {
    let b = body();
    let fit = CapsuleFit::new(&b, &[], &FitSettings::default()).unwrap();
    for name in ["kneel", "lie_back", "reach_forward"] {
        let posed = b.pose(&pose(name)).unwrap();
        let o = fit.obstacle(&posed).unwrap();
        assert_eq!(o.capsules().len(), 47);
        let on = posed.vertices.iter().filter(|v| o.signed_distance(**v).0 <= 0.0).count();
        assert!(on as f32 > 0.85 * posed.vertices.len() as f32, "{name}: {on}");
    }
    let posed = b.pose(&pose("sit_upright")).unwrap();
    let alone = BodyObstacle::from_posed_alone(&posed, &FitSettings::default()).unwrap();
    let on = posed.vertices.iter().filter(|v| alone.signed_distance(**v).0 <= 0.0).count();
    assert!(on as f32 > 0.85 * posed.vertices.len() as f32, "{on}");
    let via_params = BodyObstacle::from_body(&b, &pose("sit_upright")).unwrap();
    let direct = BodyObstacle::from_posed(&b, &[], &posed).unwrap();
    assert_eq!(via_params.capsules(), direct.capsules());
}

#[test]
fn bad_input_is_an_error_or_nan_never_a_panic() {
    let b = body();
    let posed = b.pose(&pose("sit_upright")).unwrap();
    let o = BodyObstacle::from_posed(&b, &[], &posed).unwrap();
    for p in [Vec3::NAN, Vec3::new(0.0, f32::INFINITY, 0.0), Vec3::new(f32::NAN, 1.0, 0.0)] {
        let (d, g) = o.signed_distance(p);
        assert!(d.is_nan() && g == Vec3::ZERO);
        assert!(o.signed_distance_capped(p, 0.1).0.is_nan());
    }
    // huge but finite input stays finite
    let (d, g) = o.signed_distance(Vec3::splat(1e18));
    assert!(d.is_finite() && d > 0.0 && g.is_finite(), "{d} {g}");
    assert_eq!(penetrating_vertices(&[Vec3::NAN, Vec3::INFINITY], &o, 0.0), 0);
    let mesh = MeshVolume::new(&posed.vertices, b.faces());
    assert!(!mesh.contains(Vec3::NAN));
    assert_eq!(mesh.penetrating_vertices(&[Vec3::NAN], 0.0), 0);

    let fit = CapsuleFit::new(&b, &[], &FitSettings::default()).unwrap();
    let mut bad = posed.clone();
    bad.vertices[17] = Vec3::NAN;
    assert!(matches!(
        fit.obstacle(&bad),
        Err(ObstacleError::NonFinite { what: "vertex", index: 17 })
    ));
    let mut bad = posed.clone();
    bad.body_joints.truncate(5);
    assert!(matches!(fit.obstacle(&bad), Err(ObstacleError::Joints { found: 5 })));
    let mut bad = posed.clone();
    bad.vertices.truncate(100);
    assert!(matches!(fit.obstacle(&bad), Err(ObstacleError::Vertices { found: 100, .. })));
    assert!(matches!(
        BodyObstacle::from_posed_alone(&PosedBody::default(), &FitSettings::default()),
        Err(ObstacleError::Joints { found: 0 })
    ));
    let s = FitSettings { radius_quantile: 1.5, ..FitSettings::default() };
    assert!(matches!(CapsuleFit::new(&b, &[], &s), Err(ObstacleError::Settings(_))));
    let nan_shape = BodyParams { betas: vec![f32::NAN], ..BodyParams::default() };
    assert!(matches!(BodyObstacle::from_body(&b, &nan_shape), Err(ObstacleError::Body(_))));

    // hand-made capsules: bad ones are dropped, no capsules means +inf
    let empty = BodyObstacle::from_capsules(Vec::new());
    assert_eq!(empty.signed_distance(Vec3::ZERO), (f32::INFINITY, Vec3::ZERO));
    assert_eq!(penetrating_vertices(&[Vec3::ZERO], &empty, 0.0), 0);
    let good = Capsule {
        a: Vec3::ZERO,
        b: Vec3::Y,
        lateral: Vec3::Y, // parallel to the axis: cannot widen, becomes a plain capsule
        half_width: 0.3,
        radius: 0.1,
        joint: 3,
        extension: false,
    };
    let broken = Capsule { radius: f32::NAN, ..good };
    let o = BodyObstacle::from_capsules(vec![good, broken]);
    assert_eq!(o.capsules().len(), 1);
    assert_eq!(o.capsules()[0].half_width, 0.0);
    let (d, g) = o.signed_distance(Vec3::new(0.5, 0.5, 0.0));
    assert!((d - 0.4).abs() < 1e-6 && (g - Vec3::X).length() < 1e-6, "{d} {g}");
    // on the axis: a unit direction across it
    let (d, g) = o.signed_distance(Vec3::new(0.0, 0.5, 0.0));
    assert!((d + 0.1).abs() < 1e-6 && (g.length() - 1.0).abs() < 1e-6 && g.y.abs() < 1e-6);
}

#[test]
fn a_wide_core_is_a_rounded_slab() {
    let slab = Capsule {
        a: Vec3::ZERO,
        b: Vec3::new(0.0, 0.4, 0.0),
        lateral: Vec3::new(1.0, 0.2, 0.0), // made perpendicular to the axis: +X
        half_width: 0.15,
        radius: 0.1,
        joint: 6,
        extension: false,
    };
    let o = BodyObstacle::from_capsules(vec![slab]);
    let c = o.capsules()[0];
    assert!((c.lateral - Vec3::X).length() < 1e-6);
    // in front of the middle, and beside the edge
    let (d, g) = o.signed_distance(Vec3::new(0.1, 0.2, 0.3));
    assert!((d - 0.2).abs() < 1e-6 && (g - Vec3::Z).length() < 1e-6, "{d} {g}");
    let (d, g) = o.signed_distance(Vec3::new(0.45, 0.2, 0.0));
    assert!((d - 0.2).abs() < 1e-6 && (g - Vec3::X).length() < 1e-6, "{d} {g}");
    // on the core: the core's normal
    let (d, g) = o.signed_distance(Vec3::new(0.05, 0.2, 0.0));
    assert!((d + 0.1).abs() < 1e-6 && g.z.abs() > 0.999, "{d} {g}");
    let (lo, hi) = o.aabb();
    assert!((lo - Vec3::new(-0.25, -0.1, -0.1)).length() < 1e-6, "{lo}");
    assert!((hi - Vec3::new(0.25, 0.5, 0.1)).length() < 1e-6, "{hi}");
}

#[test]
fn an_occupant_from_a_kept_fit_is_the_occupant_made_from_scratch() {
    use posa::place::populate::Occupant;
    let body = body();
    let mut params = pose("sit_upright");
    params.betas = vec![0.8, -0.5];
    params.transl = Vec3::new(0.3, 0.1, -0.2);
    let fresh = Occupant::new(&body, &params).unwrap();
    let fit = Occupant::fit(&body, &params.betas).unwrap();
    let kept = Occupant::with_fit(&body, &params, &fit).unwrap();
    assert_eq!(fresh.obstacle.capsules(), kept.obstacle.capsules());
    assert_eq!(*fresh.vertices, *kept.vertices);
    // the same fit serves another pose and place of that shape
    let mut moved = pose("stand_arms_down");
    moved.betas = params.betas.clone();
    moved.transl = Vec3::new(-1.0, 0.0, 0.5);
    let a = Occupant::new(&body, &moved).unwrap();
    let b = Occupant::with_fit(&body, &moved, &fit).unwrap();
    assert_eq!(a.obstacle.capsules(), b.obstacle.capsules());
    assert_ne!(a.obstacle.capsules(), kept.obstacle.capsules());
    // and the closed meshes agree: a standing body in the sitting one's place overlaps both
    // the same
    let mut there = moved.clone();
    there.transl = params.transl;
    let standing = Occupant::new(&body, &there).unwrap();
    let n = fresh.volume().penetrating_vertices(&standing.vertices, 0.0);
    assert!(n > 100, "{n}");
    assert_eq!(kept.penetrating_vertices(&standing.vertices, 0.0), n);
    // a body across the room: none, whichever way it is asked
    assert_eq!(kept.penetrating_vertices(&a.vertices, 0.0), 0);
    assert_eq!(kept.volume().penetrating_vertices(&a.vertices, 0.0), 0);
}
