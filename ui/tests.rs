//! Tests of the editor through egui_kittest: the real app, rendered with wgpu on the software
//! adapter (Mesa's lavapipe here and in CI), driven with keys and its public actions while its
//! worker thread does the real work. Snapshots are in `tests/snapshots/`; `UPDATE_SNAPSHOTS=1`
//! rewrites them, thresholds are in `kittest.toml`.

use super::app::{App, BodyState, ColorMode, FieldState, Options};
use super::files::{Dialog, ScriptedPicker};
use eframe::egui;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use glam::Vec3;
use std::path::PathBuf;
use std::time::{Duration, Instant};

// the integration tests' helpers: a synthetic SMPL-X file of the real schema
#[path = "../tests/common/mod.rs"]
mod common;

fn harness(picker: ScriptedPicker, scene: Option<PathBuf>) -> Harness<'static, App> {
    harness_with(picker, scene, posa::project::SceneImport::default())
}

/// A harness whose scene is read with `import` (as `posa editor --up/--scale` give it).
fn harness_with(
    picker: ScriptedPicker,
    scene: Option<PathBuf>,
    import: posa::project::SceneImport,
) -> Harness<'static, App> {
    // the autosave of a test must not land in the user's state folder
    static STATE: std::sync::Once = std::sync::Once::new();
    STATE.call_once(|| {
        let state = std::env::temp_dir().join(format!("posa-ui-tests-{}", std::process::id()));
        // SAFETY: the first test to get here sets it once, before its harness (and so any
        // worker, wgpu or winit thread of this process) starts; nothing else writes the
        // environment.
        unsafe { std::env::set_var("POSA_STATE_DIR", &state) };
    });
    Harness::builder().with_size(egui::vec2(1280.0, 720.0)).wgpu().build_eframe(move |cc| {
        let mut app = App::new(
            cc,
            Options {
                scene,
                project: None,
                picker: Box::new(picker),
                offer_recovery: false,
                body_model: None,
                import,
                ..Options::default()
            },
        );
        app.show_timings = false;
        app.paint_background = true;
        app
    })
}

/// Steps the harness (real time passes, the worker works) until `done` or the timeout.
fn step_until(h: &mut Harness<'static, App>, what: &str, done: impl Fn(&App) -> bool) {
    let t0 = Instant::now();
    while !done(h.state()) {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "timed out waiting for {what}; messages: {:?}",
            h.state().messages.iter().map(|m| m.text.clone()).collect::<Vec<_>>()
        );
        h.step();
        std::thread::sleep(Duration::from_millis(15));
    }
    h.step();
}

fn sofa_seat(app: &App) -> Vec3 {
    app.part_top("sofa_seat_1").expect("the demo room has a sofa seat")
}

#[test]
fn place_a_body_let_it_settle_undo_redo_export_and_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    let export = dir.path().join("room.glb");
    let skinned = dir.path().join("room_skinned.glb");
    let project = dir.path().join("room.posa.json");
    let picker = ScriptedPicker::new([export.clone(), skinned.clone(), project.clone()]);
    let mut h = harness(picker, None);
    step_until(&mut h, "the demo room and its field", |a| {
        a.field == FieldState::Ready && a.scene.is_some()
    });

    // a part is found by its name, or by its class (the first part of it)
    let bed_part = {
        let scene = h.state().scene.clone().unwrap();
        let bed = posa::scene::labels::class_id("bed").unwrap();
        scene.parts.iter().find(|p| p.label == bed).map(|p| p.name.clone()).unwrap()
    };
    assert_ne!(bed_part, "bed");
    assert_eq!(h.state().part_top("bed"), h.state().part_top(&bed_part));
    assert!(h.state().part_top("bed").is_some());
    assert_eq!(h.state().part_top("no_such_part"), None);

    // a sitter dropped roughly onto the sofa settles onto it
    let seat = sofa_seat(h.state());
    let pose = h.state().library.poses().iter().position(|p| p.name == "sit_upright").unwrap();
    let start = seat + Vec3::new(0.15, 0.0, 0.1);
    let id = h.state_mut().add_body(pose, start, 0.0).expect("added");
    step_until(&mut h, "the refinement", |a| a.settled() && a.refinements >= 1);
    {
        let app = h.state();
        let v = &app.views[&id];
        assert_eq!(v.state, BodyState::Idle, "{:?}", v.state);
        let check = v.check.expect("refined");
        assert!(check.non_collision > 0.9, "non-collision {}", check.non_collision);
        assert!(
            v.touches.iter().any(|(c, _)| c == "sofa" || c == "cushion"),
            "touches {:?}",
            v.touches
        );
        assert!(v.contact.as_ref().is_some_and(|c| c.iter().any(|p| *p > 0.5)), "contact colours");
        // settled as a seated body settles: its energy is a few units (a perch on an armrest or
        // a body on the back cushions scores about 10 or more), the same within rounding on
        // every CPU
        let energy = v.terms.expect("refined").total();
        assert!(energy.is_finite() && energy < 6.0, "energy {energy}");
        // on the sofa it was dropped on, not on the stool in front of it: the seat part
        // nearest the pelvis is a sofa seat, and the sofa holds many vertices
        let pelvis = v.pivot + v.live.translation;
        let nearest = ["sofa_seat_1", "sofa_seat_2", "stool_top"]
            .into_iter()
            .min_by(|a, b| {
                let d = |p: &str| {
                    let t = app.part_top(p).expect(p);
                    Vec3::new(t.x - pelvis.x, 0.0, t.z - pelvis.z).length()
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap();
        assert!(nearest.starts_with("sofa_seat"), "pelvis {pelvis} nearest {nearest}");
        assert!(v.touches.iter().any(|(c, n)| c == "sofa" && *n >= 100), "{:?}", v.touches);
        assert!(app.dirty());
    }
    let placed = h.state().project.body(id).unwrap().params.clone();

    // undo takes the body away, redo brings the settled one back
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.step();
    assert!(h.state().project.body(id).is_none(), "undo removed the body");
    h.key_press_modifiers(egui::Modifiers::COMMAND | egui::Modifiers::SHIFT, egui::Key::Z);
    h.step();
    assert_eq!(h.state().project.body(id).map(|b| b.params.clone()), Some(placed.clone()));

    // R turns it and it settles again; one undo step brings back where it was
    h.state_mut().selected = Some(id);
    h.key_press(egui::Key::R);
    step_until(&mut h, "the refinement after the turn", |a| a.settled() && a.refinements >= 2);
    assert_ne!(h.state().project.body(id).unwrap().params, placed);
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.step();
    assert_eq!(h.state().project.body(id).unwrap().params, placed);
    step_until(&mut h, "colours after undo", |a| a.views[&id].contact.is_some());

    // export through the (scripted) dialog, then save the project
    h.state_mut().ask(Dialog::Export);
    step_until(&mut h, "the export", |_| export.exists());
    let exported = posa::export::read_exported(&export).unwrap();
    assert_eq!(exported.bodies().count(), 1);
    assert!(exported.scene_parts().count() > 10);
    // and with the person skinned: the rig in the file poses the same body
    h.state_mut().ask(Dialog::ExportSkinned);
    step_until(&mut h, "the skinned export", |_| skinned.exists());
    let rigged = posa::export::read_exported(&skinned).unwrap();
    let (plain, rigged) = (exported.bodies().next().unwrap(), rigged.bodies().next().unwrap());
    assert!(rigged.skinned && !plain.skinned);
    let worst = plain.positions.iter().zip(&rigged.positions).map(|(a, b)| a.distance(*b));
    let worst = worst.fold(0.0f32, f32::max);
    assert!(worst < 1e-4, "a skinned vertex is {worst} m from the plain export's");
    h.state_mut().save();
    h.step();
    assert!(project.exists() && !h.state().dirty());
    let reopened = posa::project::Project::load(&project).unwrap();
    assert_eq!(reopened.bodies.len(), 1);
    assert_eq!(reopened.bodies[0].params, placed);

    // the picture: the room with the sitter in contact colours
    h.state_mut().selected = None;
    h.state_mut().color_mode = ColorMode::Contact;
    h.state_mut().messages.clear();
    let app = h.state_mut();
    app.camera.target = seat;
    app.camera.distance = 3.0;
    app.camera.yaw = 0.3 + std::f32::consts::PI;
    app.camera.pitch = 0.4;
    h.step();
    h.step();
    h.snapshot("sitter_on_sofa");
}

/// The strip of sampled maps: K thumbnails (contact | class), different maps for one pose (the
/// model's latent is in use), and choosing one makes it the body's map, as one undo step.
#[test]
fn the_strip_shows_different_maps_and_one_can_be_chosen() {
    let mut h = harness(ScriptedPicker::new([]), None);
    step_until(&mut h, "the demo room and its field", |a| {
        a.field == FieldState::Ready && a.scene.is_some()
    });
    let pose = h.state().library.poses().iter().position(|p| p.name == "sit_upright").unwrap();
    let at = sofa_seat(h.state());
    let id = h.state_mut().add_body(pose, at, std::f32::consts::PI).expect("added");
    step_until(&mut h, "the refinement", |a| a.settled() && a.refinements >= 1);
    h.state_mut().strip_size = 6;
    h.state_mut().sample_strip(id);
    step_until(&mut h, "the strip", |a| a.views[&id].strip.len() == 6);
    let first = h.state().project.body(id).unwrap().map_seed;
    let (seeds, classes, halves) = {
        let strip = &h.state().views[&id].strip;
        let seeds: Vec<u64> = strip.iter().map(|(m, _)| m.seed).collect();
        let n = h.state().views[&id].vertices.len();
        for (m, _) in strip {
            assert_eq!((m.thumbnail.width(), m.thumbnail.height()), (240, 120));
            assert_eq!((m.contact.len(), m.class.len()), (n, n));
        }
        // the class of the vertices in contact, per map
        let classes: Vec<Vec<u8>> = strip
            .iter()
            .map(|(m, _)| {
                m.contact.iter().zip(&m.class).map(|(&p, &c)| if p > 0.5 { c } else { 0 }).collect()
            })
            .collect();
        let halves: Vec<Vec<u8>> = strip
            .iter()
            .map(|(m, _)| {
                image::GenericImageView::view(&m.thumbnail, 120, 0, 120, 120).to_image().into_raw()
            })
            .collect();
        (seeds, classes, halves)
    };
    assert_eq!(seeds[0], first, "the strip starts with the body's own map");
    // each map says what it touches (the thumbnails' hover text)
    for (m, _) in &h.state().views[&id].strip {
        assert!(m.summary.contains("floor"), "{}", m.summary);
    }
    use super::worker::contact_summary;
    assert_eq!(contact_summary(&[0.9, 0.9, 0.9, 0.1], &[10, 10, 2, 0]), "sofa 67%, floor 33%");
    assert_eq!(contact_summary(&[0.1, 0.2], &[10, 2]), "no contact");
    let mut distinct = seeds.clone();
    distinct.sort_unstable();
    distinct.dedup();
    assert_eq!(distinct.len(), 6, "{seeds:?}");
    // the share of the vertices in contact in either map whose class is not the same
    let apart = |a: &[u8], b: &[u8]| {
        let touching = a.iter().zip(b).filter(|(x, y)| **x != 0 || **y != 0).count();
        let other = a.iter().zip(b).filter(|(x, y)| x != y).count();
        other as f32 / touching.max(1) as f32
    };
    let shares: Vec<f32> = (1..6).map(|k| apart(&classes[k], &classes[0])).collect();
    // (a collapsed latent gives a few per cent; another seat class, a fifth to a third)
    let differ = shares.iter().filter(|s| **s > 0.15).count();
    assert!(differ >= 3, "maps whose classes differ from the first's: {shares:?}");
    let pictured = (1..6).filter(|&k| halves[k] != halves[0]).count();
    assert!(pictured >= 3, "only {pictured} class thumbnails differ");

    // choosing another map: the body uses it and settles again; undo goes back
    let other = seeds[1 + (0..5).find(|&k| shares[k] > 0.15).unwrap()];
    let refinements = h.state().refinements;
    h.state_mut().choose_map(id, other);
    assert_eq!(h.state().project.body(id).unwrap().map_seed, other);
    step_until(&mut h, "the refinement with the chosen map", |a| {
        a.settled() && a.refinements > refinements
    });
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.step();
    assert_eq!(h.state().project.body(id).unwrap().map_seed, first);
}

#[test]
fn a_panic_in_the_worker_is_reported_and_the_app_keeps_running() {
    let mut h = harness(ScriptedPicker::default(), None);
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready);
    h.state().worker.send(super::worker::Command::Panic);
    step_until(&mut h, "the panic report", |a| {
        a.messages.iter().any(|m| m.error && m.text.contains("panicked"))
    });
    // the worker still works after it
    let seat = sofa_seat(h.state());
    let pose = h.state().library.poses().iter().position(|p| p.name == "sit_upright").unwrap();
    h.state_mut().add_body(pose, seat, 0.0).unwrap();
    step_until(&mut h, "a refinement after the panic", |a| a.refinements >= 1);
}

/// A real textured room (OBJ + MTL with JPEG and PNG textures) opens with its textures, and
/// the picture shows them; coloured by class and back, the textures are the same ones.
#[test]
fn a_textured_room_is_drawn_with_its_textures() {
    let room = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/rooms/living_room.obj");
    let mut h = harness(ScriptedPicker::default(), Some(room));
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready && a.scene.is_some());
    let scene = h.state().scene.clone().unwrap();
    let textured = (0..scene.parts.len()).filter(|&p| scene.part_texture(p).is_some()).count();
    assert!(textured >= 3, "{textured} textured parts");
    assert!(!scene.warnings.iter().any(|w| w.contains("texture")), "{:?}", scene.warnings);
    use super::viewport::mesh::SceneColors;
    h.state_mut().set_scene_colors(SceneColors::Classes);
    h.step();
    h.state_mut().set_scene_colors(SceneColors::Materials);
    h.state_mut().messages.clear();
    h.state_mut().frame_selected();
    let app = h.state_mut();
    app.camera.yaw = 0.6;
    app.camera.pitch = 0.5;
    h.step();
    h.step();
    h.snapshot("textured_living_room");
}

#[test]
fn the_scale_and_up_axis_given_on_the_command_line_win_over_detection() {
    let ready = |a: &App| a.field == FieldState::Ready && a.scene.is_some();
    let mut plain = harness(ScriptedPicker::new([]), None);
    step_until(&mut plain, "the demo room", ready);
    let scene = plain.state().scene.clone().unwrap();
    let (lo, hi) = scene.bounds();
    assert!(scene.frame.scale_detected, "the demo room's scale is detected");
    let import = posa::project::SceneImport { up: None, scale: Some(0.5) };
    let mut half = harness_with(ScriptedPicker::new([]), None, import.clone());
    step_until(&mut half, "the demo room at half scale", ready);
    let scaled = half.state().scene.clone().unwrap();
    let (slo, shi) = scaled.bounds();
    assert_eq!(scaled.frame.scale, 0.5);
    assert!(!scaled.frame.scale_detected, "the given scale is not detected");
    assert!(((shi - slo) - (hi - lo) * 0.5).abs().max_element() < 1e-3, "half the size");
    assert_eq!(half.state().project.import, import, "the project keeps what was given");
}

/// The scene panel shows what was detected and reads the scene again in the units chosen
/// there, building the field again; undo reads it as before.
#[test]
fn the_scene_panel_sets_the_units_and_the_field_is_built_again() {
    let ready = |a: &App| a.field == FieldState::Ready && a.scene.is_some();
    let mut h = harness(ScriptedPicker::new([]), None);
    step_until(&mut h, "the demo room", ready);
    let (lo, hi) = h.state().scene.as_ref().unwrap().bounds();
    // the demo room is in metres, detected; its up axis too
    h.get_by_value("detect (metres)").click();
    h.run();
    h.get_by_label("feet").click();
    h.step();
    assert_eq!(h.state().project.import.scale, Some(0.3048));
    assert!(matches!(h.state().field, FieldState::Building(_)), "{:?}", h.state().field);
    step_until(&mut h, "the room in feet", |a| {
        ready(a) && a.scene.as_ref().is_some_and(|s| s.frame.scale == 0.3048)
    });
    let scene = h.state().scene.clone().unwrap();
    assert!(!scene.frame.scale_detected);
    let (flo, fhi) = scene.bounds();
    assert!(((fhi - flo) - (hi - lo) * 0.3048).abs().max_element() < 1e-3, "a third of the size");
    let _ = h.get_by_value("feet");
    // the up axis is chosen the same way
    h.get_by_value("detect (Y up)").click();
    h.run();
    h.get_by_label("Z up").click();
    h.step();
    assert_eq!(h.state().project.import.up, Some(posa::scene::UpAxis::Z));
    step_until(&mut h, "the room read z-up", |a| {
        ready(a) && a.scene.as_ref().is_some_and(|s| s.frame.up == posa::scene::UpAxis::Z)
    });
    // undo twice: detected again, and the field is built for it
    h.state_mut().undo();
    h.state_mut().undo();
    assert_eq!(h.state().project.import, posa::project::SceneImport::default());
    step_until(&mut h, "the room as detected", |a| {
        ready(a) && a.scene.as_ref().is_some_and(|s| s.frame.scale_detected && s.frame.up_detected)
    });
    let (ulo, uhi) = h.state().scene.as_ref().unwrap().bounds();
    assert!((ulo - lo).abs().max_element() < 1e-4 && (uhi - hi).abs().max_element() < 1e-4);
}

/// A project whose autosave is newer than its file (the editor was killed) opens with the
/// offer to recover it, which brings the unsaved body back.
#[test]
fn an_autosave_newer_than_its_project_is_offered_back() {
    let dir = tempfile::tempdir().unwrap();
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/demo_room.glb");
    let project = dir.path().join("room.posa.json");
    let mut doc = posa::project::Project::new(scene.clone());
    doc.save(&project).unwrap();
    std::thread::sleep(Duration::from_millis(1100));
    let library = posa::pose::PoseLibrary::bundled().unwrap();
    let pose = library.poses().iter().find(|p| p.name == "sit_upright").unwrap();
    doc.add_body("sitter", "sit_upright", pose.to_params(), 0);
    doc.save(&posa::project::autosave_path(Some(&project), &scene)).unwrap();
    let mut h =
        Harness::builder().with_size(egui::vec2(1280.0, 720.0)).wgpu().build_eframe(move |cc| {
            App::new(
                cc,
                Options {
                    project: Some(project),
                    picker: Box::new(ScriptedPicker::default()),
                    offer_recovery: true,
                    ..Options::default()
                },
            )
        });
    h.step();
    assert!(h.state().project.bodies.is_empty());
    let _ = h.get_by_label_contains("holds unsaved work: 1 person.");
    h.get_by_label("Recover").click();
    h.step();
    assert_eq!(h.state().project.bodies.len(), 1, "the body is back");
    assert!(h.state().recovery.is_none());
}

/// Where the system's file dialog cannot open (no portal, no zenity: it answers at once), the
/// editor says so and opens its own file browser, through which a scene is opened.
#[test]
fn the_in_app_file_browser_opens_a_scene_when_the_system_dialog_cannot() {
    let dir = tempfile::tempdir().unwrap();
    let room = dir.path().join("small_room.obj");
    std::fs::write(
        &room,
        "o floor\nv -2 0 -2\nv 2 0 -2\nv 2 0 2\nv -2 0 2\nf 1 3 2\nf 1 4 3\n\
         o stool\nv 0 0 0\nv 0.4 0 0\nv 0.4 0.45 0\nv 0 0.45 0\nf 5 6 7\nf 5 7 8\n",
    )
    .unwrap();
    std::fs::write(dir.path().join("notes.txt"), "not a scene").unwrap();
    let picker = super::files::NativePicker::with_native(std::sync::Arc::new(|_| None))
        .starting_in(dir.path());
    let mut h =
        Harness::builder().with_size(egui::vec2(1280.0, 720.0)).wgpu().build_eframe(move |cc| {
            App::new(
                cc,
                Options { picker: Box::new(picker), offer_recovery: false, ..Options::default() },
            )
        });
    step_until(&mut h, "the demo room", |a| a.field == FieldState::Ready);
    h.state_mut().ask(Dialog::OpenScene);
    step_until(&mut h, "the notice", |a| {
        a.messages.iter().any(|m| m.text.contains("own file browser"))
    });
    h.step();
    // the browser lists scenes only
    assert!(h.query_by_label_contains("notes.txt").is_none());
    h.get_by_label_contains("small_room.obj").click();
    h.step();
    h.get_by_label("Open").click();
    step_until(&mut h, "the chosen scene", |a| {
        a.scene.as_ref().is_some_and(|s| s.path.ends_with("small_room.obj"))
    });
    assert_eq!(h.state().project.scene, room);
}

#[test]
fn a_bad_scene_is_reported_in_the_ui() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.obj");
    std::fs::write(&bad, "v 0 0 0\nv 1 0 0\nf 1 2 9\n").unwrap();
    let mut h = harness(ScriptedPicker::default(), Some(bad.clone()));
    step_until(&mut h, "the error", |a| {
        a.messages.iter().any(|m| m.error && m.text.contains("broken.obj"))
    });
    assert!(h.state().scene.is_none());
    // dropping the demo room then opens it
    h.state_mut().open_scene(super::demo_room_path());
    step_until(&mut h, "the demo room", |a| a.field == FieldState::Ready && a.scene.is_some());
}

#[test]
fn relabelling_a_part_updates_the_scene_and_undo_restores_it() {
    let mut h = harness(ScriptedPicker::default(), None);
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready);
    let scene = h.state().scene.clone().unwrap();
    let part =
        scene.parts.iter().position(|p| p.name.to_ascii_lowercase().contains("stool")).unwrap();
    let before = scene.parts[part].label;
    let table = posa::scene::labels::class_id("table").unwrap();
    h.state_mut().set_part_class(part, table);
    step_until(&mut h, "the relabelled scene", |a| {
        a.scene.as_ref().unwrap().parts[part].label == table
    });
    assert_eq!(h.state().project.labels.len(), 1);
    h.state_mut().undo();
    step_until(&mut h, "the label restored", |a| {
        a.scene.as_ref().unwrap().parts[part].label == before
    });
    assert!(h.state().project.labels.is_empty());
}

#[test]
fn a_pose_dragged_from_the_library_lands_in_the_view_and_keys_edit_it() {
    let mut h = harness(ScriptedPicker::default(), None);
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready);
    let button = h.get_by_label("stand_arms_down").rect().center();
    let target = {
        let app = h.state();
        let floor = Vec3::new(1.2, 0.0, 3.2);
        let r = app.view_rect();
        let p = app
            .camera
            .project(floor, glam::Vec2::new(r.width(), r.height()))
            .expect("the floor spot is in view");
        egui::pos2(r.min.x + p.x, r.min.y + p.y)
    };
    h.drag_at(button);
    h.step();
    for k in 1..=6 {
        let t = k as f32 / 6.0;
        h.hover_at(button + (target - button) * t);
        h.step();
    }
    h.drop_at(target);
    h.step();
    assert_eq!(h.state().project.bodies.len(), 1, "the drop added a body");
    let id = h.state().project.bodies[0].id;
    assert_eq!(h.state().selected, Some(id));
    let dropped = h.state().views[&id].pivot;
    step_until(&mut h, "the body to settle", |a| a.settled() && a.refinements >= 1);
    let b = h.state().views[&id].vertices.iter().fold(Vec3::MAX, |l, v| l.min(*v));
    assert!(b.y.abs() < 0.05, "the stander rests on the floor (lowest point {})", b.y);
    let at = h.state().views[&id].pivot;
    // the local search covers 0.5 m around the drop point, the refinement 0.3 m more
    let moved = glam::Vec2::new(at.x - dropped.x, at.z - dropped.z).length();
    assert!(moved < 0.85, "stays near the drop point: {dropped} -> {at}");
    // Ctrl+D duplicates, Delete removes the selection, Ctrl+Z brings it back
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::D);
    h.step();
    assert_eq!(h.state().project.bodies.len(), 2);
    h.key_press(egui::Key::Delete);
    h.step();
    assert_eq!(h.state().project.bodies.len(), 1);
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.step();
    assert_eq!(h.state().project.bodies.len(), 2);
    // F1 opens the help with the shortcuts
    h.key_press(egui::Key::F1);
    h.step();
    assert!(h.state().show_help);
    let _ = h.get_by_label("Shortcuts");
}

#[test]
fn a_clothed_scan_follows_its_proxy_is_exported_instead_of_it_and_survives_a_model_switch() {
    let dir = tempfile::tempdir().unwrap();
    // a "scan": a box around the standing proxy as the library poses it
    let lib = posa::pose::PoseLibrary::bundled().unwrap();
    let body = posa::body::DefaultBody::bundled().unwrap();
    let posed = posa::body::Body::pose(&body, &lib.resolve("stand_arms_down").unwrap().to_params())
        .unwrap();
    let (lo, hi) =
        posed.vertices.iter().fold((Vec3::MAX, Vec3::MIN), |(l, h), v| (l.min(*v), h.max(*v)));
    let mut obj = String::new();
    for i in 0..8 {
        let c = |bit: usize, a: f32, b: f32| if i & bit == 0 { a - 0.02 } else { b + 0.02 };
        obj += &format!("v {} {} {}\n", c(1, lo.x, hi.x), c(2, lo.y, hi.y), c(4, lo.z, hi.z));
    }
    for f in [
        [1, 3, 2],
        [2, 3, 4],
        [5, 6, 7],
        [6, 8, 7],
        [1, 2, 5],
        [2, 6, 5],
        [3, 7, 4],
        [4, 7, 8],
        [1, 5, 3],
        [3, 5, 7],
        [2, 4, 6],
        [4, 8, 6],
    ] {
        obj += &format!("f {} {} {}\n", f[0], f[1], f[2]);
    }
    let scan_path = dir.path().join("coat.obj");
    std::fs::write(&scan_path, obj).unwrap();
    let export = dir.path().join("with_scan.glb");
    // a body model whose own frame has its pelvis 0.4 m lower than the default body's
    let smplx = dir.path().join("SMPLX_NEUTRAL.npz");
    common::smplx_like_default_body_at(&smplx, Vec3::new(0.0, -0.4, 0.0));
    let picker = ScriptedPicker::new([scan_path.clone(), export.clone(), smplx.clone()]);
    let mut h = harness(picker, None);
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready);
    h.state_mut().pose = lib.poses().iter().position(|p| p.name == "stand_arms_down").unwrap();
    h.state_mut().ask(Dialog::Scan);
    step_until(&mut h, "the scan's body", |a| a.project.bodies.iter().any(|b| b.scan.is_some()));
    step_until(&mut h, "the proxy to settle", |a| a.settled() && a.refinements >= 1);
    h.state_mut().ask(Dialog::Export);
    step_until(&mut h, "the export", |_| export.exists());
    let exported = posa::export::read_exported(&export).unwrap();
    let people: Vec<_> = exported.bodies().collect();
    assert_eq!(people.len(), 1);
    assert_eq!(people[0].vertex_count, 8, "the scan, not the proxy, is exported");
    // it moved with the proxy: the box still holds the placed body's pelvis
    let app = h.state();
    let v = app.views.values().next().unwrap();
    let (slo, shi) =
        people[0].positions.iter().fold((Vec3::MAX, Vec3::MIN), |(l, h), p| (l.min(*p), h.max(*p)));
    assert!(
        v.pivot.cmpgt(slo).all() && v.pivot.cmplt(shi).all(),
        "pelvis {} outside the scan {slo}..{shi}",
        v.pivot
    );
    assert!(slo.y.abs() < 0.06, "the scan stands on the floor: {}", slo.y);

    // where the proxy's pelvis is inside the scan as drawn, as a share of the scan's box
    let pelvis_in_scan = |app: &App| {
        let (pelvis, lo, hi) = pelvis_and_scan_box(app);
        ((pelvis - lo) / (hi - lo), lo.y)
    };
    let (before, _) = pelvis_in_scan(h.state());
    assert!(h.state().project.bodies[0].scan.as_ref().unwrap().anchor.is_some());
    // made of another body model, the proxy settles again and its scan stays on it
    let refinements = h.state().refinements;
    h.state_mut().ask(Dialog::BodyModel);
    step_until(&mut h, "the proxy of the other body model to settle", |a| {
        a.body.vertex_count() == 3485 && a.settled() && a.refinements > refinements
    });
    let (after, floor) = pelvis_in_scan(h.state());
    assert!(
        (after - before).abs().max_element() < 0.05,
        "the pelvis moved inside the scan from {before} to {after}"
    );
    assert!(floor.abs() < 0.06, "the scan stands on the floor: {floor}");
}

/// "Add clothed scan..." with a scan of a dressed person fits a proxy to it: the body takes
/// the scan's pose (a sitting scan sits), and the scan is drawn on the proxy.
#[test]
fn a_clothed_scan_gets_a_fitted_proxy_in_its_own_pose() {
    use posa::fit::scan_eval::dressed_set;
    let dir = tempfile::tempdir().unwrap();
    let body = posa::body::DefaultBody::bundled().unwrap();
    // the sixth case of seed 3 is a sitter in a jacket
    let case = dressed_set(&body, 6, 3).unwrap().remove(5);
    assert_eq!(case.family, "sitting");
    let scan_path = dir.path().join("sitter.glb");
    let mesh = posa::meshes::MeshExport {
        name: "sitter".into(),
        positions: case.vertices.clone(),
        triangles: case.triangles.clone(),
        colors: None,
        base_color: [0.7, 0.7, 0.7, 1.0],
        extras: None,
    };
    posa::export::write_populated(
        &scan_path,
        &posa::export::Populated {
            scene: None,
            bodies: &[mesh],
            body_textures: &[],
            body_skins: &[],
        },
    )
    .unwrap();
    let mut h = harness(ScriptedPicker::new([scan_path.clone()]), None);
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready);
    h.state_mut().ask(Dialog::Scan);
    step_until(&mut h, "the fitted proxy", |a| a.project.bodies.iter().any(|b| b.scan.is_some()));
    let b = h.state().project.bodies[0].clone();
    let binding = b.scan.clone().unwrap();
    assert!(binding.orient.is_some() && binding.anchor.is_some(), "{binding:?}");
    // the proxy is in the scan's pose: the knees bent as the truth's are
    let knee = posa::body::smplx_joint_index("left_knee").unwrap() - 1;
    let bend = |p: &posa::body::BodyParams| p.body_pose[knee].length();
    assert!(
        (bend(&b.params) - bend(&case.truth)).abs() < 0.35,
        "knee {} vs {}",
        bend(&b.params),
        bend(&case.truth)
    );
    assert!(h.state().messages.iter().any(|m| m.text.contains("a body fitted from")));
    step_until(&mut h, "the proxy to settle", |a| a.settled() && a.refinements >= 1);
    let (pelvis, lo, hi) = pelvis_and_scan_box(h.state());
    assert!(pelvis.cmpgt(lo).all() && pelvis.cmplt(hi).all(), "pelvis {pelvis} outside {lo}..{hi}");
}

/// The first body's pelvis as drawn and the box of its scan as drawn.
fn pelvis_and_scan_box(app: &App) -> (Vec3, Vec3, Vec3) {
    let id = app.project.bodies[0].id;
    let (scan, m) = app.scan_transform(id).expect("the scan is drawn");
    let v = &app.views[&id];
    let pelvis = App::body_transform(v).transform_point3(v.pivot);
    let (lo, hi) = scan
        .vertices
        .iter()
        .map(|p| m.transform_point3(*p))
        .fold((Vec3::MAX, Vec3::MIN), |(l, h), p| (l.min(p), h.max(p)));
    (pelvis, lo, hi)
}

#[test]
fn a_body_from_a_parameter_file_is_added_and_a_bad_file_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let lib = posa::pose::PoseLibrary::bundled().unwrap();
    let mut params = lib.resolve("sit_upright").unwrap().to_params();
    params.betas = vec![0.5, -0.3];
    let good = dir.path().join("fit.json");
    std::fs::write(&good, serde_json::to_string(&params).unwrap()).unwrap();
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"betas\": [1, 2").unwrap();
    let mut h = harness(ScriptedPicker::new([bad.clone(), good.clone()]), None);
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready);
    h.state_mut().ask(Dialog::Params);
    step_until(&mut h, "the error", |a| {
        a.messages.iter().any(|m| m.error && m.text.contains("bad.json"))
    });
    assert!(h.state().project.bodies.is_empty());
    h.state_mut().ask(Dialog::Params);
    step_until(&mut h, "the body", |a| !a.project.bodies.is_empty());
    let b = &h.state().project.bodies[0];
    assert_eq!(b.params.betas, params.betas);
    assert_eq!(b.params.body_pose, params.body_pose);
    step_until(&mut h, "it to settle", |a| a.settled() && a.refinements >= 1);
}

/// A user's SMPL-X model (synthetic here: SMPL-X is licensed) replaces the default body: the
/// body there is posed again on it and settles again, its contact colours are on its own
/// vertices, the export holds it, undo goes back to the default body, and a file that is not a
/// model is reported while the bodies stay as they are.
#[test]
fn an_smplx_body_model_replaces_the_default_body_and_undo_brings_it_back() {
    let dir = tempfile::tempdir().unwrap();
    let smplx = dir.path().join("SMPLX_NEUTRAL.npz");
    common::smplx_like_default_body(&smplx);
    let broken = dir.path().join("broken.npz");
    std::fs::write(&broken, b"not a model").unwrap();
    let export = dir.path().join("smplx.glb");
    let picker = ScriptedPicker::new([broken.clone(), smplx.clone(), export.clone()]);
    let mut h = harness(picker, None);
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready);
    let default_count = h.state().body.vertex_count();
    let seat = sofa_seat(h.state());
    let pose = h.state().library.poses().iter().position(|p| p.name == "sit_upright").unwrap();
    let id = h.state_mut().add_body(pose, seat + Vec3::new(0.1, 0.0, 0.05), 0.0).unwrap();
    step_until(&mut h, "the first refinement", |a| a.settled() && a.refinements >= 1);

    h.state_mut().ask(Dialog::BodyModel);
    step_until(&mut h, "the error", |a| {
        a.messages.iter().any(|m| m.error && m.text.contains("broken.npz"))
    });
    assert_eq!(h.state().body.vertex_count(), default_count);
    assert_eq!(h.state().project.body_model, None, "a file that did not load is not an edit");

    h.state_mut().ask(Dialog::BodyModel);
    step_until(&mut h, "the SMPL-X bodies to settle", |a| {
        a.body.vertex_count() == 3485 && a.settled() && a.refinements >= 2
    });
    {
        let app = h.state();
        assert_eq!(app.body_model().0, Some(smplx.as_path()));
        assert_eq!(app.project.body_model.as_deref(), Some(smplx.as_path()));
        let v = &app.views[&id];
        assert_eq!(v.vertices.len(), 3485);
        assert_eq!(v.state, BodyState::Idle, "{:?}", v.state);
        let contact = v.contact.as_ref().expect("contact colours");
        assert_eq!(contact.len(), 3485);
        assert!(contact.iter().any(|p| *p > 0.5));
        assert!(
            v.touches.iter().any(|(c, _)| c == "sofa" || c == "cushion"),
            "touches {:?}",
            v.touches
        );
    }
    h.state_mut().ask(Dialog::Export);
    step_until(&mut h, "the export", |_| export.exists());
    let exported = posa::export::read_exported(&export).unwrap();
    let people: Vec<_> = exported.bodies().collect();
    assert_eq!(people.len(), 1);
    assert_eq!(people[0].vertex_count, 3485, "the SMPL-X body is exported");

    // one undo step goes back to the default body
    h.state_mut().undo();
    step_until(&mut h, "the default body again", |a| {
        a.body.vertex_count() == default_count && a.views.contains_key(&id)
    });
    assert_eq!(h.state().project.body_model, None);
    assert_eq!(h.state().views[&id].vertices.len(), default_count);
    // redo brings the SMPL-X bodies back; "Default body" is an edit of its own
    h.state_mut().redo();
    step_until(&mut h, "the SMPL-X body again", |a| {
        a.body.vertex_count() == 3485 && a.views.get(&id).is_some_and(|v| v.vertices.len() == 3485)
    });
    h.state_mut().use_body_model(None);
    h.step();
    assert_eq!(h.state().body.vertex_count(), default_count);
    assert_eq!(h.state().project.body_model, None);
    h.state_mut().undo();
    step_until(&mut h, "the SMPL-X body after undoing the switch back", |a| {
        a.body.vertex_count() == 3485
    });
}

/// "Add body from motion capture...": the capture's middle frame comes in as a body (the CMU
/// climber sitting), the library then offers its frames, and "Add this frame" adds another
/// (frame 0, standing); a capture of no person is an error message, not a body.
#[test]
fn a_motion_capture_frame_becomes_a_body_and_other_frames_follow() {
    let file = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/mocap/cmu_01_08_two_frames.bvh"
    ));
    let dir = tempfile::tempdir().unwrap();
    let robot = dir.path().join("robot.bvh");
    std::fs::write(&robot, common::ROBOT_BVH).unwrap();
    let mut h = harness(ScriptedPicker::new([file, robot]), None);
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready);
    h.get_by_label("Add body from motion capture...").click();
    step_until(&mut h, "the capture's body", |a| !a.project.bodies.is_empty());
    let category = |a: &App, k: usize| {
        let posed = posa::body::Body::pose(&*a.body, &a.project.bodies[k].params).unwrap();
        posa::place::Category::of(&posed)
    };
    assert_eq!(h.state().project.bodies[0].name, "cmu_01_08_two_frames_f00001");
    assert_eq!(category(h.state(), 0), posa::place::Category::Sit);
    let _ = h.get_by_label_contains("cmu_01_08_two_frames.bvh: 2 frames");
    h.state_mut().capture.as_mut().unwrap().frame = 0;
    h.step();
    h.step();
    h.get_by_label("Add this frame").click();
    step_until(&mut h, "the second body", |a| a.project.bodies.len() == 2);
    assert_eq!(h.state().project.bodies[1].name, "cmu_01_08_two_frames_f00000");
    assert_eq!(category(h.state(), 1), posa::place::Category::Stand);
    // undo takes the frame's body away like any added body
    h.state_mut().undo();
    h.step();
    h.step();
    assert_eq!(h.state().project.bodies.len(), 1);
    // a skeleton that is no person's: a message naming the file and the joints it lacks
    h.get_by_label("Add body from motion capture...").click();
    step_until(&mut h, "the refusal", |a| {
        a.messages.iter().any(|m| m.error && m.text.contains("robot.bvh"))
    });
    assert!(h.state().messages.iter().any(|m| m.text.contains("left_hip")));
    assert_eq!(h.state().project.bodies.len(), 1);
}

#[test]
fn the_library_searches_and_filters_by_family() {
    let mut h = harness(ScriptedPicker::default(), None);
    h.step();
    let total = h.state().library.poses().len();
    assert!(total >= 100, "{total} poses");
    assert!(h.query_by_label("stand_arms_down").is_some());
    // words narrow the list to the poses whose name or description holds them
    h.get_by_label("search").focus();
    h.step();
    h.get_by_label("search").type_text("stool");
    for _ in 0..3 {
        h.step();
    }
    assert_eq!(h.state().library_query, "stool");
    let shown = h.state().library.matching("stool", None);
    assert!(!shown.is_empty() && shown.len() < total);
    assert!(h.query_by_label("stand_arms_down").is_none(), "a stander is not a stool pose");
    let first = h.state().library.poses()[shown[0]].name.clone();
    assert!(h.query_by_label(&first).is_some(), "{first} is listed");
    assert!(h.query_by_label_contains(&format!("{} of {total} poses", shown.len())).is_some());
    // a family shows its poses only, and a click there selects one
    h.state_mut().library_query.clear();
    h.state_mut().library_family = Some("lying".into());
    h.step();
    h.step();
    let lying = h.state().library.matching("", Some("lying"));
    let name = h.state().library.poses()[lying[1]].name.clone();
    assert!(h.query_by_label("sit_upright").is_none());
    h.get_by_label(&name).click();
    h.step();
    assert_eq!(h.state().pose, lying[1]);
}

#[test]
fn populate_varies_the_shapes_when_asked() {
    let mut h = harness(ScriptedPicker::default(), None);
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready);
    let stand = h.state().library.poses().iter().position(|p| p.name == "stand_arms_down").unwrap();
    {
        let app = h.state_mut();
        app.populate_poses.iter_mut().for_each(|c| *c = false);
        app.populate_poses[stand] = true;
        app.populate_count = 3;
    }
    h.get_by_label("shape").click();
    h.step();
    assert!(h.state().populate_vary_shape);
    h.state_mut().populate();
    h.step();
    step_until(&mut h, "the population", |a| a.populating.is_none() && a.project.bodies.len() == 3);
    let betas: Vec<Vec<f32>> =
        h.state().project.bodies.iter().map(|b| b.params.betas.clone()).collect();
    assert!(betas[0] != betas[1] && betas[1] != betas[2], "{betas:?}");
    assert!(betas.iter().all(|b| !b.is_empty()));
}

#[test]
fn suggestions_at_a_clicked_seat_are_sitters_and_one_click_keeps_one() {
    let mut h = harness(ScriptedPicker::default(), None);
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready);
    // a dining chair's seat, as a click on it leaves it
    h.state_mut().picked_point = Some(Vec3::new(3.95, 0.45, 0.77));
    h.step();
    h.get_by_label("Suggest poses here").click();
    h.step();
    assert!(h.state().suggesting.is_some(), "the ranking runs on the worker");
    // the first ghosts come while the other poses are still being placed
    step_until(&mut h, "the first ghosts", |a| !a.suggestions.is_empty() || a.suggesting.is_none());
    assert!(h.state().suggesting.is_some(), "no suggestion came before the ranking ended");
    assert_eq!(h.state().suggestion_meshes.len(), h.state().suggestions.len());
    step_until(&mut h, "the suggestions", |a| a.suggesting.is_none());
    let best = h.state().suggestions.clone();
    assert_eq!(h.state().suggestion_meshes.len(), best.len(), "a ghost per suggestion");
    assert!(!best.is_empty() && best.len() <= 3);
    assert!(
        best.iter().all(|p| p.category == posa::place::Category::Sit && p.verdict.plausible),
        "{:?}",
        best.iter().map(|p| (&p.name, p.category, &p.verdict.reason)).collect::<Vec<_>>()
    );
    assert!(h.query_by_label_contains(&format!("1. {}", best[0].name)).is_some());
    h.get_all_by_label("Keep").next().unwrap().click();
    h.step();
    assert_eq!(h.state().project.bodies.len(), 1);
    assert_eq!(h.state().project.bodies[0].name, best[0].name);
    assert_eq!(h.state().suggestion_meshes.len(), best.len() - 1, "the kept one is no ghost");
    // the picture: the kept sitter at the dining chair, the other two as labelled ghosts
    // the worker idle for a while: the kept body's own maps are sampled after it is added
    let mut quiet = 0;
    for _ in 0..3000 {
        h.step();
        let a = h.state();
        quiet = if a.settled() && a.status.is_empty() { quiet + 1 } else { 0 };
        if quiet >= 30 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert!(quiet >= 30, "the worker never went idle");
    {
        let app = h.state_mut();
        app.selected = None;
        app.messages.clear();
        app.camera.target = Vec3::new(4.1, 0.6, 0.9);
        app.camera.distance = 2.8;
        app.camera.yaw = 0.5 + std::f32::consts::PI;
        app.camera.pitch = 0.4;
    }
    h.step();
    h.step();
    h.snapshot("suggested_sitter");
    h.state_mut().undo();
    h.step();
    assert!(h.state().project.bodies.is_empty(), "undo removes the kept suggestion");
}

/// "Fill this part" on the sofa's seat fills its places with sitters, the people already there
/// kept clear; a part with no seat or bed top says so.
#[test]
fn fill_this_part_seats_people_on_the_selected_part() {
    let mut h = harness(ScriptedPicker::default(), None);
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready && a.scene.is_some());
    let part_of = |a: &App, name: &str| {
        a.scene.as_ref().unwrap().parts.iter().position(|p| p.name == name).unwrap()
    };
    let seat = part_of(h.state(), "sofa_seat_1");
    h.state_mut().selected_part = Some(seat);
    h.step();
    h.get_by_label("Fill this part").click();
    h.step();
    assert!(h.state().populating.is_some(), "the filling runs on the worker");
    step_until(&mut h, "the filled seat", |a| a.populating.is_none());
    let bodies = h.state().project.bodies.clone();
    assert!(!bodies.is_empty(), "{:?}", h.state().messages);
    for b in &bodies {
        let v = &h.state().views[&b.id];
        assert!(b.pose.starts_with("sit_"), "{} on a seat", b.pose);
        assert!(v.touches.iter().any(|(c, _)| c == "sofa" || c == "cushion"), "{:?}", v.touches);
    }
    // one person per place: filling it again finds its places taken
    let n = bodies.len();
    h.get_by_label("Fill this part").click();
    h.step();
    assert!(h.state().populating.is_some());
    step_until(&mut h, "the second fill", |a| a.populating.is_none());
    assert!(
        h.state().project.bodies.len() <= n + 1,
        "{} then {}",
        n,
        h.state().project.bodies.len()
    );

    let wall = h
        .state()
        .scene
        .as_ref()
        .unwrap()
        .parts
        .iter()
        .position(|p| p.label == posa::scene::labels::class_id("wall").unwrap())
        .unwrap();
    h.state_mut().selected_part = Some(wall);
    h.state_mut().messages.clear();
    h.step();
    h.get_by_label("Fill this part").click();
    h.step();
    step_until(&mut h, "the refusal", |a| a.populating.is_none());
    let said: Vec<String> = h.state().messages.iter().map(|m| m.text.clone()).collect();
    assert!(said.iter().any(|m| m.contains("no seat or bed top")), "{said:?}");
}

/// Relabelling a part settles the people on it again under its new class; the others stay.
#[test]
fn people_on_a_relabelled_part_settle_again() {
    let mut h = harness(ScriptedPicker::default(), None);
    step_until(&mut h, "the field", |a| a.field == FieldState::Ready && a.scene.is_some());
    let library = h.state().library.poses().to_vec();
    let sit = library.iter().position(|p| p.name == "sit_upright").unwrap();
    let stand = library.iter().position(|p| p.name == "stand_arms_down").unwrap();
    let seat = sofa_seat(h.state());
    let sitter = h.state_mut().add_body(sit, seat, std::f32::consts::PI).expect("added");
    let stander = h.state_mut().add_body(stand, Vec3::new(4.5, 0.0, 3.0), 0.0).expect("added");
    step_until(&mut h, "both settled", |a| a.settled() && a.refinements >= 2);
    assert!(h.state().views[&sitter].touches.iter().any(|(c, _)| c == "sofa" || c == "cushion"));
    let part = h.state().scene.as_ref().unwrap().parts.iter().position(|p| p.name == "sofa_seat_1");
    let part = part.unwrap();
    assert_eq!(h.state().bodies_on_part(part), vec![sitter], "only the sitter is on the seat");
    let before = h.state().refinements;
    let stander_at = h.state().project.body(stander).unwrap().params.clone();
    h.state_mut().set_part_class(part, posa::scene::labels::class_id("bed").unwrap());
    assert!(matches!(h.state().views[&sitter].state, BodyState::Refining(_)));
    step_until(&mut h, "the sitter settled again", |a| a.settled() && a.refinements > before);
    assert!(
        h.state().views[&sitter].touches.iter().any(|(c, _)| c == "bed"),
        "{:?}",
        h.state().views[&sitter].touches
    );
    assert_eq!(h.state().project.body(stander).unwrap().params, stander_at);
}
