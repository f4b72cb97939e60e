//! The synthetic dataset on real furniture (`assets/furniture`) through the public interface:
//! sitters on real seats with their buttocks on the seat and their backs at the backrest,
//! liers on real beds with their hips on the mattress and their heads towards the pillows, held-out
//! pieces kept out of training, and furniture folders that cannot be read refused by name.

use glam::Vec3;
use posa::body::{Body, DefaultBody};
use posa::scene::labels::class_id;
use posa::synth::{
    FAMILIES, Furniture, Generated, Generator, LAYOUTS, PieceUse, Region, SynthError,
    SynthSettings, VertexSelection,
};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn body() -> &'static DefaultBody {
    static BODY: OnceLock<DefaultBody> = OnceLock::new();
    BODY.get_or_init(|| DefaultBody::bundled().unwrap())
}

fn furniture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/furniture")
}

/// A generator of one family only, every sample that real furniture suits on a real piece.
fn generator(family: &str, seed: u64) -> Generator<'static> {
    let mut settings = SynthSettings { samples: 16, seed, real_share: 1.0, ..Default::default() };
    for (k, w) in settings.family_weights.iter_mut() {
        *w = if k == family { 1.0 } else { 0.0 };
    }
    let furniture =
        Furniture::load(&furniture_dir(), &settings.real_held_out, settings.sign_voxel).unwrap();
    Generator::new(body(), VertexSelection::every(16, body().vertex_count()), settings)
        .unwrap()
        .with_furniture(furniture)
        .unwrap()
}

fn class(name: &str) -> u8 {
    class_id(name).unwrap()
}

/// The selected vertices of `regions` in contact with one of `classes`.
fn touching(g: &Generator, s: &Generated, regions: &[Region], classes: &[u8]) -> usize {
    let r = g.selected_regions();
    let f = &s.sample.features;
    (0..r.len())
        .filter(|&i| f.contact[i] && regions.contains(&r[i]) && classes.contains(&f.class[i]))
        .count()
}

/// The centroids of the scene's triangles of class `c`.
fn centroids(s: &Generated, c: u8) -> Vec<Vec3> {
    let sc = &s.scene;
    (0..sc.triangles.len())
        .filter(|&t| sc.triangle_label(t) == c)
        .map(|t| sc.triangles[t].iter().map(|&i| sc.vertices[i as usize]).sum::<Vec3>() / 3.0)
        .collect()
}

#[test]
fn sitters_on_real_seats_rest_their_buttocks_on_the_seat_and_reclined_ones_lean_back() {
    let g = generator("sitting", 11);
    let seats = [class("chair"), class("sofa"), class("stool"), class("seating"), class("toilet")];
    let seats = [seats.as_slice(), &[class("cushion")]].concat();
    let mut reclined = 0;
    for i in 0..16 {
        let s = g.sample(i).unwrap();
        let layout = LAYOUTS[s.sample.layout as usize].name;
        assert!(layout.starts_with("sit_real"), "sample {i}: layout {layout}");
        assert_eq!(FAMILIES[s.sample.family as usize], "sitting");
        let on_seat = touching(&g, &s, &Region::SEAT, &seats);
        assert!(on_seat >= 3, "sample {i}: {on_seat} seat vertices on the seat");
        let deepest = s.sample.features.distance.iter().copied().fold(f32::INFINITY, f32::min);
        assert!(deepest > -0.05, "sample {i}: a vertex {deepest} m inside");
        // a seat, not the floor and not a backrest's top: the pelvis is at sitting height
        let pelvis = s.posed.body_joints[0];
        assert!((0.3..1.2).contains(&pelvis.y), "sample {i}: pelvis at {} m", pelvis.y);
        // a reclined sitter leans on the backrest
        let variant = &g.variants()[s.sample.variant as usize];
        if variant.name.contains("reclined") {
            let back = touching(&g, &s, &[Region::TorsoBack], &seats);
            assert!(back >= 2, "sample {i}: {back} back vertices on the backrest");
            reclined += 1;
        }
    }
    assert!(reclined >= 2, "{reclined} of 16 sitters are reclined");
}

#[test]
fn liers_on_real_beds_rest_their_hips_on_the_mattress_with_the_head_at_the_pillows() {
    let g = generator("lying", 5);
    let (bed, cushion) = (class("bed"), class("cushion"));
    let mut with_pillows = 0;
    for i in 0..8 {
        let s = g.sample(i).unwrap();
        let layout = LAYOUTS[s.sample.layout as usize].name;
        assert!(layout.starts_with("lie_real"), "sample {i}: layout {layout}");
        let hips = touching(&g, &s, &[Region::Buttocks, Region::Thigh], &[bed, cushion]);
        assert!(hips >= 1, "sample {i}: the hips touch no bed");
        assert!(touching(&g, &s, &Region::TRUNK, &[bed, cushion]) >= 3, "sample {i}");
        let pillows = centroids(&s, cushion);
        if pillows.is_empty() {
            continue;
        }
        with_pillows += 1;
        let dist = |p: Vec3| pillows.iter().map(|c| c.distance(p)).fold(f32::INFINITY, f32::min);
        let (head, pelvis) = (s.posed.body_joints[15], s.posed.body_joints[0]);
        assert!(
            dist(head) + 0.15 < dist(pelvis),
            "sample {i}: head {:.2} m from the pillows, pelvis {:.2} m",
            dist(head),
            dist(pelvis)
        );
    }
    assert!(with_pillows >= 6, "{with_pillows} of 8 beds have pillows (by name or by shape)");
}

#[test]
fn held_out_pieces_make_the_unseen_layouts_only() {
    let settings = SynthSettings::default();
    let f = Furniture::load(&furniture_dir(), &settings.real_held_out, 0.05).unwrap();
    for usage in [PieceUse::Seat, PieceUse::Bed] {
        let (train, held) = (f.pool(usage, false, false), f.pool(usage, true, false));
        assert!(!train.is_empty() && !held.is_empty(), "{usage:?}");
        for i in train {
            assert!(!f.pieces[i].id.starts_with("kenney_"), "{}", f.pieces[i].id);
        }
        for i in held {
            assert!(f.pieces[i].id.starts_with("kenney_"), "{}", f.pieces[i].id);
        }
    }
    // beds know their head end; seats with a backrest face away from it
    for p in &f.pieces {
        match p.usage {
            PieceUse::Bed => assert!(p.head.is_some() && p.mattress.is_some(), "{}", p.id),
            PieceUse::Seat => {
                if let Some(d) = p.faces {
                    assert!((d.length() - 1.0).abs() < 1e-5, "{}", p.id);
                }
            }
        }
    }
    let g = generator("lying", 3);
    for i in 0..40 {
        let s = g.sample(i).unwrap();
        let l = &LAYOUTS[s.sample.layout as usize];
        assert_eq!(
            s.sample.split == 1,
            l.held_out || g.variants()[s.sample.variant as usize].held_out
        );
    }
}

#[test]
fn a_furniture_folder_that_cannot_be_read_is_refused_by_name() {
    let dir = std::env::temp_dir().join(format!("posa_furniture_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let err = |dir: &Path| match Furniture::load(dir, &[], 0.05) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("{} was read", dir.display()),
    };
    let e = err(&dir);
    assert!(e.contains("manifest.json"), "{e}");
    std::fs::write(dir.join("manifest.json"), "{\"pieces\": [").unwrap();
    let e = err(&dir);
    assert!(e.contains("manifest.json"), "{e}");
    let piece = r#"{"pieces": [{"id": "a", "file": "missing.glb", "category": "sofa", "backrest_side": "-z"}]}"#;
    std::fs::write(dir.join("manifest.json"), piece).unwrap();
    let e = err(&dir);
    assert!(e.contains("missing.glb"), "{e}");
    let bed = r#"{"pieces": [{"id": "b", "file": "b.glb", "category": "bed"}]}"#;
    std::fs::write(dir.join("manifest.json"), bed).unwrap();
    let e = err(&dir);
    assert!(e.contains("head_end"), "{e}");
    let none = r#"{"pieces": [{"id": "t", "file": "t.glb", "category": "table"}]}"#;
    std::fs::write(dir.join("manifest.json"), none).unwrap();
    let e = err(&dir);
    assert!(e.contains("no seat or bed"), "{e}");
    // a real layout without furniture is a settings error, never a panic
    assert!(matches!(
        Generator::new(
            body(),
            VertexSelection::every(16, body().vertex_count()),
            SynthSettings { real_share: 1.0, ..Default::default() }
        )
        .map(|g| g.sample(0).map(|_| ())),
        Ok(Ok(())) | Err(SynthError::Settings(_))
    ));
    std::fs::remove_dir_all(&dir).ok();
}
