//! The same seed gives the same maps and the same placement on every x86-64 CPU with AVX2 and
//! FMA (x86-64-v3, what gemm's f32 kernels and the field's batched query use; no dependency
//! dispatches to AVX-512). The digests below are of the exact bits; a CPU that gives others
//! (or an arithmetic change in the decoder, the energy or the search) fails here.
//!
//! Older x86-64 CPUs run gemm's SSE kernels, whose sums differ in the last bits: there the
//! placements agree within the tolerances the other tests assert, and this test says so and
//! checks nothing.

use posa::body::Body;
use posa::model::infer::Precision;
use posa::place::{Outcome, Placer, PopulateSettings, Request, World, place_one};
use posa::pose::PoseLibrary;

mod common;
use common::room::{body, model, room};

/// FNV-1a over the bits of `values`.
fn digest(values: impl IntoIterator<Item = f32>) -> u64 {
    values
        .into_iter()
        .flat_map(f32::to_le_bytes)
        .fold(0xCBF2_9CE4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01B3))
}

/// Whether this CPU runs the arithmetic the digests were taken with.
fn pinned_cpu() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        let v3 = std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma");
        if !v3 {
            eprintln!(
                "this CPU has no AVX2 and FMA: its sums differ in the last bits, not checked"
            );
        }
        v3
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        eprintln!("not an x86-64 CPU: not checked");
        false
    }
}

fn request(pose: &str) -> Request {
    let params = PoseLibrary::bundled().unwrap().get(pose).unwrap().to_params();
    Request { name: pose.into(), params }
}

#[test]
fn the_sampled_maps_of_a_seed_are_the_same_bits_on_every_avx2_cpu() {
    let mut m = model().clone();
    m.set_precision(Precision::Exact);
    let mut got = Vec::new();
    for pose in ["stand_arms_down", "sit_upright", "lie_back"] {
        let r = request(pose);
        let posed = body().pose(&r.params).unwrap();
        let maps = m.sample(&posed, &r.params, 4, 7).unwrap();
        let d =
            digest(maps.iter().flat_map(|s| s.contact.iter().chain(&s.class_log_prob).copied()));
        got.push((pose, d));
    }
    eprintln!("map digests: {got:x?}");
    if !pinned_cpu() {
        return;
    }
    let want = [
        ("stand_arms_down", 0x0354_3d40_cf77_4c3cu64),
        ("sit_upright", 0x6cc3_ec3a_8c8e_d9fb),
        ("lie_back", 0x82e2_e537_fab5_84ae),
    ];
    assert_eq!(got, want, "the maps' bits differ from the pinned ones");
}

#[test]
fn a_placement_of_a_seed_is_the_same_bits_on_every_avx2_cpu() {
    let r = room();
    let world = World { scene: &r.scene, bvh: &r.bvh, sdf: &r.sdf };
    let mut m = model().clone();
    m.set_precision(Precision::Exact);
    let s = PopulateSettings::default();
    let mut got = Vec::new();
    for pose in ["sit_upright", "lie_back"] {
        let o = place_one(
            &Placer { world, body: body(), model: &m, settings: &s },
            &request(pose),
            &[],
            3,
            &|_| true,
        )
        .unwrap();
        let Outcome::Placed(p) = o else { panic!("{pose} not placed") };
        let t = p.params.transl;
        let g = p.params.global_orient;
        eprintln!("{pose}: translation {t:?} orient {g:?} energy {}", p.terms.total());
        got.push((pose, digest([t.x, t.y, t.z, g.x, g.y, g.z, p.terms.total()])));
    }
    eprintln!("placement digests: {got:x?}");
    if !pinned_cpu() {
        return;
    }
    let want = [("sit_upright", 0x5d8a_b1ad_cd3b_7e0au64), ("lie_back", 0xb6f0_14e2_9619_fb00)];
    assert_eq!(got, want, "the placements' bits differ from the pinned ones");
}
