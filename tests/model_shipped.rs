//! Sanity of the shipped model, with sampled maps: standing -> feet on the floor, head never in
//! contact; sitting upright -> buttocks and thighs on a seat class, feet on the floor; lying on
//! the back -> the back on a bed, sofa or the floor.

use posa::body::{Body, DefaultBody};
use posa::model::{PosaModel, SampledMap};
use posa::pose::PoseLibrary;
use posa::scene::labels::class_id;
use posa::synth::{Region, body_regions};

const SAMPLES: usize = 20;

struct Fixture {
    model: PosaModel,
    /// The region of each model-level vertex.
    region: Vec<Region>,
}

fn fixture() -> Fixture {
    let body = DefaultBody::bundled().unwrap();
    let model = PosaModel::bundled().unwrap();
    let regions = body_regions(&body).unwrap();
    let region = model.level_vertices().iter().map(|&i| regions.region[i as usize]).collect();
    Fixture { model, region }
}

fn maps(f: &Fixture, pose: &str) -> Vec<SampledMap> {
    let body = DefaultBody::bundled().unwrap();
    let params = PoseLibrary::bundled().unwrap().get(pose).unwrap().to_params();
    let posed = body.pose(&params).unwrap();
    f.model.sample(&posed, &params, SAMPLES, 2026).unwrap()
}

/// The share of a region's vertices in contact with one of `classes` in a map.
fn share(f: &Fixture, m: &SampledMap, regions: &[Region], classes: &[u8]) -> f32 {
    let idx: Vec<usize> = (0..f.region.len()).filter(|&i| regions.contains(&f.region[i])).collect();
    let hit = idx.iter().filter(|&&i| m.in_contact(i) && classes.contains(&m.class[i])).count();
    hit as f32 / idx.len().max(1) as f32
}

fn count(maps: &[SampledMap], pred: impl Fn(&SampledMap) -> bool) -> usize {
    maps.iter().filter(|m| pred(m)).count()
}

fn ids(names: &[&str]) -> Vec<u8> {
    names.iter().map(|n| class_id(n).unwrap()).collect()
}

#[test]
fn standing_feet_touch_the_floor_and_the_head_never_does() {
    let f = fixture();
    let floor = ids(&["floor"]);
    let maps = maps(&f, "stand_arms_down");
    let feet = count(&maps, |m| share(&f, m, &[Region::Foot], &floor) > 0.3);
    assert!(feet >= SAMPLES * 8 / 10, "feet on the floor in {feet} of {SAMPLES} samples");
    let all: Vec<u8> = (1..42).collect();
    let head = count(&maps, |m| share(&f, m, &[Region::Head], &all) > 0.0);
    assert_eq!(head, 0, "the head touches something in {head} samples");
}

#[test]
fn sitting_upright_rests_on_a_seat_with_the_feet_on_the_floor() {
    let f = fixture();
    let seats = ids(&["chair", "stool", "sofa", "bed", "toilet", "seating"]);
    let maps = maps(&f, "sit_upright");
    let seated = count(&maps, |m| share(&f, m, &[Region::Buttocks, Region::Thigh], &seats) > 0.15);
    assert!(seated >= SAMPLES * 7 / 10, "buttocks and thighs on a seat in {seated} samples");
    let feet = count(&maps, |m| share(&f, m, &[Region::Foot], &ids(&["floor"])) > 0.3);
    assert!(feet >= SAMPLES * 7 / 10, "feet on the floor in {feet} samples");
}

#[test]
fn lying_on_the_back_rests_the_back_on_a_bed_a_sofa_or_the_floor() {
    let f = fixture();
    let under = ids(&["bed", "sofa", "floor"]);
    let maps = maps(&f, "lie_back");
    let back = count(&maps, |m| share(&f, m, &[Region::TorsoBack, Region::Buttocks], &under) > 0.2);
    assert!(back >= SAMPLES * 7 / 10, "the back rests on bed, sofa or floor in {back} samples");
}

/// The latent is in use: a seated body's samples rest on different seat classes (a body alone
/// cannot tell a chair from a sofa or a bed's edge), as the paper's Fig. 4 shows, rather than
/// the same map every time (a collapsed KL term).
#[test]
fn a_seated_body_samples_more_than_one_seat_class() {
    let f = fixture();
    let seats = ids(&["chair", "stool", "sofa", "bed", "toilet", "seating"]);
    let maps = maps(&f, "sit_upright");
    let seated: Vec<usize> = (0..f.region.len())
        .filter(|&i| matches!(f.region[i], Region::Buttocks | Region::Thigh))
        .collect();
    let dominant: Vec<u8> = maps
        .iter()
        .filter_map(|m| {
            let mut n = [0usize; 42];
            for &i in &seated {
                if m.in_contact(i) && seats.contains(&m.class[i]) {
                    n[m.class[i] as usize] += 1;
                }
            }
            let (c, k) = n.iter().enumerate().max_by_key(|(_, k)| **k)?;
            (*k > 0).then_some(c as u8)
        })
        .collect();
    let mut distinct = dominant.clone();
    distinct.sort_unstable();
    distinct.dedup();
    let most = distinct.iter().map(|c| dominant.iter().filter(|d| *d == c).count()).max();
    eprintln!("seat classes of {} samples: {dominant:?}", maps.len());
    assert!(distinct.len() >= 3, "seat classes sampled: {dominant:?}");
    assert!(most.unwrap_or(0) <= SAMPLES * 3 / 4, "one seat class dominates: {dominant:?}");
}

/// Placement's maps touch something: a latent far out in the prior's tail can decode to a map
/// with no contact (a body floating anywhere would minimise the energy), and the filter swaps it.
#[test]
fn the_scene_filter_never_hands_placement_a_map_without_contact() {
    let f = fixture();
    let body = DefaultBody::bundled().unwrap();
    let params = PoseLibrary::bundled().unwrap().get("stand_arms_down").unwrap().to_params();
    let posed = body.pose(&params).unwrap();
    let touching = |m: &SampledMap| m.contact.iter().filter(|p| **p > 0.5).count();
    let min = (posa::model::sample::MIN_CONTACT_SHARE * f.region.len() as f32).ceil() as usize;
    // the seed of the first body of `posa populate --seed 0`, whose plain map touches nothing
    let seed = posa::place::populate::body_seed(0, 0);
    let plain = f.model.sample(&posed, &params, 1, seed).unwrap();
    assert!(touching(&plain[0]) < min, "the plain map has {} contacts", touching(&plain[0]));
    let present = vec![true; 42];
    let maps = f.model.sample_in_scene(&posed, &params, 8, seed, &present).unwrap();
    for (k, m) in maps.iter().enumerate() {
        assert!(touching(m) >= min, "map {k} has {} contact vertices", touching(m));
    }
}
