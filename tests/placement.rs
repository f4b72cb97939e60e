//! Placement on the demo room: the energy and its Jacobian, the optimisers, the search, the
//! population with bodies as obstacles, and bad input.

use glam::{Quat, Vec3};
use posa::body::Body;
use posa::bvh::TriangleBvh;
use posa::place::obstacle::MeshVolume;
use posa::place::*;
use posa::pose::PoseLibrary;
use posa::scene::{ImportOptions, Scene};
use posa::sdf::{Sdf, SdfSettings};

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

fn placed(o: Outcome) -> Box<Placed> {
    match o {
        Outcome::Placed(p) => p,
        Outcome::Unplaced { name, reason } => panic!("{name} not placed: {reason}"),
    }
}

/// A pose placed alone in the demo room with the default settings.
fn place_alone(pose: &str, seed: u64) -> Box<Placed> {
    let s = PopulateSettings::default();
    placed(
        place_one(
            &Placer { world: world(), body: body(), model: model(), settings: &s },
            &request(pose),
            &[],
            seed,
            &|_| true,
        )
        .unwrap(),
    )
}

/// `place_alone` on the demo room's sofa (the search's region around its seat): the sitter
/// the refinement tests start near.
fn sitter_on_sofa(seed: u64) -> Box<Placed> {
    let mut s = PopulateSettings::default();
    s.search.region = Some([3.6, 3.93, 0.9]);
    placed(
        place_one(
            &Placer { world: world(), body: body(), model: model(), settings: &s },
            &request("sit_upright"),
            &[],
            seed,
            &|_| true,
        )
        .unwrap(),
    )
}

/// The model-level vertices, pivot and a sampled map of a pose (as the library prepares them).
struct Prepared {
    level: Vec<Vec3>,
    pivot: Vec3,
    map: posa::model::SampledMap,
}

fn prepare(pose: &str) -> Prepared {
    let r = request(pose);
    let posed = body().pose(&r.params).unwrap();
    let map = model().sample(&posed, &r.params, 1, 3).unwrap().remove(0);
    let level = model().level_vertices().iter().map(|&i| posed.vertices[i as usize]).collect();
    Prepared { level, pivot: posed.body_joints[0], map }
}

#[test]
fn a_moved_body_is_posed_by_the_moved_parameters() {
    let r = request("sit_relaxed");
    let posed = body().pose(&r.params).unwrap();
    let rigid = Rigid {
        translation: Vec3::new(1.3, 0.2, -0.7),
        rotation: Quat::from_rotation_y(2.1) * Quat::from_rotation_x(0.2),
    };
    let pivot = posed.body_joints[0];
    let again = body().pose(&rigid.apply_to_params(&r.params)).unwrap();
    let worst = posed
        .vertices
        .iter()
        .zip(&again.vertices)
        .map(|(a, b)| (rigid.apply(*a - pivot, pivot) - *b).length())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-4, "{worst} m");
}

/// `Jᵀr` of the normal equations is half the gradient of the smooth energy: compare with
/// central differences in every variable, at a state where all terms are active. (The field
/// has kinks where the nearest surface changes, e.g. deep inside a cushion, where a central
/// difference straddling one is not the gradient: the state is a seated placement sunk 1 cm,
/// so that penetrations are shallow, and the step is small.)
/// A candidate's bounded score: the whole subset's sum when the bound is not passed (the same
/// bits whatever the bound), and something above the bound as soon as it is.
#[test]
fn a_bounded_score_is_exact_under_its_bound_and_above_it_otherwise() {
    let w = world();
    let p = prepare("sit_upright");
    let energy = Energy::new(w.sdf, &p.level, p.pivot, &p.map, EnergyWeights::default()).unwrap();
    // states over the whole room, up to 0.4 m sunk into the floor and furniture, turned
    let state = |k: usize, steps: [f32; 3], turn: f32| {
        let f = k as f32;
        let t = Vec3::new(f * steps[0] % 5.0 - 1.0, f * steps[1] % 0.9 - 0.4, f * steps[2] % 4.0);
        Rigid { translation: t, rotation: Quat::from_rotation_y(f * turn) }
    };
    let mut checked = 0;
    for k in 0..60 {
        let r = state(k, [0.37, 0.13, 0.29], 0.7);
        let full = energy.score_bounded(&r, f32::INFINITY);
        assert!(full.is_finite() && full >= 0.0, "{full} at {r:?}");
        for b in [full, full * 1.5 + 0.1] {
            assert_eq!(energy.score_bounded(&r, b).to_bits(), full.to_bits(), "bound {b}");
        }
        if full > 1e-3 {
            let b = full * 0.5;
            assert!(energy.score_bounded(&r, b) > b, "bound {b}, full {full}");
            checked += 1;
        }
    }
    assert!(checked > 40, "only {checked} states scored above zero");

    // with every vertex in contact the subset is the whole body: the score is the full energy
    // (summed in another order, so within rounding)
    let mut all = p.map.clone();
    all.contact.iter_mut().for_each(|c| *c = 1.0);
    let energy = Energy::new(w.sdf, &p.level, p.pivot, &all, EnergyWeights::default()).unwrap();
    for k in 0..20 {
        let r = state(k, [0.41, 0.17, 0.23], 1.3);
        let (score, full) = (energy.score_bounded(&r, f32::INFINITY), energy.terms(&r).total());
        assert!((score - full).abs() <= 1e-4 * full.abs().max(1.0), "{score} against {full}");
    }
}

#[test]
fn the_jacobian_matches_finite_differences() {
    let w = world();
    let p = prepare("sit_upright");
    let energy = Energy::new(w.sdf, &p.level, p.pivot, &p.map, EnergyWeights::default()).unwrap();
    let lowest = p.level.iter().map(|v| v.y).fold(f32::MAX, f32::min) - p.pivot.y;
    let found =
        search(&energy, w.scene, w.bvh, w.sdf, lowest, &SearchSettings::default(), &|_| true)
            .unwrap();
    let mut at = found.placements[0].rigid;
    at.translation.y -= 0.01;
    let n = energy.normal_equations(&at);
    assert!(n.terms.contact > 0.0 && n.terms.penetration > 0.0, "{:?}", n.terms);
    let e = |r: &Rigid| energy.smooth_terms(r).smooth() as f64;
    let h = 2e-4f32;
    for k in 0..6 {
        let mut d = [0.0f32; 6];
        d[k] = h;
        let shift = |s: f32| {
            let t = Vec3::new(d[0], d[1], d[2]) * s;
            let w = Vec3::new(d[3], d[4], d[5]) * s;
            Rigid {
                translation: at.translation + t,
                rotation: Quat::from_scaled_axis(w) * at.rotation,
            }
        };
        let fd = (e(&shift(1.0)) - e(&shift(-1.0))) / (2.0 * h as f64);
        let analytic = 2.0 * n.jtr[k] as f64;
        let tol = 0.1 * analytic.abs().max(fd.abs()) + 0.01;
        assert!((fd - analytic).abs() < tol, "variable {k}: analytic {analytic} fd {fd}");
    }
    // the terms the normal equations report are the energy's
    assert!((n.terms.smooth() - energy.smooth_terms(&at).smooth()).abs() < 1e-4);
}

/// From starts within 0.3 m and 30 degrees of a good placement, Levenberg-Marquardt gets back to
/// about its energy from every start, and no other optimiser is as reliable for fewer
/// evaluations (L-BFGS's line search can stop early, above it).
#[test]
fn lm_converges_from_every_start_and_no_optimiser_is_as_reliable_for_less() {
    let w = world();
    let found = sitter_on_sofa(3);
    let p = prepare("sit_upright");
    let energy = Energy::new(w.sdf, &p.level, p.pivot, &p.map, EnergyWeights::default()).unwrap();
    let good = found.rigid;
    let good_e = energy.smooth_terms(&good).smooth();
    // held on the seat under it, as the search holds a sitter
    let room = Affordances::find(&w);
    let shape =
        posa::place::anchors::BodyShape::of(&body().pose(&request("sit_upright").params).unwrap());
    let lowest = posa::place::anchors::seat_floor(&room, &shape, p.pivot + good.translation);
    assert!(lowest.is_some(), "the good placement sits on a seat");
    // the starts lie along the seat and in front of the sitter (a start inside the backrest is
    // no rough placement), given as (along, forward)
    let forward = Vec3::new(found.joints.facing[0], 0.0, found.joints.facing[1]);
    let along = Vec3::new(-forward.z, 0.0, forward.x);
    let mut evals = std::collections::BTreeMap::new();
    for (k, (da, df, dyaw)) in
        [(0.2f32, 0.0f32, 20f32), (-0.15, 0.15, -25.0), (0.0, 0.2, 15.0)].iter().enumerate()
    {
        let start = Rigid {
            translation: good.translation + along * *da + forward * *df + Vec3::Y * 0.05,
            rotation: Quat::from_rotation_y(dyaw.to_radians()) * good.rotation,
        };
        for method in [Method::LevenbergMarquardt, Method::Lbfgs, Method::Adam] {
            let settings = RefineSettings { method, lowest, ..Default::default() };
            let mut streamed = 0;
            let r = refine(&energy, start, &settings, &mut |s| {
                assert!(s.terms.smooth().is_finite());
                streamed += 1;
                true
            });
            let e = r.terms.smooth();
            assert!(e.is_finite() && r.rigid.translation.is_finite());
            assert!(streamed > 0, "{method:?} streamed no state");
            assert!(e <= energy.smooth_terms(&start).smooth(), "{method:?} start {k}: went uphill");
            // as close as refine_near is asked to get, below
            let converged = e <= good_e * 1.1 + 0.01;
            if method == Method::LevenbergMarquardt {
                assert!(converged, "LM start {k}: {e} vs the good {good_e}");
            }
            let (n, cost) = evals.entry(format!("{method:?}")).or_insert((0usize, 0usize));
            *n += usize::from(converged);
            *cost += r.evaluations;
        }
        // local candidates + LM get back to about the good placement's energy from every start
        // (within a quarter: the good one is sat back against the sofa's backrest, a narrow
        // basin that a start turned 25 degrees reaches beside)
        let near = NearSettings {
            refine: RefineSettings { lowest, ..Default::default() },
            ..Default::default()
        };
        let r = refine_near(&energy, start, &near, &mut |_| true);
        assert!(
            r.terms.smooth() <= good_e * 1.25 + 0.01,
            "refine_near start {k}: {} vs the good {good_e}",
            r.terms.smooth()
        );
    }
    // LM gets there from as many starts as any other (from all), and if another does too, LM
    // spends fewer evaluations: (starts converged, evaluations) per method
    let (lm_n, lm_cost) = evals["LevenbergMarquardt"];
    for other in ["Lbfgs", "Adam"] {
        let (n, cost) = evals[other];
        assert!(n < lm_n || lm_cost < cost, "{evals:?}");
    }
}

#[test]
fn a_refinement_can_be_cancelled_and_never_goes_nan() {
    let p = prepare("stand_arms_down");
    let w = world();
    let energy = Energy::new(w.sdf, &p.level, p.pivot, &p.map, EnergyWeights::default()).unwrap();
    // start floating above the floor: steps are streamed; cancel after the first
    let start = Rigid::from_yaw(Vec3::new(3.0 - p.pivot.x, 0.4, 2.0 - p.pivot.z), 0.0);
    let mut n = 0;
    let r = refine(&energy, start, &RefineSettings::default(), &mut |_| {
        n += 1;
        false
    });
    assert!(r.cancelled && n == 1);
    // a start deep inside the wall, outside the room: finite, and no worse than the start
    let inside = Rigid::from_yaw(Vec3::new(-0.05 - p.pivot.x, 0.0, 2.0 - p.pivot.z), 0.0);
    let r = refine(&energy, inside, &RefineSettings::default(), &mut |_| true);
    assert!(r.terms.smooth().is_finite() && r.rigid.translation.is_finite());
    assert!(r.terms.smooth() <= energy.smooth_terms(&inside).smooth());
}

#[test]
fn poses_find_the_furniture_they_need() {
    let seat = ["chair", "sofa", "stool", "bed", "cushion"];
    for (pose, wanted) in [
        ("sit_upright", &seat[..]),
        ("sit_relaxed", &seat[..]),
        ("stand_arms_down", &["floor"][..]),
        ("lie_back", &["floor", "bed", "sofa"][..]),
    ] {
        let p = place_alone(pose, 5);
        let touched: Vec<&str> = p.touches.iter().map(|t| t.0.as_str()).collect();
        assert!(touched.iter().any(|t| wanted.contains(t)), "{pose} touches {touched:?}");
        assert!(p.check.non_collision >= 0.9 && p.check.contact == 1.0, "{pose}: {:?}", p.check);
        assert!(p.params.transl.is_finite());
        if pose.starts_with("sit") {
            // buttocks on the seat: the pelvis well above the floor
            let posed = body().pose(&p.params).unwrap();
            assert!(posed.body_joints[0].y > 0.4, "{pose}: pelvis at {}", posed.body_joints[0].y);
        }
        // the best by final energy is kept, not the last refined
        for (_, e) in &p.alternatives {
            assert!(p.terms.total() <= *e + 1e-6, "{pose}: kept {} over {e}", p.terms.total());
        }
    }
}

/// Standers stand on the floor. With the map of `posa populate --seed 0`'s second body the best
/// starts by score all stood on furniture (the sofa's seat, the armchair), where the legs then
/// settle against the seat; the search refines the best start of every support height too, so
/// the floor is tried and wins.
#[test]
fn a_stander_is_not_put_on_the_furniture() {
    for (pose, index) in [("stand_hands_on_hips", 1), ("stand_arms_down", 0)] {
        let seed = posa::place::populate::body_seed(0, index);
        let p = place_alone(pose, seed);
        let (class, n) = p.touches.first().cloned().unwrap_or_default();
        assert_eq!(class, "floor", "{pose} touches {:?}", p.touches);
        assert!(n > 1000, "{pose} touches {:?}", p.touches);
        let posed = body().pose(&p.params).unwrap();
        let feet = posed.vertices.iter().map(|v| v.y).fold(f32::INFINITY, f32::min);
        assert!(feet.abs() < 0.03, "{pose}: the lowest point at {feet} m");
    }
}

/// Bodies already placed are obstacles: a population never overlaps (checked exactly against
/// each body's closed mesh, not the capsules the energy uses).
#[test]
fn a_population_never_overlaps() {
    let w = world();
    let requests: Vec<Request> =
        ["sit_upright", "sit_upright", "sit_upright", "stand_arms_down", "stand_wave", "lie_back"]
            .iter()
            .map(|p| request(p))
            .collect();
    let settings = PopulateSettings { seed: 11, ..Default::default() };
    let out = populate(
        &Placer { world: w, body: body(), model: model(), settings: &settings },
        &requests,
        &|_, _| true,
    )
    .unwrap();
    let placed: Vec<&Placed> = out.iter().filter_map(|o| o.placed()).collect();
    assert!(placed.len() >= 5, "{} of 6 placed", placed.len());
    let volumes: Vec<MeshVolume> =
        placed.iter().map(|p| MeshVolume::new(&p.vertices, body().faces())).collect();
    for (i, a) in placed.iter().enumerate() {
        for (j, v) in volumes.iter().enumerate() {
            if i != j {
                let n = v.penetrating_vertices(&a.vertices, 0.01);
                assert_eq!(
                    n, 0,
                    "{} ({i}) has {n} vertices inside {} ({j})",
                    a.name, placed[j].name
                );
            }
        }
    }
    // the same seed gives the same population
    let again = populate(
        &Placer { world: w, body: body(), model: model(), settings: &settings },
        &requests[..2],
        &|_, _| true,
    )
    .unwrap();
    for (a, b) in again.iter().zip(&out) {
        assert_eq!(a.placed().map(|p| p.params.clone()), b.placed().map(|p| p.params.clone()));
    }
}

fn scene_of(boxes: &[(Vec3, Vec3, &str)]) -> (Scene, TriangleBvh, Sdf) {
    let mut parts = Vec::new();
    for (lo, hi, name) in boxes {
        let c = [
            Vec3::new(lo.x, lo.y, lo.z),
            Vec3::new(hi.x, lo.y, lo.z),
            Vec3::new(hi.x, hi.y, lo.z),
            Vec3::new(lo.x, hi.y, lo.z),
            Vec3::new(lo.x, lo.y, hi.z),
            Vec3::new(hi.x, lo.y, hi.z),
            Vec3::new(hi.x, hi.y, hi.z),
            Vec3::new(lo.x, hi.y, hi.z),
        ];
        let t: Vec<[u32; 3]> = vec![
            [0, 2, 1],
            [0, 3, 2],
            [4, 5, 6],
            [4, 6, 7],
            [0, 1, 5],
            [0, 5, 4],
            [3, 6, 2],
            [3, 7, 6],
            [0, 4, 7],
            [0, 7, 3],
            [1, 2, 6],
            [1, 6, 5],
        ];
        parts.push(posa::export::MeshExport {
            name: name.to_string(),
            positions: c.to_vec(),
            triangles: t,
            base_color: [0.5, 0.5, 0.5, 1.0],
            ..Default::default()
        });
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("boxes.glb");
    posa::export::write_glb(&path, &parts).unwrap();
    let scene = Scene::import(&path, &ImportOptions::default()).unwrap();
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let sdf = Sdf::build(&scene, &bvh, SdfSettings::default(), &|_| true).unwrap();
    (scene, bvh, sdf)
}

#[test]
fn nowhere_to_go_is_said_not_panicked() {
    // a scene with no level surface: one wall
    let (scene, bvh, sdf) =
        scene_of(&[(Vec3::new(0.0, 0.0, 0.0), Vec3::new(3.0, 2.5, 0.1), "wall")]);
    let w = World { scene: &scene, bvh: &bvh, sdf: &sdf };
    let s = PopulateSettings::default();
    let err = place_one(
        &Placer { world: w, body: body(), model: model(), settings: &s },
        &request("sit_upright"),
        &[],
        1,
        &|_| true,
    )
    .expect_err("no place");
    assert!(matches!(err, PlaceError::NoPlace(_)) && err.to_string().contains("level"), "{err}");

    // a floor too small for a lying body, walled in: said in the outcome, nothing placed
    let (scene, bvh, sdf) = scene_of(&[
        (Vec3::new(0.0, -0.1, 0.0), Vec3::new(0.8, 0.0, 0.8), "floor"),
        (Vec3::new(-0.1, 0.0, -0.1), Vec3::new(0.9, 2.5, 0.0), "wall"),
        (Vec3::new(-0.1, 0.0, 0.8), Vec3::new(0.9, 2.5, 0.9), "wall"),
        (Vec3::new(-0.1, 0.0, 0.0), Vec3::new(0.0, 2.5, 0.8), "wall"),
        (Vec3::new(0.8, 0.0, 0.0), Vec3::new(0.9, 2.5, 0.8), "wall"),
    ]);
    let w = World { scene: &scene, bvh: &bvh, sdf: &sdf };
    match place_one(
        &Placer { world: w, body: body(), model: model(), settings: &s },
        &request("lie_back"),
        &[],
        1,
        &|_| true,
    ) {
        Ok(Outcome::Unplaced { reason, .. }) => {
            assert!(reason.to_string().contains("free"), "{reason}")
        }
        Ok(Outcome::Placed(p)) => panic!("a lying body fit in 0.8 m: {:?}", p.check),
        Err(e) => assert!(matches!(e, PlaceError::NoPlace(_)), "{e}"),
    }

    // NaN parameters: an error, not a panic
    let mut r = request("stand_arms_down");
    r.params.transl.x = f32::NAN;
    assert!(
        place_one(
            &Placer { world: world(), body: body(), model: model(), settings: &s },
            &r,
            &[],
            1,
            &|_| true
        )
        .is_err()
    );

    // cancelling the search
    let e = place_one(
        &Placer { world: world(), body: body(), model: model(), settings: &s },
        &request("kneel"),
        &[],
        1,
        &|_| false,
    )
    .expect_err("cancelled");
    assert!(matches!(e, PlaceError::Cancelled), "{e}");
}

/// `refine_one` of a `sit_upright` posed by `params`, with the feature map the search placed it
/// with (`place_alone("sit_upright", 3)`: the model's samples differ by seed).
fn refine_sitter(
    params: &posa::body::BodyParams,
    near: &NearSettings,
    on_step: &mut dyn FnMut(&Step) -> bool,
) -> Placed {
    let request = Request { name: "sit_upright".into(), params: params.clone() };
    let settings = PopulateSettings { seed: 3, ..Default::default() };
    refine_one(
        &Placer { world: world(), body: body(), model: model(), settings: &settings },
        &request,
        &[],
        near,
        on_step,
    )
    .unwrap()
}

#[test]
fn a_rough_placement_is_refined_onto_the_seat() {
    // dropped 15 cm above and 20 cm along the sofa's seat, turned 25 degrees
    let found = sitter_on_sofa(3);
    let good = found.params.clone();
    let mut rough = good.clone();
    rough.transl += Vec3::new(0.2, 0.15, 0.0);
    rough.global_orient = (Quat::from_rotation_y(25f32.to_radians())
        * Quat::from_scaled_axis(good.global_orient))
    .to_scaled_axis();
    let mut states = Vec::new();
    let p = refine_sitter(&rough, &NearSettings::default(), &mut |s| {
        states.push(s.terms);
        true
    });
    assert!(states.len() >= 2, "{states:?}");
    // the refinement from the drop streams its smooth terms, each state no higher than the
    // one before; a better candidate found around it is streamed with its full energy, which
    // is lower than any streamed before it
    let (first, better): (Vec<Terms>, Vec<Terms>) = states.iter().partition(|t| t.semantic == 0.0);
    assert!(
        first.windows(2).all(|w| w[1].smooth() <= w[0].smooth()),
        "an uphill state was streamed: {states:?}"
    );
    assert!(better.windows(2).all(|w| w[1].total() < w[0].total()), "{states:?}");
    let moved = (p.params.transl - good.transl).length();
    assert!(moved < 0.12, "ended {moved} m from the search's placement");
    assert!(p.check.non_collision >= 0.9 && p.check.contact == 1.0, "{:?}", p.check);
}

/// A sitter put down by hand standing on a seat (its feet on the cushion, where the cursor put
/// its lowest point) settles down onto the seat when `settle` asks for the start height first:
/// its buttocks rest on the cushion and its feet on the floor, where the search put it. The
/// observed feature map comes with the placement.
#[test]
fn a_sitter_put_down_standing_on_the_seat_settles_onto_it() {
    let w = world();
    let found = sitter_on_sofa(3);
    let good = found.params.clone();
    let lowest = found.vertices.iter().map(|v| v.y).fold(f32::INFINITY, f32::min);
    let highest = found.vertices.iter().map(|v| v.y).fold(f32::NEG_INFINITY, f32::max);
    // the seat's top: the highest contact of the body's lower half (the thighs on the cushion)
    let seat = found
        .vertices
        .iter()
        .zip(&found.observed.distance)
        .filter(|(v, d)| d.abs() < 0.02 && v.y < (lowest + highest) / 2.0)
        .map(|(v, _)| v.y)
        .fold(0.0f32, f32::max);
    assert!(seat > 0.3, "the search's sitter touches nothing above {seat} m");
    // its feet on the seat's top, 10 cm to the side
    let mut rough = good.clone();
    rough.transl += Vec3::new(0.1, seat - lowest, 0.0);
    let refine = |settle: bool| {
        refine_sitter(&rough, &NearSettings { settle, ..Default::default() }, &mut |_| true)
    };
    let p = refine(true);
    let moved = (p.params.transl - good.transl).length();
    assert!(moved < 0.12, "ended {moved} m from the search's placement");
    assert!(p.check.passes(&PopulateSettings::default()), "{:?}", p.check);
    // the motion is from the request as given, and it poses the placed body
    let posed = body().pose(&rough).unwrap();
    assert!(p.rigid.translation.y < -0.2, "{:?}", p.rigid);
    let first = p.rigid.apply(posed.vertices[0] - p.pivot, p.pivot);
    assert!((first - p.vertices[0]).length() < 1e-3, "{first} against {}", p.vertices[0]);
    // the observed map is the exact map of the placed vertices
    let exact = posa::features::exact(&p.vertices, w.scene, w.bvh, w.sdf);
    assert_eq!(p.observed.distance, exact.distance);
    assert_eq!(p.observed.class, exact.class);
    // without the start height the local search cannot reach down a seat's height
    let stays = refine(false);
    assert!(
        (stays.params.transl - good.transl).length() > 0.2,
        "the plain refinement reached the seat too: the test does not test the start height"
    );
    assert!(p.evaluations > stays.evaluations, "the start height's scores are counted");
}

/// A clothed scan moves rigidly with its proxy: a scan that is the proxy's own surface ends
/// exactly on the placed proxy, and a scan of other topology keeps its shape.
#[test]
fn a_scan_moves_with_its_proxy() {
    let r = request("sit_relaxed");
    let posed = body().pose(&r.params).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let same = dir.path().join("proxy_surface.glb");
    let mesh = posa::export::MeshExport {
        name: "scan".into(),
        positions: posed.vertices.clone(),
        triangles: body().faces().to_vec(),
        base_color: [0.7, 0.5, 0.4, 1.0],
        ..Default::default()
    };
    posa::export::write_glb(&same, &[mesh]).unwrap();
    // a coarse "coat": a box around the torso, 8 vertices
    let coat = dir.path().join("coat.glb");
    let c = posed.body_joints[0];
    let corners: Vec<Vec3> = (0..8)
        .map(|k| {
            c + Vec3::new(
                if k & 1 == 0 { -0.2 } else { 0.2 },
                if k & 2 == 0 { 0.0 } else { 0.5 },
                if k & 4 == 0 { -0.15 } else { 0.15 },
            )
        })
        .collect();
    let boxm = posa::export::MeshExport {
        name: "coat".into(),
        positions: corners.clone(),
        triangles: vec![
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ],
        ..Default::default()
    };
    posa::export::write_glb(&coat, &[boxm]).unwrap();

    let p = place_alone(&r.name, 2);
    let scan = Scan::load(&same, &ImportOptions::default(), Vec3::ZERO).unwrap();
    assert_eq!(scan.vertices.len(), posed.vertices.len());
    let moved = scan.placed_vertices(&p);
    let worst =
        moved.iter().zip(&p.vertices).map(|(a, b)| (*a - *b).length()).fold(0.0f32, f32::max);
    assert!(worst < 1e-3, "the scan is {worst} m off its proxy");

    let offset = Vec3::new(0.0, 0.01, 0.02);
    let coat_scan = Scan::load(&coat, &ImportOptions::default(), offset).unwrap();
    let moved = coat_scan.placed_vertices(&p);
    for i in 0..8 {
        for j in 0..8 {
            let before = (corners[i] - corners[j]).length();
            let after = (moved[i] - moved[j]).length();
            assert!((before - after).abs() < 1e-4, "not rigid: {before} -> {after}");
        }
        let expected = p.rigid.apply(corners[i] + offset - p.pivot, p.pivot);
        assert!((moved[i] - expected).length() < 1e-4);
    }
    let e = coat_scan.export(&p, "coat_0".into(), serde_json::json!({"posa": {"kind": "body"}}));
    assert_eq!(e.positions.len(), 8);
    assert!(Scan::load(&coat, &ImportOptions::default(), Vec3::NAN).is_err());
    assert!(
        Scan::load(&dir.path().join("missing.obj"), &ImportOptions::default(), Vec3::ZERO).is_err()
    );
}

/// The pose stage (paper Eq. 10, regulariser 100): the energy plus the regulariser goes down,
/// the angles move little, the result is finite.
#[test]
fn the_pose_stage_lowers_the_energy_and_stays_near_the_pose() {
    let w = world();
    let r = request("sit_relaxed");
    let p = place_alone(&r.name, 2);
    let prep = prepare("sit_relaxed");
    // the energy of the placed body: its vertices as posed by the placed parameters
    let energy =
        Energy::new(w.sdf, &prep.level, prep.pivot, &prep.map, EnergyWeights::default()).unwrap();
    let placed_level: Vec<Vec3> = {
        let posed = body().pose(&p.params).unwrap();
        model().level_vertices().iter().map(|&i| posed.vertices[i as usize]).collect()
    };
    let before = energy.terms_at(&placed_level).smooth();
    let out =
        refine_pose(&energy, body(), &p.params, model().level_vertices(), &PoseSettings::default())
            .unwrap();
    let after = out.terms.smooth() + out.regulariser;
    assert!(after <= before + 1e-6, "{after} > {before}");
    let worst = p
        .params
        .body_pose
        .iter()
        .zip(&out.params.body_pose)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0f32, f32::max);
    assert!(worst < 0.3, "an angle moved {worst} rad");
    assert!(out.params.body_pose.iter().all(|v| v.is_finite()));
    assert_eq!(out.params.transl, p.params.transl);

    // through the population settings
    let s = PopulateSettings { pose: Some(PoseSettings::default()), ..Default::default() };
    let q = placed(
        place_one(
            &Placer { world: w, body: body(), model: model(), settings: &s },
            &r,
            &[],
            2,
            &|_| true,
        )
        .unwrap(),
    );
    assert!(q.check.non_collision >= 0.9);
}

/// The check's rules one by one: a placement must touch the scene, rest on it, leave enough
/// of the body free, sink little and be inside nobody.
#[test]
fn the_check_refuses_each_kind_of_bad_placement() {
    let s = PopulateSettings::default();
    let good = Check {
        non_collision: 0.97,
        contact: 1.0,
        overlapping_vertices: 0,
        deep: 0.0,
        supported: true,
    };
    assert!(good.passes(&s));
    for bad in [
        Check { contact: 0.0, ..good },
        Check { supported: false, ..good },
        Check { non_collision: s.min_non_collision - 0.01, ..good },
        Check { deep: s.max_deep + 0.01, ..good },
        Check { overlapping_vertices: 1, ..good },
    ] {
        assert!(!bad.passes(&s), "{bad:?}");
    }
    // a report written before `supported` existed reads as supported
    let old: Check = serde_json::from_str(
        r#"{"non_collision": 0.97, "contact": 1.0, "overlapping_vertices": 0, "deep": 0.0}"#,
    )
    .unwrap();
    assert_eq!(old, good);
}

/// A body whose first map's placements all fail the check is tried with other maps before it
/// is refused, and a placement says which map it ended with.
#[test]
fn a_refused_body_is_tried_with_other_maps_and_a_placement_names_its_map() {
    let s = PopulateSettings::default();
    let p = placed(
        place_one(
            &Placer { world: world(), body: body(), model: model(), settings: &s },
            &request("stand_arms_down"),
            &[],
            7,
            &|_| true,
        )
        .unwrap(),
    );
    assert_eq!(p.map_seed, 7, "the first map served");
    assert!(p.alternatives.iter().all(|(_, e)| *e >= p.terms.total() - 1e-6));
    // nothing can pass: every map is tried, and the refusal says so
    let strict = PopulateSettings { min_non_collision: 1.01, ..Default::default() };
    let tried = std::sync::atomic::AtomicUsize::new(0);
    let o = place_one(
        &Placer { world: world(), body: body(), model: model(), settings: &strict },
        &request("stand_arms_down"),
        &[],
        7,
        &|f| {
            if f == 1.0 {
                tried.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            }
            true
        },
    )
    .unwrap();
    match o {
        Outcome::Unplaced { reason, .. } => {
            assert!(
                matches!(reason, Refusal::FailedCheck { maps_tried, .. } if maps_tried == MAP_ATTEMPTS),
                "{reason}"
            );
            assert!(
                reason.to_string().contains(&format!("tried with {MAP_ATTEMPTS} feature maps")),
                "{reason}"
            )
        }
        Outcome::Placed(p) => panic!("placed with non-collision {}", p.check.non_collision),
    }
    assert_eq!(tried.into_inner(), MAP_ATTEMPTS, "searches finished");
}

/// A scan takes its proxy's colours vertex by vertex: a scan that is the proxy's surface pushed
/// out by 2 mm takes nearly every vertex's own colour, and each colour it takes comes from a
/// proxy vertex within 2 cm.
#[test]
fn a_scan_takes_its_proxys_contact_colours() {
    use posa::place::scan::transfer_colors;
    let lib = posa::pose::PoseLibrary::bundled().unwrap();
    let posed = body().pose(&lib.get("sit_upright").unwrap().to_params()).unwrap();
    let faces = body().faces();
    let colors: Vec<[u8; 3]> =
        (0..posed.vertices.len()).map(|i| [(i % 251) as u8, (i / 251 % 251) as u8, 7]).collect();
    let mut normals = vec![Vec3::ZERO; posed.vertices.len()];
    for f in faces {
        let [a, b, c] = f.map(|i| posed.vertices[i as usize]);
        for &i in f {
            normals[i as usize] += (b - a).cross(c - a);
        }
    }
    let scan: Vec<Vec3> = posed
        .vertices
        .iter()
        .zip(&normals)
        .map(|(v, n)| *v + n.normalize_or(Vec3::Y) * 0.002)
        .collect();
    let got = transfer_colors(&scan, &posed.vertices, faces, &colors);
    assert_eq!(got.len(), scan.len());
    let same = got.iter().zip(&colors).filter(|(a, b)| a == b).count();
    assert!(same as f32 > 0.9 * scan.len() as f32, "{same} of {} the same", scan.len());
    for (p, c) in scan.iter().zip(&got) {
        let from = c[1] as usize * 251 + c[0] as usize;
        assert!(posed.vertices[from].distance(*p) < 0.02, "a colour from {from}");
    }
    // no proxy: plain grey, no panic
    assert!(transfer_colors(&scan[..3], &[], &[], &[]).iter().all(|c| *c == [200, 200, 200]));
}

/// A body sunk a little into the surface it rests on is raised onto it; one sunk deeper, or
/// pressed into a wall, is not.
#[test]
fn a_body_sunk_into_the_floor_is_raised_onto_it() {
    use posa::place::check::{MAX_LIFT, rest_lift};
    let w = world();
    let room = Affordances::find(&w);
    // a patch of open floor: feet-sized points around its first open spot
    let at = room.open_floor(0.5)[0];
    let floor = room.under(Vec3::new(at[0], 0.3, at[1]), 1.0).expect("floor there").y;
    let patch = |depth: f32| -> Vec<Vec3> {
        (0..25)
            .map(|k| {
                Vec3::new(
                    at[0] + 0.02 * (k % 5) as f32,
                    floor - depth,
                    at[1] + 0.02 * (k / 5) as f32,
                )
            })
            .collect()
    };
    let distances = |p: &[Vec3]| -> Vec<f32> { p.iter().map(|q| w.sdf.value(*q)).collect() };
    let sunk = patch(0.012);
    let lift = rest_lift(&w, &sunk, &distances(&sunk)).expect("a shallow sink is lifted");
    assert!((lift - 0.012).abs() < 0.003, "lift {lift}");
    let deep = patch(MAX_LIFT + 0.01);
    assert_eq!(rest_lift(&w, &deep, &distances(&deep)), None, "deeper than the lift allows");
    let above = patch(-0.01);
    assert_eq!(rest_lift(&w, &above, &distances(&above)), None, "nothing to lift");
}
