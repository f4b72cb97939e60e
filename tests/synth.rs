//! The synthetic interaction dataset through the public interface: reproducible, contacts that
//! make sense per family, a split by whole variants and layouts, a reader that round-trips and
//! refuses broken datasets with errors naming the file and the field, and real frames imported
//! into the same format.

use glam::Vec3;
use posa::body::{Body, BodyParams, DefaultBody, canonical_frame, place_on_ground};
use posa::bvh::TriangleBvh;
use posa::pose::PoseLibrary;
use posa::scene::labels::{CLASSES, LabelMap, class_id};
use posa::scene::{ImportOptions, Scene};
use posa::sdf::{Sdf, SdfSettings};
use posa::synth::{
    Dataset, FAMILIES, Frame, Generated, Generator, LAYOUTS, Region, Sample, SynthError,
    SynthSettings, VertexSelection, body_regions, import_frames, read_frames,
};
use std::path::Path;
use std::sync::OnceLock;

fn body() -> &'static DefaultBody {
    static BODY: OnceLock<DefaultBody> = OnceLock::new();
    BODY.get_or_init(|| DefaultBody::bundled().unwrap())
}

/// A test selection: every 16th vertex (857 of 13718, about the model's level).
fn selection() -> VertexSelection {
    VertexSelection::every(16, body().vertex_count())
}

fn settings(samples: usize, seed: u64) -> SynthSettings {
    SynthSettings { samples, seed, shard_size: 16, ..Default::default() }
}

fn generator(seed: u64) -> Generator<'static> {
    Generator::new(body(), selection(), settings(64, seed)).unwrap()
}

fn class(name: &str) -> u8 {
    class_id(name).unwrap()
}

/// Selected vertices of `regions` in contact with one of `classes`.
fn touching(g: &Generator, s: &Sample, regions: &[Region], classes: &[u8]) -> usize {
    let r = g.selected_regions();
    (0..r.len())
        .filter(|&i| {
            s.features.contact[i]
                && regions.contains(&r[i])
                && classes.contains(&s.features.class[i])
        })
        .count()
}

/// The first `n` samples of a family among the first indices.
fn samples_of(g: &Generator, family: &str, n: usize) -> Vec<Generated> {
    let mut out = Vec::new();
    for i in 0..2000 {
        let s = g.sample(i).unwrap();
        if FAMILIES[s.sample.family as usize] == family {
            out.push(s);
            if out.len() == n {
                break;
            }
        }
    }
    assert_eq!(out.len(), n, "{family}");
    out
}

fn arrays(d: &Dataset) -> (Vec<f32>, Vec<u8>, Vec<u8>, Vec<f32>) {
    (d.vertices.clone(), d.contact.clone(), d.class.clone(), d.distance.clone())
}

#[test]
fn the_same_seed_gives_the_same_bytes_whatever_the_threads_and_another_seed_does_not() {
    let dir = tempfile::tempdir().unwrap();
    let run = |threads: usize, seed: u64, name: &str| {
        let out = dir.path().join(name);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            posa::synth::generate(body(), selection(), settings(40, seed), &out, &|_| true)
        })
        .unwrap();
        out
    };
    let a = run(1, 7, "a");
    let b = run(2, 7, "b");
    let c = run(2, 8, "c");
    let (da, db, dc) = (
        Dataset::open_with_distance(&a).unwrap(),
        Dataset::open_with_distance(&b).unwrap(),
        Dataset::open_with_distance(&c).unwrap(),
    );
    assert_eq!(da.len(), 40);
    let (fa, fb) = (arrays(&da), arrays(&db));
    assert!(fa.0.iter().zip(&fb.0).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(fa.3.iter().zip(&fb.3).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert_eq!((&fa.1, &fa.2), (&fb.1, &fb.2));
    for shard in &da.manifest.shards {
        let x = std::fs::read(a.join(&shard.file)).unwrap();
        let y = std::fs::read(b.join(&shard.file)).unwrap();
        assert!(x == y, "{} differs between 1 and 2 threads", shard.file);
    }
    assert_ne!(fa.0, arrays(&dc).0, "another seed, other samples");
    assert_ne!(da.family, dc.family);
}

#[test]
fn sitting_bodies_rest_on_a_seat_with_their_buttocks_and_on_the_floor_with_their_feet() {
    let g = generator(1);
    let seats = ["chair", "stool", "sofa", "bed", "toilet", "seating"].map(class);
    let mut kinds = std::collections::BTreeSet::new();
    for s in samples_of(&g, "sitting", 24) {
        let layout = LAYOUTS[s.sample.layout as usize].name;
        assert!(
            touching(&g, &s.sample, &Region::SEAT, &seats) >= 3,
            "{layout}: the buttocks and thighs touch no seat"
        );
        assert!(touching(&g, &s.sample, &[Region::Foot], &[class("floor")]) >= 1, "{layout}");
        // the seat's class is the layout's
        let touched: Vec<&str> = s
            .sample
            .features
            .class
            .iter()
            .filter(|c| seats.contains(c))
            .map(|c| CLASSES[*c as usize])
            .collect();
        let want = match layout {
            "sit_chair" | "sit_armchair" => "chair",
            "sit_stool" => "stool",
            "sit_sofa" => "sofa",
            "sit_bed_edge" => "bed",
            "sit_toilet" => "toilet",
            _ => "seating",
        };
        assert!(touched.contains(&want), "{layout}: {touched:?}");
        kinds.insert(layout);
        // the body stands on the floor at y = 0 (within the 2 cm jitter and the 3 cm bound)
        let low = s.posed.vertices.iter().map(|v| v.y).fold(f32::MAX, f32::min);
        assert!((-0.05..0.03).contains(&low), "{layout}: lowest vertex at {low}");
    }
    assert!(kinds.len() >= 4, "{kinds:?}");
}

#[test]
fn standing_bodies_have_their_feet_on_the_floor_and_no_head_contact() {
    let g = generator(2);
    for s in samples_of(&g, "standing", 16).iter().chain(&samples_of(&g, "walking", 6)) {
        assert!(touching(&g, &s.sample, &[Region::Foot], &[class("floor")]) >= 1);
        let all: Vec<u8> = (1..42).collect();
        assert_eq!(touching(&g, &s.sample, &[Region::Head], &all), 0);
        let layout = LAYOUTS[s.sample.layout as usize].name;
        let touched: std::collections::BTreeSet<&str> = s
            .sample
            .features
            .class
            .iter()
            .filter(|c| **c != 0)
            .map(|c| CLASSES[*c as usize])
            .collect();
        // distractors stay out of reach: a floor-only layout touches the floor alone
        if matches!(layout, "stand_floor" | "stand_rug" | "walk_floor" | "walk_rug") {
            assert_eq!(touched, ["floor"].into_iter().collect(), "{layout}");
        }
        // the canonical frame: pelvis at the origin, upright
        let frame = canonical_frame(s.sample.params.global_orient, s.posed.body_joints[0]);
        let head = frame.transform_point3(s.posed.body_joints[15]);
        assert!(head.y > 0.4 && head.x.abs() < 0.25 && head.z.abs() < 0.25, "{head}");
    }
}

#[test]
fn lying_on_the_back_rests_the_back_on_a_bed_sofa_or_floor() {
    let g = generator(3);
    let supports = ["bed", "sofa", "floor"].map(class);
    let mut backs = 0;
    for s in samples_of(&g, "lying", 30) {
        let variant = &g.variants()[s.sample.variant as usize];
        assert!(touching(&g, &s.sample, &Region::TRUNK, &supports) >= 3, "{}", variant.name);
        if variant.name == "lie_back" {
            backs += 1;
            assert!(touching(&g, &s.sample, &[Region::TorsoBack], &supports) >= 3);
            assert_eq!(touching(&g, &s.sample, &[Region::TorsoFront], &supports), 0);
        }
        // lying stays lying in the canonical frame: the head is level with the pelvis
        let v = &s.sample.vertices;
        let height = v.iter().map(|p| p.y).fold(f32::MIN, f32::max)
            - v.iter().map(|p| p.y).fold(f32::MAX, f32::min);
        assert!(height < 0.9, "{}: {height} m high", variant.name);
    }
    assert!(backs > 0, "no lie_back among the samples");
}

#[test]
fn leaning_reaching_kneeling_and_floor_sitting_touch_what_they_should() {
    let g = generator(4);
    for s in samples_of(&g, "leaning", 8) {
        let back = ["wall", "door", "cabinet"].map(class);
        assert!(touching(&g, &s.sample, &Region::BACK, &back) >= 2);
    }
    for s in samples_of(&g, "reaching", 8) {
        let under = ["table", "counter", "wall"].map(class);
        assert!(touching(&g, &s.sample, &[Region::Hand], &under) >= 1);
    }
    for s in samples_of(&g, "kneeling", 6) {
        assert!(touching(&g, &s.sample, &[Region::Shin], &[class("floor")]) >= 2);
    }
    for s in samples_of(&g, "sitting_floor", 6) {
        let seat = [Region::Buttocks, Region::Thigh];
        assert!(touching(&g, &s.sample, &seat, &[class("floor")]) >= 2);
    }
}

#[test]
fn scenes_are_labelled_by_their_part_names_and_features_follow_the_rules() {
    let g = generator(5);
    let labels = LabelMap::bundled();
    for i in 0..40 {
        let s = g.sample(i).unwrap();
        for p in &s.scene.parts {
            assert_eq!(labels.classify_name(&p.name).map(|c| c.0), Some(p.label), "{}", p.name);
        }
        let f = &s.sample.features;
        for k in 0..f.contact.len() {
            assert_eq!(f.contact[k], f.distance[k] < 0.05);
            if !f.contact[k] {
                assert_eq!(f.class[k], 0);
            }
            // supports sink by 2 cm at most; nothing is deeper than the 3 cm bound
            assert!(f.distance[k] > -0.05, "sample {i}: {}", f.distance[k]);
        }
        // the stored parameters reproduce the stored vertices
        let posed = body().pose(&s.sample.params).unwrap();
        let frame = canonical_frame(s.sample.params.global_orient, posed.body_joints[0]);
        for (k, &vi) in g.selection().indices.iter().enumerate() {
            let v = frame.transform_point3(posed.vertices[vi as usize]);
            assert!((v - s.sample.vertices[k]).length() < 1e-4);
        }
        assert!(s.sample.vertices.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn the_split_holds_out_whole_variants_and_layouts() {
    let dir = tempfile::tempdir().unwrap();
    let mut s = settings(300, 11);
    s.held_out_fraction = 0.25;
    let stats = posa::synth::generate(body(), selection(), s, dir.path(), &|_| true).unwrap();
    let d = Dataset::open(dir.path()).unwrap();
    let m = &d.manifest;
    assert_eq!((m.train, m.held_out), (stats.train, stats.held_out));
    assert!(m.held_out > 30 && m.train > 150, "{} {}", m.train, m.held_out);
    let mut held_variants = std::collections::BTreeSet::new();
    let mut held_layouts = std::collections::BTreeSet::new();
    for i in 0..d.len() {
        let v = &m.variants[d.variant[i] as usize];
        let l = &m.layouts[d.layout[i] as usize];
        assert_eq!(d.split[i] == 1, v.held_out || l.held_out, "{} on {}", v.name, l.name);
        assert_eq!(v.family, m.families[d.family[i] as usize]);
        assert_eq!(l.family, v.family);
        if v.held_out {
            held_variants.insert(v.name.clone());
        }
        if l.held_out {
            held_layouts.insert(l.name.clone());
        }
    }
    assert!(held_variants.len() >= 3 && held_layouts.len() >= 3);
    // every family keeps training variants and layouts
    for f in FAMILIES {
        assert!(m.variants.iter().any(|v| v.family == f && !v.held_out), "{f}");
        assert!(m.layouts.iter().any(|l| l.family == f && !l.held_out), "{f}");
        let train =
            (0..d.len()).filter(|&i| m.families[d.family[i] as usize] == f && d.split[i] == 0);
        assert!(train.count() > 0, "{f} has no training samples");
    }
    assert!(m.split_rule.contains("held_out"));
}

#[test]
fn the_reader_round_trips_what_the_generator_made() {
    let dir = tempfile::tempdir().unwrap();
    let g = Generator::new(body(), selection(), settings(20, 9)).unwrap();
    g.write(dir.path(), &|_| true).unwrap();
    let d = Dataset::open_with_distance(dir.path()).unwrap();
    let v = g.selection().indices.len();
    assert_eq!((d.len(), d.vertex_count, d.manifest.shards.len()), (20, v, 2));
    assert_eq!(d.manifest.selection_hash, g.selection().hash());
    assert_eq!(d.manifest.body, "default");
    for i in [0usize, 7, 19] {
        let s = g.sample(i as u64).unwrap().sample;
        let flat: Vec<f32> = s.vertices.iter().flat_map(|p| p.to_array()).collect();
        assert_eq!(d.vertices_of(i), &flat[..]);
        let contact: Vec<u8> = s.features.contact.iter().map(|c| *c as u8).collect();
        assert_eq!(d.contact_of(i), &contact[..]);
        assert_eq!(d.class_of(i), &s.features.class[..]);
        assert_eq!(&d.distance[i * v..(i + 1) * v], &s.features.distance[..]);
        assert_eq!(
            (d.family[i], d.variant[i], d.layout[i], d.split[i]),
            (s.family, s.variant, s.layout, s.split)
        );
        assert_eq!(d.index[i], i as u64);
        let p = d.params_of(i);
        assert_eq!(
            (p.global_orient, p.transl, p.body_pose),
            (s.params.global_orient, s.params.transl, s.params.body_pose)
        );
        assert_eq!(p.betas, s.params.betas);
    }
    // writing again into the same folder replaces the dataset, leaving no stale shard
    let g2 = Generator::new(body(), selection(), settings(10, 9)).unwrap();
    g2.write(dir.path(), &|_| true).unwrap();
    assert_eq!(Dataset::open(dir.path()).unwrap().len(), 10);
    assert!(!dir.path().join("shard_0001.npz").exists());
    // cancelling stops with an error and writes no manifest
    let g3 = Generator::new(body(), selection(), settings(40, 9)).unwrap();
    let other = tempfile::tempdir().unwrap();
    assert!(matches!(g3.write(other.path(), &|_| false), Err(SynthError::Cancelled)));
    assert!(!other.path().join("manifest.json").exists());
}

/// A tiny dataset of real-looking samples with `tamper` applied to its samples first.
fn tiny_dataset(dir: &Path, tamper: impl Fn(&mut Sample)) {
    let g = generator(12);
    let mut samples: Vec<Sample> = (0..3).map(|i| g.sample(i).unwrap().sample).collect();
    for s in &mut samples {
        // as imported data has them: one variant per family, one layout
        s.variant = s.family as u16;
        s.layout = 0;
        tamper(s);
    }
    let imported = posa::synth::Imported {
        samples,
        families: FAMILIES.map(String::from).to_vec(),
        scene_name: "x".into(),
    };
    imported.write(dir, "default", g.selection(), 2, serde_json::Value::Null).unwrap();
}

fn open_err(dir: &Path) -> String {
    let e = Dataset::open(dir).unwrap_err().to_string();
    assert!(e.contains(&dir.display().to_string()), "the error names no file: {e}");
    e
}

#[test]
fn the_reader_refuses_broken_datasets_naming_the_file_and_field() {
    let base = tempfile::tempdir().unwrap();
    let dir = |n: &str| base.path().join(n);

    tiny_dataset(&dir("ok"), |_| {});
    assert_eq!(Dataset::open(&dir("ok")).unwrap().len(), 3);

    tiny_dataset(&dir("nan"), |s| s.vertices[5].y = f32::NAN);
    let e = open_err(&dir("nan"));
    assert!(
        e.contains("shard_0000.npz") && e.contains("vertices") && e.contains("non-finite"),
        "{e}"
    );

    tiny_dataset(&dir("class"), |s| {
        s.features.contact[3] = true;
        s.features.class[3] = 50;
    });
    let e = open_err(&dir("class"));
    assert!(e.contains("`class`") && e.contains("50"), "{e}");

    tiny_dataset(&dir("void"), |s| {
        s.features.contact[3] = false;
        s.features.class[3] = 3;
    });
    let e = open_err(&dir("void"));
    assert!(e.contains("`class`") && e.contains("without contact"), "{e}");

    // a manifest whose vertex count is not the shards'
    tiny_dataset(&dir("count"), |_| {});
    let path = dir("count").join("manifest.json");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let mut sel: Vec<u32> = serde_json::from_value(m["selection"].clone()).unwrap();
    sel.pop();
    let hash = VertexSelection::new(sel.clone(), None).hash();
    m["selection"] = serde_json::json!(sel);
    m["selection_hash"] = serde_json::json!(hash);
    m["vertex_count"] = serde_json::json!(sel.len());
    std::fs::write(&path, serde_json::to_string(&m).unwrap()).unwrap();
    let e = open_err(&dir("count"));
    assert!(e.contains("shard_0000.npz") && e.contains("vertices") && e.contains("shape"), "{e}");
    m["vertex_count"] = serde_json::json!(sel.len() + 1);
    std::fs::write(&path, serde_json::to_string(&m).unwrap()).unwrap();
    let e = open_err(&dir("count"));
    assert!(e.contains("manifest.json") && e.contains("vertex_count"), "{e}");

    // a truncated shard, a missing one, a garbage manifest
    tiny_dataset(&dir("cut"), |_| {});
    let shard = dir("cut").join("shard_0001.npz");
    let bytes = std::fs::read(&shard).unwrap();
    std::fs::write(&shard, &bytes[..bytes.len() / 2]).unwrap();
    let e = open_err(&dir("cut"));
    assert!(e.contains("shard_0001.npz"), "{e}");
    std::fs::remove_file(&shard).unwrap();
    assert!(open_err(&dir("cut")).contains("shard_0001.npz"));
    std::fs::write(dir("cut").join("manifest.json"), "{\"format\": 3").unwrap();
    assert!(open_err(&dir("cut")).contains("manifest.json"));
    let e = Dataset::open(&dir("nowhere")).unwrap_err().to_string();
    assert!(e.contains("nowhere") && e.contains("manifest"), "{e}");
}

#[test]
fn settings_and_selections_are_checked() {
    let bad = |s: SynthSettings| Generator::new(body(), selection(), s).err().unwrap().to_string();
    assert!(
        bad(SynthSettings { held_out_fraction: 1.5, ..Default::default() })
            .contains("held_out_fraction")
    );
    assert!(bad(SynthSettings { samples: 0, ..Default::default() }).contains("samples"));
    let mut w = SynthSettings::default();
    w.family_weights.insert("dancing".into(), 1.0);
    assert!(bad(w).contains("dancing"));
    let e = Generator::new(
        body(),
        VertexSelection::new(vec![0, 99999], None),
        SynthSettings::default(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("99999"), "{e}");
    assert!(VertexSelection::new(vec![1, 1], None).validate(10).is_err());
}

/// A box as OBJ text (vertices numbered from `base + 1`).
fn obj_box(name: &str, lo: Vec3, hi: Vec3, base: usize) -> String {
    let mut s = format!("o {name}\n");
    for i in 0..8 {
        let p = Vec3::new(
            if i & 1 != 0 { hi.x } else { lo.x },
            if i & 2 != 0 { hi.y } else { lo.y },
            if i & 4 != 0 { hi.z } else { lo.z },
        );
        s += &format!("v {} {} {}\n", p.x, p.y, p.z);
    }
    for f in [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]] {
        let [a, b, c, d] = f.map(|i| i + base + 1);
        s += &format!("f {a} {b} {c}\nf {a} {c} {d}\n");
    }
    s
}

#[test]
fn real_frames_import_into_the_same_format() {
    let dir = tempfile::tempdir().unwrap();
    let body = body();
    let regions = body_regions(body).unwrap();
    let pose = PoseLibrary::bundled().unwrap().get("sit_upright").unwrap().to_params();
    let (params, posed) = place_on_ground(body, &pose, Vec3::new(1.0, 0.0, 2.0), 0.4).unwrap();
    // a room: a floor and a chair seat whose top is at the buttocks, under the thighs
    let seat_pts: Vec<Vec3> =
        regions.vertices_in(&Region::SEAT).iter().map(|&i| posed.vertices[i]).collect();
    let low = seat_pts.iter().map(|v| v.y).fold(f32::MAX, f32::min);
    let pelvis = posed.body_joints[0];
    let seat_lo = Vec3::new(pelvis.x - 0.2, low - 0.05, pelvis.z - 0.2);
    let seat_hi = Vec3::new(pelvis.x + 0.2, low - 0.005, pelvis.z + 0.2);
    let obj = obj_box("floor", Vec3::new(-2.0, -0.2, -2.0), Vec3::new(4.0, 0.0, 5.0), 0)
        + &obj_box("chair_seat", seat_lo, seat_hi, 8);
    let scene_path = dir.path().join("room.obj");
    std::fs::write(&scene_path, obj).unwrap();
    let scene = Scene::import(&scene_path, &ImportOptions::default()).unwrap();
    // frames as JSON lines: the placed pose, and one held out
    let record = |p: &BodyParams, split: &str| {
        serde_json::json!({
            "betas": p.betas, "global_orient": p.global_orient, "transl": p.transl,
            "body_pose": p.body_pose, "family": "sitting", "split": split,
        })
        .to_string()
    };
    let frames_path = dir.path().join("frames.jsonl");
    std::fs::write(
        &frames_path,
        format!("# two frames\n{}\n\n{}\n", record(&params, "train"), record(&params, "held_out")),
    )
    .unwrap();
    let frames: Vec<Frame> = read_frames(&frames_path).unwrap();
    assert_eq!(frames.len(), 2);
    assert!(frames[1].held_out);
    let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
    let sdf = Sdf::build(&scene, &bvh, SdfSettings::default(), &|_| true).unwrap();
    let sel = selection();
    let imported = import_frames(body, &sel, &frames, &scene, &bvh, &sdf, &|_| true).unwrap();
    let s = &imported.samples[0];
    let r: Vec<Region> = sel.indices.iter().map(|&i| regions.region[i as usize]).collect();
    let count = |rs: &[Region], c: &str| {
        (0..r.len())
            .filter(|&i| {
                s.features.contact[i] && rs.contains(&r[i]) && s.features.class[i] == class(c)
            })
            .count()
    };
    assert!(count(&Region::SEAT, "chair") >= 3, "the buttocks touch the chair");
    assert!(count(&[Region::Foot], "floor") >= 1, "the feet touch the floor");
    assert_eq!(count(&[Region::Head], "floor") + count(&[Region::Head], "chair"), 0);
    let out = dir.path().join("real");
    let m = imported
        .write(&out, body.name(), &sel, 1, serde_json::json!({ "source": "test" }))
        .unwrap();
    assert_eq!((m.samples, m.train, m.held_out, m.shards.len()), (2, 1, 1, 2));
    let d = Dataset::open(&out).unwrap();
    assert_eq!(d.manifest.families, ["sitting"]);
    assert_eq!(d.manifest.layouts[0].name, "room");
    let flat: Vec<f32> = s.vertices.iter().flat_map(|p| p.to_array()).collect();
    assert_eq!(d.vertices_of(0), &flat[..]);
    assert_eq!(d.split, [0, 1]);

    // a bad line is named by file and line
    std::fs::write(
        &frames_path,
        format!("{}\n{{\"global_orient\": [0,0,0]}}\n", record(&params, "train")),
    )
    .unwrap();
    let e = read_frames(&frames_path).unwrap_err().to_string();
    assert!(e.contains("frames.jsonl:2") && e.contains("transl"), "{e}");
    std::fs::write(&frames_path, record(&params, "test")).unwrap();
    let e = read_frames(&frames_path).unwrap_err().to_string();
    assert!(e.contains("frames.jsonl:1") && e.contains("split"), "{e}");
    std::fs::write(&frames_path, record(&params, "train").replace("\"family\"", "\"famliy\""))
        .unwrap();
    assert!(read_frames(&frames_path).unwrap_err().to_string().contains("famliy"));
}
