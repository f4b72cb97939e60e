//! The signed distance field on test rooms the tests build: closed furniture (some faces
//! flipped), a single-sheet table top, an open-backed sofa against a wall, inside a closed room
//! shell; plus the sampler's gradient.

use glam::Vec3;
use posa::bvh::TriangleBvh;
use posa::scene::{ImportOptions, Scene};
use posa::sdf::{Sdf, SdfSettings};
use std::fmt::Write;

struct Obj {
    text: String,
    n: usize,
}

impl Obj {
    fn new() -> Self {
        Self { text: String::new(), n: 0 }
    }
    fn quad(&mut self, c: [Vec3; 4], flip: bool) {
        for p in c {
            let _ = writeln!(self.text, "v {} {} {}", p.x, p.y, p.z);
        }
        let b = self.n + 1;
        if flip {
            let _ = writeln!(self.text, "f {} {} {}\nf {} {} {}", b, b + 2, b + 1, b, b + 3, b + 2);
        } else {
            let _ = writeln!(self.text, "f {} {} {}\nf {} {} {}", b, b + 1, b + 2, b, b + 2, b + 3);
        }
        self.n += 4;
    }
    /// A box's faces; `skip` leaves faces out (0..6: -x +x -y +y -z +z), `flip` flips some.
    fn boxed(&mut self, name: &str, lo: Vec3, hi: Vec3, skip: &[usize], flip: &[usize]) {
        let _ = writeln!(self.text, "o {name}");
        let v = |x: f32, y: f32, z: f32| Vec3::new(x, y, z);
        let faces = [
            [v(lo.x, lo.y, lo.z), v(lo.x, lo.y, hi.z), v(lo.x, hi.y, hi.z), v(lo.x, hi.y, lo.z)],
            [v(hi.x, lo.y, lo.z), v(hi.x, hi.y, lo.z), v(hi.x, hi.y, hi.z), v(hi.x, lo.y, hi.z)],
            [v(lo.x, lo.y, lo.z), v(hi.x, lo.y, lo.z), v(hi.x, lo.y, hi.z), v(lo.x, lo.y, hi.z)],
            [v(lo.x, hi.y, lo.z), v(lo.x, hi.y, hi.z), v(hi.x, hi.y, hi.z), v(hi.x, hi.y, lo.z)],
            [v(lo.x, lo.y, lo.z), v(lo.x, hi.y, lo.z), v(hi.x, hi.y, lo.z), v(hi.x, lo.y, lo.z)],
            [v(lo.x, lo.y, hi.z), v(hi.x, lo.y, hi.z), v(hi.x, hi.y, hi.z), v(lo.x, hi.y, hi.z)],
        ];
        for (k, f) in faces.into_iter().enumerate() {
            if !skip.contains(&k) {
                self.quad(f, flip.contains(&k));
            }
        }
    }
}

const ROOM: Vec3 = Vec3::new(4.0, 2.5, 3.0);
const CABINET: (Vec3, Vec3) = (Vec3::new(0.5, 0.0, 0.3), Vec3::new(1.3, 0.9, 0.8));
const BED: (Vec3, Vec3) = (Vec3::new(0.3, 0.0, 1.2), Vec3::new(1.9, 0.5, 2.8));
const SOFA: (Vec3, Vec3) = (Vec3::new(2.4, 0.0, 2.5), Vec3::new(3.8, 0.8, 2.995));
const TABLE_Y: f32 = 0.75;

fn test_room(dir: &std::path::Path) -> Scene {
    let mut o = Obj::new();
    // the room shell, closed (ceiling included), faces flipped inwards or not: it must not matter
    o.boxed("room_wall", Vec3::ZERO, ROOM, &[2, 3], &[0, 5]);
    o.boxed("floor", Vec3::ZERO, Vec3::new(ROOM.x, 0.0, ROOM.z), &[0, 1, 3, 4, 5], &[]);
    o.boxed("ceiling", Vec3::new(0.0, ROOM.y, 0.0), ROOM, &[0, 1, 2, 4, 5], &[]);
    o.boxed("cabinet", CABINET.0, CABINET.1, &[], &[]);
    o.boxed("bed", BED.0, BED.1, &[], &[1, 3, 4]); // some faces flipped
    o.boxed("sofa", SOFA.0, SOFA.1, &[5], &[]); // open back, flush against the wall at z = 3
    let _ = writeln!(o.text, "o table_top");
    o.quad(
        [
            Vec3::new(2.0, TABLE_Y, 1.0),
            Vec3::new(3.0, TABLE_Y, 1.0),
            Vec3::new(3.0, TABLE_Y, 2.0),
            Vec3::new(2.0, TABLE_Y, 2.0),
        ],
        false,
    );
    let p = dir.join("test_room.obj");
    std::fs::write(&p, &o.text).unwrap();
    Scene::import(&p, &ImportOptions::default()).unwrap()
}

/// The test room's field at a voxel size, with the folder that holds the room's files.
fn room_field(voxel: f32) -> (tempfile::TempDir, Sdf) {
    let dir = tempfile::tempdir().unwrap();
    let scene = test_room(dir.path());
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let settings = SdfSettings { voxel, ..Default::default() };
    let sdf = Sdf::build(&scene, &bvh, settings, &|_| true).unwrap();
    (dir, sdf)
}

fn inside_box(p: Vec3, b: (Vec3, Vec3)) -> bool {
    p.cmpgt(b.0).all() && p.cmplt(b.1).all()
}

/// What a point really is: enclosed furniture, or beyond the room's walls, is inside.
fn truly_inside(p: Vec3) -> bool {
    !inside_box(p, (Vec3::ZERO, ROOM))
        || inside_box(p, CABINET)
        || inside_box(p, BED)
        || inside_box(p, (SOFA.0, Vec3::new(SOFA.1.x, SOFA.1.y, ROOM.z)))
}

#[test]
fn signs_are_right_in_a_room() {
    let dir = tempfile::tempdir().unwrap();
    let scene = test_room(dir.path());
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let settings = SdfSettings { voxel: 0.04, ..Default::default() };
    let sdf = Sdf::build(&scene, &bvh, settings, &|_| true).unwrap();
    let (mut checked, mut wrong) = (0usize, 0usize);
    for z in 0..sdf.dims.z {
        for y in 0..sdf.dims.y {
            for x in 0..sdf.dims.x {
                let p = sdf.point(x, y, z);
                let d = bvh.nearest(p, f32::INFINITY).unwrap().distance;
                if d <= sdf.voxel + settings.sheet_thickness {
                    continue;
                }
                checked += 1;
                let v = sdf.value_at(x, y, z).unwrap();
                if (v < 0.0) != truly_inside(p) {
                    wrong += 1;
                }
                let sheet = d - 0.5 * settings.sheet_thickness;
                assert!(
                    (v.abs() - d).abs() < 1e-4 || (v - sheet).abs() < 1e-4,
                    "the value is the exact distance, less half a sheet's thickness near sheets"
                );
            }
        }
    }
    let right = 1.0 - wrong as f64 / checked as f64;
    assert!(checked > 100_000, "{checked}");
    assert!(right >= 0.999, "sign right for {:.4}% of {checked} points", right * 100.0);
    // the room's air is free, the furniture solid
    assert!(sdf.value(Vec3::new(2.0, 1.5, 1.5)) > 0.5);
    assert!(sdf.value(Vec3::new(0.9, 0.45, 0.55)) < -0.2, "inside the cabinet");
    assert!(sdf.value(Vec3::new(1.1, 0.25, 2.0)) < -0.2, "inside the bed with flipped faces");
    assert!(sdf.value(Vec3::new(3.1, 0.4, 2.8)) < -0.15, "inside the open-backed sofa");
    let frac = sdf.inside_fraction();
    assert!((0.05..0.6).contains(&frac), "{frac}");
}

#[test]
fn nothing_passes_through_a_single_sheet_table_top() {
    let (_dir, sdf) = room_field(0.02);
    for (x, z) in [(2.5, 1.5), (2.1, 1.9), (2.9, 1.1)] {
        assert!(sdf.value(Vec3::new(x, TABLE_Y - 0.01, z)) < 0.0, "1 cm under the top at {x},{z}");
        assert!(sdf.value(Vec3::new(x, TABLE_Y + 0.01, z)) < 0.0, "1 cm over the top");
        assert!(sdf.value(Vec3::new(x, TABLE_Y + 0.1, z)) > 0.05, "free 10 cm above");
    }
    // labels come from the nearest surface
    let table = posa::scene::labels::class_id("table").unwrap();
    assert_eq!(sdf.label(Vec3::new(2.5, TABLE_Y + 0.03, 1.5)), table);
    let floor = posa::scene::labels::class_id("floor").unwrap();
    assert_eq!(sdf.label(Vec3::new(3.0, 0.03, 0.5)), floor);
}

#[test]
fn gradient_matches_finite_differences_and_borders_clamp() {
    let (_dir, sdf) = room_field(0.05);
    let e = 1e-3;
    for p in [Vec3::new(2.013, 1.27, 1.61), Vec3::new(0.71, 0.33, 2.07), Vec3::new(3.3, 1.9, 0.4)] {
        let (_, g) = sdf.value_and_gradient(p);
        let fd = Vec3::new(
            sdf.value(p + Vec3::X * e) - sdf.value(p - Vec3::X * e),
            sdf.value(p + Vec3::Y * e) - sdf.value(p - Vec3::Y * e),
            sdf.value(p + Vec3::Z * e) - sdf.value(p - Vec3::Z * e),
        ) / (2.0 * e);
        assert!((g - fd).length() < 1e-2, "{g} vs {fd}");
    }
    // far outside the grid the value is the border's, finite
    let v = sdf.value(Vec3::splat(1e6));
    assert!(v.is_finite());
    assert_eq!(v, sdf.value(sdf.point(sdf.dims.x - 1, sdf.dims.y - 1, sdf.dims.z - 1)));
}

#[test]
fn the_batched_query_equals_the_one_point_query_bit_for_bit() {
    let (_dir, sdf) = room_field(0.05);
    // inside, on cell faces and grid points, on and beyond every border, and a count that is
    // not a multiple of the batch width
    let mut points: Vec<Vec3> = (0..1001)
        .map(|i| {
            let f = i as f32;
            Vec3::new(
                (f * 0.618_034) % 5.0 - 0.5,
                (f * 0.414_213) % 3.6 - 0.5,
                (f * 0.732_05) % 4.0 - 0.5,
            )
        })
        .collect();
    points.extend((0..40).map(|i| sdf.point(i % 7, i % 5, i % 3)));
    points.extend([
        Vec3::splat(1e6),
        Vec3::splat(-1e6),
        sdf.point(sdf.dims.x - 1, 0, sdf.dims.z - 1),
        Vec3::new(f32::NAN, 1.0, 1.0),
        Vec3::new(1.0, f32::INFINITY, f32::NEG_INFINITY),
    ]);
    let batched = sdf.values_and_gradients(&points);
    assert_eq!(batched.len(), points.len());
    assert!(batched[batched.len() - 2].0.is_nan(), "a NaN point reads NaN, not a number");
    for (p, (v, g)) in points.iter().zip(&batched) {
        let (v1, g1) = sdf.value_and_gradient(*p);
        assert_eq!(
            (v.to_bits(), g.to_array().map(f32::to_bits)),
            (v1.to_bits(), g1.to_array().map(f32::to_bits)),
            "at {p}"
        );
    }
    // a buffer is reused: cleared, not appended to
    let mut out = vec![(9.0, Vec3::ONE); 3];
    sdf.values_and_gradients_into(&points[..5], &mut out);
    assert_eq!(out, batched[..5]);
    // the values alone into a caller's buffer (a candidate's score): the same bits, and what
    // lies beyond the points is left alone
    let mut values = vec![7.0f32; points.len() + 1];
    sdf.values_into(&points, &mut values[..points.len()]);
    for (p, (v, (v1, _))) in points.iter().zip(values.iter().zip(&batched)) {
        assert_eq!(v.to_bits(), v1.to_bits(), "at {p}");
        assert_eq!(v.to_bits(), sdf.value(*p).to_bits(), "at {p}");
    }
    assert_eq!(values[points.len()], 7.0);
}

#[test]
fn builds_can_be_cancelled_and_bad_settings_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scene = test_room(dir.path());
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let r = Sdf::build(&scene, &bvh, SdfSettings::default(), &|f| f < 0.2);
    assert!(matches!(r, Err(posa::sdf::SdfError::Cancelled)));
    let r =
        Sdf::build(&scene, &bvh, SdfSettings { voxel: f32::NAN, ..Default::default() }, &|_| true);
    assert!(r.unwrap_err().to_string().contains("voxel"));
    let r =
        Sdf::build(&scene, &bvh, SdfSettings { voxel: 0.0005, ..Default::default() }, &|_| true);
    assert!(r.unwrap_err().to_string().contains("larger voxel"));
}

#[test]
fn the_cache_returns_the_same_field_and_rebuilds_when_anything_changes() {
    use posa::sdf::cache::{CacheOutcome, build_cached};
    let dir = tempfile::tempdir().unwrap();
    let mut scene = test_room(dir.path());
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let settings = SdfSettings { voxel: 0.05, ..Default::default() };
    let (a, first) = build_cached(&scene, &bvh, settings, &|_| true).unwrap();
    let CacheOutcome::Built(path) = first else { panic!("{first:?}") };
    assert_eq!(path, dir.path().join("test_room.obj.sdf.npz"));
    let (b, second) = build_cached(&scene, &bvh, settings, &|_| true).unwrap();
    assert_eq!(second, CacheOutcome::Hit(path.clone()));
    assert_eq!(
        (a.values(), a.labels, a.dims, a.origin),
        (b.values(), b.labels.clone(), b.dims, b.origin)
    );
    // other settings, a relabelled part, or a corrupt file: built again
    let coarser = SdfSettings { voxel: 0.06, ..settings };
    assert!(matches!(
        build_cached(&scene, &bvh, coarser, &|_| true).unwrap().1,
        CacheOutcome::Built(_)
    ));
    // relabelling a part hits the cache with the new labels; making a part floor rebuilds
    let door = posa::scene::labels::class_id("door").unwrap();
    let part = (0..scene.parts.len()).find(|&p| scene.parts[p].label != 2).unwrap();
    scene.set_part_label(part, door).unwrap();
    let (relabelled, outcome) = build_cached(&scene, &bvh, coarser, &|_| true).unwrap();
    assert!(matches!(outcome, CacheOutcome::Hit(_)), "{outcome:?}");
    let fresh = Sdf::build(&scene, &bvh, coarser, &|_| true).unwrap();
    assert_eq!(relabelled.labels, fresh.labels);
    assert!(relabelled.labels.contains(&door));
    scene.set_part_label(part, 2).unwrap();
    assert!(matches!(
        build_cached(&scene, &bvh, coarser, &|_| true).unwrap().1,
        CacheOutcome::Built(_)
    ));
    std::fs::write(&path, b"garbage").unwrap();
    let (c, third) = build_cached(&scene, &bvh, coarser, &|_| true).unwrap();
    assert!(matches!(third, CacheOutcome::Built(_)));
    assert!(c.values().iter().all(|v| v.is_finite()));
}

#[test]
fn relabelling_a_part_updates_the_label_grid_without_a_rebuild() {
    let dir = tempfile::tempdir().unwrap();
    let mut scene = test_room(dir.path());
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let settings = SdfSettings { voxel: 0.05, ..Default::default() };
    let mut sdf = Sdf::build(&scene, &bvh, settings, &|_| true).unwrap();
    let table = posa::scene::labels::class_id("table").unwrap();
    let desk = (0..scene.parts.len()).find(|&p| scene.parts[p].label == table).unwrap();
    let stool = posa::scene::labels::class_id("stool").unwrap();
    scene.set_part_label(desk, stool).unwrap();
    let before = sdf.values();
    sdf.relabel(&scene).unwrap();
    let fresh = Sdf::build(&scene, &bvh, settings, &|_| true).unwrap();
    assert_eq!(sdf.labels, fresh.labels, "the same labels as a fresh build");
    assert_eq!(sdf.values(), before, "distances untouched");
    assert!(!sdf.labels.contains(&table) || scene.parts.iter().any(|p| p.label == table));
    // a part that becomes floor changes distances: refused, with the reason
    scene.set_part_label(desk, 2).unwrap();
    let err = sdf.relabel(&scene).unwrap_err().to_string();
    assert!(err.contains("floor") && err.contains("rebuilt"), "{err}");
}

#[test]
fn a_field_made_from_values_interpolates_them_on_every_grid_shape() {
    for d in [[1, 1, 1], [1, 3, 2], [4, 1, 5], [2, 2, 2], [7, 6, 5], [10, 4, 1]] {
        let dims = glam::UVec3::from_array(d);
        let n = (d[0] * d[1] * d[2]) as usize;
        let values: Vec<f32> = (0..n).map(|i| ((i * 7919) % 101) as f32 * 0.01 - 0.5).collect();
        let origin = Vec3::new(0.5, -0.2, 1.0);
        let voxel = 0.1;
        let sdf =
            Sdf::new(origin, voxel, dims, &values, vec![3; n], SdfSettings::default()).unwrap();
        assert_eq!(sdf.values(), values);
        assert_eq!(sdf.len(), n);
        assert_eq!(sdf.value_at(d[0] - 1, d[1] - 1, d[2] - 1), values.last().copied());
        assert_eq!(sdf.value_at(d[0], 0, 0), None);
        // the trilinear interpolation of the flat grid, clamped to its borders, written out
        let at = |p: [i64; 3]| {
            let q: [usize; 3] = std::array::from_fn(|a| p[a].clamp(0, d[a] as i64 - 1) as usize);
            values[q[0] + d[0] as usize * (q[1] + d[1] as usize * q[2])] as f64
        };
        let expected = |p: Vec3| {
            let g: [f64; 3] = std::array::from_fn(|a| {
                (((p[a] - origin[a]) / voxel) as f64).clamp(0.0, (d[a] - 1) as f64)
            });
            let c: [i64; 3] =
                std::array::from_fn(|a| (g[a].floor() as i64).min(d[a] as i64 - 2).max(0));
            let mut v = 0.0;
            for k in 0..8 {
                let o = [k & 1, (k >> 1) & 1, (k >> 2) & 1];
                let w: f64 = (0..3)
                    .map(|a| {
                        let f = g[a] - c[a] as f64;
                        if o[a] == 1 { f } else { 1.0 - f }
                    })
                    .product();
                v += w * at([c[0] + o[0], c[1] + o[1], c[2] + o[2]]);
            }
            v
        };
        let points: Vec<Vec3> = (0..500)
            .map(|i| {
                let f = i as f32;
                origin
                    + Vec3::new(
                        (f * 0.618_034) % 1.2 - 0.1,
                        (f * 0.414_213) % 0.8 - 0.1,
                        (f * 0.732_05) % 0.7 - 0.1,
                    )
            })
            .collect();
        let batched = sdf.values_and_gradients(&points);
        for (p, (v, _)) in points.iter().zip(&batched) {
            assert!(
                (*v as f64 - expected(*p)).abs() < 1e-5,
                "{d:?} at {p}: {v} vs {}",
                expected(*p)
            );
        }
    }
    let dims = glam::UVec3::new(2, 2, 2);
    assert!(matches!(
        Sdf::new(Vec3::ZERO, 0.1, dims, &[0.0; 7], vec![0; 8], SdfSettings::default()),
        Err(posa::sdf::SdfError::Shape { what: "values", len: 7, .. })
    ));
    assert!(matches!(
        Sdf::new(Vec3::ZERO, 0.1, dims, &[0.0; 8], vec![0; 9], SdfSettings::default()),
        Err(posa::sdf::SdfError::Shape { what: "labels", len: 9, .. })
    ));
    // refused before anything is allocated or read
    let huge = glam::UVec3::new(100_000, 100_000, 100);
    assert!(matches!(
        Sdf::new(Vec3::ZERO, 0.1, huge, &[], Vec::new(), SdfSettings::default()),
        Err(posa::sdf::SdfError::TooLarge { points: 1_000_000_000_000, .. })
    ));
}

/// The share of grid points of the room's air (inside the walls, off the floor and the
/// ceiling, outside `solids`) whose distance is negative, at heights `ys`.
fn inside_share_of_air(sdf: &Sdf, ys: &[f32], solids: &[(Vec3, Vec3)]) -> f32 {
    let (mut inside, mut all) = (0usize, 0usize);
    for &y in ys {
        for i in 1..40 {
            for k in 1..30 {
                let p = Vec3::new(i as f32 * 0.1, y, k as f32 * 0.1);
                if solids
                    .iter()
                    .any(|(lo, hi)| p.cmpge(*lo - 0.05).all() && p.cmple(*hi + 0.05).all())
                {
                    continue;
                }
                all += 1;
                inside += usize::from(sdf.value(p) < 0.0);
            }
        }
    }
    inside as f32 / all.max(1) as f32
}

#[test]
fn a_ceiling_named_like_the_floor_keeps_the_air_outside() {
    let dir = tempfile::tempdir().unwrap();
    let heights = [0.3, 1.0, 1.6, 2.1, 2.35];
    // a real exporter's room: floor and ceiling both named like the floor, one part each, and
    // walls; a cabinet in it
    let mut o = Obj::new();
    o.boxed("room_1_walls", Vec3::ZERO, ROOM, &[2, 3], &[0]);
    o.boxed("room_1_floor", Vec3::ZERO, Vec3::new(ROOM.x, 0.0, ROOM.z), &[0, 1, 3, 4, 5], &[]);
    o.boxed("room_1_floor", Vec3::new(0.0, ROOM.y, 0.0), ROOM, &[0, 1, 2, 4, 5], &[]);
    o.boxed("cabinet", CABINET.0, CABINET.1, &[], &[]);
    let p = dir.path().join("named_like_floor.obj");
    std::fs::write(&p, &o.text).unwrap();
    let scene = Scene::import(&p, &ImportOptions::default()).unwrap();
    let floor = posa::scene::labels::class_id("floor").unwrap();
    let ceiling = posa::scene::labels::class_id("ceiling").unwrap();
    let labels: Vec<u8> = scene.parts.iter().map(|p| p.label).collect();
    assert_eq!(labels.iter().filter(|&&l| l == floor).count(), 1, "{labels:?}");
    assert_eq!(labels.iter().filter(|&&l| l == ceiling).count(), 1, "{labels:?}");
    assert!(
        scene.warnings.iter().any(|w| w.contains("room_1_floor") && w.contains("ceiling")),
        "{:?}",
        scene.warnings
    );
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let settings = SdfSettings { voxel: 0.05, ..SdfSettings::default() };
    let sdf = Sdf::build(&scene, &bvh, settings, &|_| true).unwrap();
    let share = inside_share_of_air(&sdf, &heights, &[CABINET]);
    assert!(share < 0.01, "{:.1}% of the room's air is inside", 100.0 * share);
    assert!(sdf.value(Vec3::new(2.0, 2.1, 1.5)) > 0.3, "the air under the ceiling is outside");
    assert!(sdf.value(Vec3::new(0.9, 0.45, 0.55)) < 0.0, "the cabinet is still inside");
    assert!(sdf.value(Vec3::new(2.0, 0.01, 1.5)).abs() < 0.02, "the floor is still the ground");

    // the floor and the ceiling in one part named like the floor: the part stays floor (half of
    // it is floor), and the sign rule takes none of its top for ground
    let mut o = Obj::new();
    o.boxed("room_1_walls", Vec3::ZERO, ROOM, &[2, 3], &[0]);
    o.boxed("room_1_floor", Vec3::ZERO, ROOM, &[0, 1, 4, 5], &[3]);
    o.boxed("cabinet", CABINET.0, CABINET.1, &[], &[]);
    let p = dir.path().join("one_part.obj");
    std::fs::write(&p, &o.text).unwrap();
    let scene = Scene::import(&p, &ImportOptions::default()).unwrap();
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let sdf = Sdf::build(&scene, &bvh, settings, &|_| true).unwrap();
    let share = inside_share_of_air(&sdf, &heights, &[CABINET]);
    assert!(share < 0.01, "{:.1}% of the room's air is inside", 100.0 * share);
    assert!(sdf.value(Vec3::new(2.0, 0.01, 1.5)).abs() < 0.02, "the floor is still the ground");
}
