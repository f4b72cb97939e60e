//! The plausibility and diversity metrics (REFERENCE.md §6) on hand-made inputs with known
//! scores.

use posa::place::metrics::{
    Diversity, MetricsError, Plausibility, contact, diversity, non_collision,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

#[test]
fn non_collision_is_the_free_fraction_or_one_without_penetration() {
    assert_eq!(non_collision(&[0.1, 0.2, 0.3]), 1.0);
    // a vertex exactly on a surface costs nothing while nothing penetrates
    assert_eq!(non_collision(&[0.1, 0.0, 0.3]), 1.0);
    assert_eq!(non_collision(&[-0.1, 0.2, 0.3, 0.0]), 0.5);
    assert_eq!(non_collision(&[-0.1, -0.2]), 0.0);
    assert_eq!(non_collision(&[-0.5, 1.0, 2.0, 3.0]), 0.75);
    assert_eq!(non_collision(&[]), 1.0);
    // NaN is neither free nor penetrating
    assert_eq!(non_collision(&[f32::NAN, 0.5]), 1.0);
    assert_eq!(non_collision(&[f32::NAN, 0.5, -0.5, 0.5]), 0.5);
}

#[test]
fn contact_is_one_when_any_vertex_touches() {
    assert_eq!(contact(&[0.1, 0.2]), 0.0);
    assert_eq!(contact(&[0.1, 0.0]), 1.0);
    assert_eq!(contact(&[-0.3, 0.5]), 1.0);
    assert_eq!(contact(&[]), 0.0);
    assert_eq!(contact(&[f32::NAN]), 0.0);
}

#[test]
fn plausibility_averages_over_samples() {
    let samples = vec![
        vec![0.0, 0.1, 0.2, 0.3],  // touching, free: 1, 1
        vec![-0.1, 0.1, 0.2, 0.3], // penetrating: 0.75, 1
        vec![0.5, 0.6],            // floating: 1, 0
        vec![-0.2, -0.1],          // buried: 0, 1
    ];
    let p = Plausibility::from_distances(&samples);
    assert_eq!(p.samples, 4);
    assert!((p.non_collision - (1.0 + 0.75 + 1.0 + 0.0) / 4.0).abs() < 1e-6, "{p:?}");
    assert!((p.contact - 0.75).abs() < 1e-6, "{p:?}");
    assert_eq!(Plausibility::mean(&[(1.0, 1.0), (0.5, 0.0)]).non_collision, 0.75);
    let none = Plausibility::from_distances::<Vec<f32>>(&[]);
    assert_eq!((none.samples, none.non_collision, none.contact), (0, 0.0, 0.0));
}

fn check_valid(d: &Diversity, n: usize) {
    assert_eq!(d.cluster_sizes.len(), d.k);
    assert_eq!(d.cluster_sizes.iter().sum::<usize>(), n);
    assert!(d.entropy >= 0.0 && d.entropy <= (d.k as f32).ln() + 1e-5, "{d:?}");
    assert!(d.mean_distance.is_finite() && d.mean_distance >= 0.0);
}

/// `per` samples around each of `clusters` centres 10 apart, jittered by `spread`.
fn clustered(clusters: usize, per: usize, dim: usize, spread: f32, seed: u64) -> Vec<Vec<f32>> {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut out = Vec::new();
    for c in 0..clusters {
        for _ in 0..per {
            let mut x: Vec<f32> = (0..dim).map(|_| spread * (rng.random::<f32>() - 0.5)).collect();
            x[c % dim] += 10.0 * (1 + c / dim) as f32;
            out.push(x);
        }
    }
    out
}

#[test]
fn twenty_separate_equal_clusters_give_ln_twenty() {
    let samples = clustered(20, 12, 8, 0.02, 1);
    for seed in [0, 1, 2, 3] {
        let d = diversity(&samples, 20, seed).unwrap();
        check_valid(&d, samples.len());
        assert!(d.converged);
        assert!(d.cluster_sizes.iter().all(|&s| s == 12), "{:?}", d.cluster_sizes);
        assert!((d.entropy - 20f32.ln()).abs() < 1e-5, "{}", d.entropy);
        // uniform in a cube of side 0.02 in 8 dimensions: about 0.016 from the centre
        assert!(d.mean_distance < 0.03, "{}", d.mean_distance);
    }
}

#[test]
fn a_small_case_by_hand() {
    let samples = vec![vec![0.0, 0.0], vec![0.0, 1.0], vec![10.0, 0.0], vec![10.0, 1.0]];
    let d = diversity(&samples, 2, 7).unwrap();
    let mut sizes = d.cluster_sizes.clone();
    sizes.sort();
    assert_eq!(sizes, vec![2, 2]);
    assert!((d.entropy - 2f32.ln()).abs() < 1e-6);
    assert!((d.mean_distance - 0.5).abs() < 1e-6);
    // one cluster: the centre is the mean (5, 0.5)
    let d = diversity(&samples, 1, 7).unwrap();
    assert_eq!(d.entropy, 0.0);
    let expected = (25.0f32 + 0.25).sqrt();
    assert!((d.mean_distance - expected).abs() < 1e-5, "{}", d.mean_distance);
}

#[test]
fn identical_samples_have_zero_entropy() {
    let samples = vec![vec![0.3, -1.0, 2.0]; 50];
    let d = diversity(&samples, 20, 5).unwrap();
    check_valid(&d, 50);
    assert_eq!(d.entropy, 0.0);
    assert!(d.entropy.is_sign_positive());
    assert_eq!(d.mean_distance, 0.0);
    assert_eq!(d.cluster_sizes.iter().filter(|&&s| s > 0).count(), 1);
}

#[test]
fn fewer_samples_than_clusters_make_one_cluster_each() {
    let samples = clustered(5, 1, 3, 0.0, 2);
    let d = diversity(&samples, 20, 0).unwrap();
    assert_eq!(d.k, 5);
    check_valid(&d, 5);
    assert!((d.entropy - 5f32.ln()).abs() < 1e-5);
    assert_eq!(d.mean_distance, 0.0);
}

#[test]
fn the_seed_decides_and_every_seed_is_valid() {
    // ambiguous data: uniform noise, no cluster structure
    let mut rng = StdRng::seed_from_u64(11);
    let samples: Vec<Vec<f32>> =
        (0..300).map(|_| (0..6).map(|_| rng.random::<f32>()).collect()).collect();
    let a = diversity(&samples, 20, 42).unwrap();
    let b = diversity(&samples, 20, 42).unwrap();
    assert_eq!(a, b);
    let mut differ = false;
    for seed in 0..5 {
        let c = diversity(&samples, 20, seed).unwrap();
        check_valid(&c, samples.len());
        // noise spreads over the clusters: entropy near ln 20 either way
        assert!(c.entropy > 2.7, "{}", c.entropy);
        differ |= c.cluster_sizes != a.cluster_sizes;
    }
    assert!(differ, "different seeds should find different partitions of noise");
}

#[test]
fn bad_input_is_an_error_naming_the_sample() {
    let mut samples = clustered(3, 4, 3, 0.1, 3);
    samples[7][2] = f32::NAN;
    assert_eq!(diversity(&samples, 2, 0), Err(MetricsError::NonFinite { sample: 7, index: 2 }));
    samples[7][2] = f32::INFINITY;
    assert_eq!(diversity(&samples, 2, 0), Err(MetricsError::NonFinite { sample: 7, index: 2 }));
    samples[7] = vec![1.0, 2.0];
    assert_eq!(
        diversity(&samples, 2, 0),
        Err(MetricsError::Dimension { sample: 7, found: 2, expected: 3 })
    );
    assert_eq!(diversity(&[], 20, 0), Err(MetricsError::NoSamples));
    assert_eq!(diversity(&[vec![1.0]], 0, 0), Err(MetricsError::ZeroClusters));
    let msg = MetricsError::NonFinite { sample: 7, index: 2 }.to_string();
    assert!(msg.contains("sample 7"), "{msg}");
    // empty vectors are fine (one point, repeated)
    let d = diversity(&[vec![], vec![]], 20, 0).unwrap();
    assert_eq!(d.entropy, 0.0);
}

#[test]
fn blobs_of_very_unequal_sizes_are_found_whatever_the_seed() {
    // three far blobs, one forty times the others: the kept run (least inertia) never splits
    // the big one to merge the small ones
    let mut rng = StdRng::seed_from_u64(3);
    let mut samples: Vec<Vec<f32>> = Vec::new();
    for (centre, count) in [(0.0f32, 200usize), (50.0, 5), (100.0, 5)] {
        for _ in 0..count {
            samples.push(vec![centre + rng.random::<f32>() * 4.0, rng.random::<f32>() * 4.0]);
        }
    }
    for seed in 0..20 {
        let d = diversity(&samples, 3, seed).unwrap();
        let mut sizes = d.cluster_sizes.clone();
        sizes.sort();
        assert_eq!(sizes, vec![5, 5, 200], "seed {seed}: {sizes:?}");
    }
}
