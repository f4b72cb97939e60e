//! The project document: save/load round trips, relative paths, atomic saves, bad files, undo
//! and redo with coalescing, autosave and recovery, and hand-fixed labels on the demo room.

use glam::Vec3;
use posa::body::BodyParams;
use posa::project::{
    Autosave, History, LabelFix, PROJECT_VERSION, Project, ProjectError, ScanBinding,
    autosave_path, recovery, state_dir,
};
use posa::scene::labels::class_id;
use posa::scene::{ImportOptions, LabelSource, Scene, UpAxis};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

fn params(seed: f32) -> BodyParams {
    let mut p = BodyParams {
        betas: vec![0.1 * seed, -1.2345678, 3.3e-5],
        global_orient: Vec3::new(0.0, 1.5707964 * seed, 0.0),
        transl: Vec3::new(1.25 * seed, 0.013, -0.4),
        ..BodyParams::default()
    };
    p.body_pose[3] = Vec3::new(0.3, -0.01 * seed, 0.7);
    p.left_hand_pose = vec![Vec3::new(0.1, 0.2, 0.3); 15];
    p
}

/// A project with two bodies (one locked, with a scan), labels and a z-up centimetre import.
fn sample_project(dir: &Path) -> Project {
    let mut p = Project::new(dir.join("scenes").join("room.glb"));
    p.import.up = Some(UpAxis::Z);
    p.import.scale = Some(0.01);
    p.set_label("stool_top", "table").unwrap();
    p.set_label("mattress", "bed").unwrap();
    let a = p.add_body("reader", "sit_upright", params(1.0), 7);
    let b = p.add_body("sleeper", "lie_on_back", params(2.0), 11);
    assert_ne!(a, b);
    let sleeper = p.body_mut(b).unwrap();
    sleeper.locked = true;
    sleeper.scan = Some(ScanBinding {
        path: dir.join("scans").join("sleeper.ply"),
        offset: Vec3::new(0.0, -0.02, 0.5),
        anchor: Some(Vec3::new(0.01, 0.93, -0.02)),
        orient: Some(Vec3::new(0.0, 1.2, 0.0)),
    });
    p.body_model = Some(dir.join("models").join("SMPLX_NEUTRAL.npz"));
    p
}

fn message(e: &ProjectError) -> String {
    e.to_string()
}

#[test]
fn a_saved_project_loads_back_equal_with_relative_paths_and_one_line_vectors() {
    let dir = tempfile::tempdir().unwrap();
    let project = sample_project(dir.path());
    let file = dir.path().join("room.posa.json");
    project.save(&file).unwrap();
    let loaded = Project::load(&file).unwrap();
    assert_eq!(loaded, project);

    let text = std::fs::read_to_string(&file).unwrap();
    let doc: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(doc["version"], json!(PROJECT_VERSION));
    assert_eq!(doc["scene"], json!("scenes/room.glb"));
    assert_eq!(doc["bodies"][1]["scan"]["path"], json!("scans/sleeper.ply"));
    assert_eq!(doc["body_model"], json!("models/SMPLX_NEUTRAL.npz"));
    assert_eq!(doc["import"], json!({"up": "z", "scale": 0.01}));
    // vectors take one line each, lists of vectors one line per vector
    assert!(text.contains("\"transl\": [1.25, 0.013, -0.4]"), "{text}");
    assert!(text.contains("\"body_pose\": [\n"), "{text}");
    assert!(text.ends_with("}\n"));
    // the body without a scan has no scan field
    assert!(doc["bodies"][0].get("scan").is_none());
    // a project of the default body has no body_model field
    let plain_file = dir.path().join("plain.json");
    Project::new(dir.path().join("room.glb")).save(&plain_file).unwrap();
    let plain: Value =
        serde_json::from_str(&std::fs::read_to_string(&plain_file).unwrap()).unwrap();
    assert!(plain.get("body_model").is_none(), "{plain}");

    // saving what was loaded gives the same bytes
    let again = dir.path().join("again.json");
    loaded.save(&again).unwrap();
    assert_eq!(std::fs::read_to_string(&again).unwrap(), text);
}

#[test]
fn relative_paths_follow_the_project_folder_when_it_moves() {
    let root = tempfile::tempdir().unwrap();
    let a = root.path().join("a");
    std::fs::create_dir_all(a.join("scenes")).unwrap();
    let mut project = sample_project(&a);
    // a scene beside the project's folder is stored with `..`
    let shared = root.path().join("shared").join("hall.obj");
    let other = Project::new(&shared);
    project.save(&a.join("p.json")).unwrap();
    other.save(&a.join("other.json")).unwrap();
    let text = std::fs::read_to_string(a.join("other.json")).unwrap();
    assert!(text.contains("\"scene\": \"../shared/hall.obj\""), "{text}");

    let b = root.path().join("b");
    std::fs::rename(&a, &b).unwrap();
    let loaded = Project::load(&b.join("p.json")).unwrap();
    assert_eq!(loaded.scene, b.join("scenes").join("room.glb"));
    let scan = loaded.bodies[1].scan.as_ref().unwrap();
    assert_eq!(scan.path, b.join("scans").join("sleeper.ply"));
    let model = b.join("models").join("SMPLX_NEUTRAL.npz");
    assert_eq!(loaded.body_model.as_ref(), Some(&model));
    // everything else is as saved
    project.scene = loaded.scene.clone();
    project.body_model = Some(model);
    project.bodies[1].scan.as_mut().unwrap().path = scan.path.clone();
    assert_eq!(loaded, project);
    assert_eq!(Project::load(&b.join("other.json")).unwrap().scene, shared);

    // a scene that shares nothing but the root with the project stays absolute
    let far = Project::new("/posa-test-nowhere/room.glb");
    far.save(&b.join("far.json")).unwrap();
    let text = std::fs::read_to_string(b.join("far.json")).unwrap();
    assert!(text.contains("\"scene\": \"/posa-test-nowhere/room.glb\""), "{text}");
    assert_eq!(
        Project::load(&b.join("far.json")).unwrap().scene,
        PathBuf::from("/posa-test-nowhere/room.glb")
    );
}

#[test]
fn a_failing_save_leaves_the_old_file_intact() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("p.json");
    let project = sample_project(dir.path());
    project.save(&file).unwrap();
    let old = std::fs::read(&file).unwrap();

    // A folder where the atomic writer puts its temporary file makes the write itself fail
    // (this works as root too, unlike a read-only folder).
    let blocker = dir.path().join(format!(".p.json.tmp-{}", std::process::id()));
    std::fs::create_dir(&blocker).unwrap();
    let mut edited = project.clone();
    edited.bodies[0].name = "renamed".into();
    let e = edited.save(&file).unwrap_err();
    assert!(matches!(e, ProjectError::Write(_)), "{e:?}");
    assert!(message(&e).contains("p.json"), "{e}");
    assert_eq!(std::fs::read(&file).unwrap(), old);
    std::fs::remove_dir(&blocker).unwrap();

    // a project that does not check out is refused before anything is written
    let mut bad = project.clone();
    bad.bodies[1].params.transl.y = f32::NAN;
    let e = bad.save(&file).unwrap_err();
    let m = message(&e);
    assert!(m.contains("p.json") && m.contains("bodies[1]") && m.contains("params.transl"), "{m}");
    assert_eq!(std::fs::read(&file).unwrap(), old);

    // saving over a folder fails and leaves the folder and its content alone
    let folder = dir.path().join("folder.json");
    std::fs::create_dir(&folder).unwrap();
    std::fs::write(folder.join("inside"), b"keep").unwrap();
    let e = project.save(&folder).unwrap_err();
    assert!(message(&e).contains("folder.json"), "{e}");
    assert_eq!(std::fs::read(folder.join("inside")).unwrap(), b"keep");
    // no temporary file is left behind: p.json and folder.json only
    let names: Vec<_> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 2, "{names:?}");
}

/// Writes `doc` as a project file and loads it, expecting an error.
fn load_error(dir: &Path, name: &str, doc: &str) -> ProjectError {
    let file = dir.join(name);
    std::fs::write(&file, doc).unwrap();
    let e = Project::load(&file).expect_err(name);
    assert!(message(&e).contains(name), "the error does not name {name}: {e}");
    e
}

/// A valid saved document as JSON, to break.
fn valid_doc(dir: &Path) -> Value {
    let file = dir.join("valid.json");
    sample_project(dir).save(&file).unwrap();
    serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap()
}

#[test]
fn bad_files_give_errors_naming_the_file_and_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let doc = valid_doc(d);
    let text = std::fs::read_to_string(d.join("valid.json")).unwrap();

    // truncated: serde's line and column
    let cut = &text[..text.len() / 2];
    let e = load_error(d, "truncated.json", cut);
    match &e {
        ProjectError::Parse { line, column, .. } => assert!(*line > 1 && *column > 0, "{e}"),
        _ => panic!("{e:?}"),
    }
    assert!(message(&e).contains("line"), "{e}");
    let e = load_error(d, "empty.json", "");
    assert!(matches!(e, ProjectError::Parse { .. }), "{e:?}");
    let e = load_error(d, "binary.json", "\u{0}\u{1}glTF");
    assert!(matches!(e, ProjectError::Parse { .. }), "{e:?}");

    // a number too big for f32 reads as infinity: named by body index and field
    let huge = text.replacen("\"transl\": [1.25,", "\"transl\": [1e39,", 1);
    assert_ne!(huge, text);
    let m = message(&load_error(d, "huge.json", &huge));
    assert!(m.contains("bodies[0]") && m.contains("params.transl") && m.contains("finite"), "{m}");
    let mut bad = doc.clone();
    bad["bodies"][1]["params"]["body_pose"][3][1] = json!(-1e300);
    let m = message(&load_error(d, "pose.json", &bad.to_string()));
    assert!(m.contains("bodies[1]") && m.contains("params.body_pose[3]"), "{m}");
    let mut bad = doc.clone();
    bad["import"]["scale"] = json!(1e40);
    let m = message(&load_error(d, "scale.json", &bad.to_string()));
    assert!(m.contains("import.scale"), "{m}");
    let mut bad = doc.clone();
    bad["import"]["scale"] = json!(0.0);
    let m = message(&load_error(d, "zero_scale.json", &bad.to_string()));
    assert!(m.contains("import.scale"), "{m}");
    // what serde_json writes for NaN: null, refused with a hint
    let mut bad = doc.clone();
    bad["bodies"][0]["params"]["transl"][0] = Value::Null;
    let m = message(&load_error(d, "null.json", &bad.to_string()));
    assert!(m.contains("finite"), "{m}");

    // unknown class
    let mut bad = doc.clone();
    bad["labels"][1]["class"] = json!("chiar");
    let m = message(&load_error(d, "class.json", &bad.to_string()));
    assert!(m.contains("labels[1]") && m.contains("chiar") && m.contains("mattress"), "{m}");
    // the same part fixed twice
    let mut bad = doc.clone();
    bad["labels"][1]["part"] = json!("stool_top");
    let m = message(&load_error(d, "twice.json", &bad.to_string()));
    assert!(m.contains("labels[1]") && m.contains("labels[0]"), "{m}");

    // newer version, even with fields this build does not know
    let mut bad = doc.clone();
    bad["version"] = json!(PROJECT_VERSION + 1);
    bad["cameras"] = json!([]);
    let e = load_error(d, "newer.json", &bad.to_string());
    assert!(matches!(e, ProjectError::NewerVersion { found, .. } if found == 2), "{e:?}");
    assert!(message(&e).contains("newer"), "{e}");
    let mut bad = doc.clone();
    bad["version"] = json!(0);
    assert!(message(&load_error(d, "v0.json", &bad.to_string())).contains("version 0"));

    // duplicate ids
    let mut bad = doc.clone();
    bad["bodies"][1]["id"] = bad["bodies"][0]["id"].clone();
    let m = message(&load_error(d, "dup.json", &bad.to_string()));
    assert!(m.contains("bodies[1]") && m.contains("bodies[0]"), "{m}");
    // next_id not above every id
    let mut bad = doc.clone();
    bad["next_id"] = json!(2);
    let m = message(&load_error(d, "next_id.json", &bad.to_string()));
    assert!(m.contains("next_id"), "{m}");

    // bad up axis, unknown fields, missing fields
    let mut bad = doc.clone();
    bad["import"]["up"] = json!("x");
    let m = message(&load_error(d, "up.json", &bad.to_string()));
    assert!(m.contains("\"x\"") && m.contains("line"), "{m}");
    let mut bad = doc.clone();
    bad["bodies"][0]["colour"] = json!("red");
    let m = message(&load_error(d, "unknown.json", &bad.to_string()));
    assert!(m.contains("colour"), "{m}");
    let mut bad = doc.clone();
    bad.as_object_mut().unwrap().remove("scene");
    let m = message(&load_error(d, "noscene.json", &bad.to_string()));
    assert!(m.contains("scene"), "{m}");
    let mut bad = doc.clone();
    bad["bodies"][1]["scan"]["offset"] = json!([0.0, 1e39, 0.0]);
    let m = message(&load_error(d, "offset.json", &bad.to_string()));
    assert!(m.contains("bodies[1]") && m.contains("scan.offset"), "{m}");

    // a missing file
    let e = Project::load(&d.join("missing.json")).unwrap_err();
    assert!(matches!(e, ProjectError::Io { .. }) && message(&e).contains("missing.json"), "{e}");
    // the valid document still loads (the breakage above came from the edits)
    Project::load(&d.join("valid.json")).unwrap();
}

#[test]
fn bodies_get_unique_ids_and_labels_replace_earlier_fixes() {
    let mut p = Project::new("room.glb");
    let a = p.add_body("a", "stand", params(1.0), 1);
    let b = p.add_body("b", "stand", params(2.0), 2);
    let c = p.duplicate_body(a, Vec3::new(1.0, 0.0, -2.0)).unwrap();
    assert!(a != b && b != c && a != c);
    assert_eq!(p.next_id, c + 1);
    // the copy goes right after the original, moved, renamed and unlocked
    assert_eq!(p.bodies.iter().map(|x| x.id).collect::<Vec<_>>(), [a, c, b]);
    let (orig, copy) = (p.body(a).unwrap().clone(), p.body(c).unwrap().clone());
    assert_eq!(copy.params.transl, orig.params.transl + Vec3::new(1.0, 0.0, -2.0));
    assert_eq!(copy.params.body_pose, orig.params.body_pose);
    assert_eq!((copy.name.as_str(), copy.map_seed, copy.locked), ("a copy", 1, false));
    assert_eq!(p.duplicate_body(999, Vec3::ZERO), None);

    let removed = p.remove_body(a).unwrap();
    assert_eq!(removed.id, a);
    assert!(p.body(a).is_none() && p.remove_body(a).is_none());
    // ids are never reused, even if next_id was set too low by hand
    p.next_id = 0;
    let d = p.add_body("d", "stand", params(3.0), 3);
    assert!(d > b && d > c && d != a, "{d}");

    p.set_label("sofa_base", "sofa").unwrap();
    p.set_label("floor", "floor").unwrap();
    p.set_label("sofa_base", "seating").unwrap();
    assert_eq!(
        p.labels,
        [
            LabelFix { part: "sofa_base".into(), class: "seating".into() },
            LabelFix { part: "floor".into(), class: "floor".into() }
        ]
    );
    let e = p.set_label("floor", "flor").unwrap_err();
    assert!(matches!(e, ProjectError::UnknownClass { .. }) && message(&e).contains("flor"));
    assert_eq!(p.labels[1].class, "floor");
    assert!(p.clear_label("floor") && !p.clear_label("floor"));
    assert_eq!(p.labels.len(), 1);

    p.import.up = Some(UpAxis::Z);
    p.import.scale = Some(0.01);
    let o = p.import_options();
    assert_eq!((o.up, o.scale), (Some(UpAxis::Z), Some(0.01)));
    assert_eq!(o.max_triangles, ImportOptions::default().max_triangles);
}

fn moved(p: &Project, id: u64, x: f32) -> Project {
    let mut q = p.clone();
    q.body_mut(id).unwrap().params.transl.x = x;
    q
}

#[test]
fn history_undoes_and_redoes_whole_documents() {
    let mut doc = Project::new("room.glb");
    let mut h = History::new(100);
    assert!(!h.can_undo() && !h.can_redo() && h.undo(&mut doc).is_none());
    let empty = doc.clone();

    h.record(&doc, "Add body");
    let id = doc.add_body("a", "stand", params(1.0), 1);
    let added = doc.clone();
    h.record(&doc, "Set class");
    doc.set_label("floor", "floor").unwrap();
    let labelled = doc.clone();
    assert_eq!(h.undo_label(), Some("Set class"));

    assert_eq!(h.undo(&mut doc).as_deref(), Some("Set class"));
    assert_eq!(doc, added);
    assert_eq!((h.undo_label(), h.redo_label()), (Some("Add body"), Some("Set class")));
    assert_eq!(h.undo(&mut doc).as_deref(), Some("Add body"));
    assert_eq!(doc, empty);
    assert!(!h.can_undo() && h.can_redo());
    assert_eq!(h.redo(&mut doc).as_deref(), Some("Add body"));
    assert_eq!(doc, added);
    assert_eq!(doc.body(id).unwrap().name, "a", "ids survive undo and redo");
    assert_eq!(h.redo(&mut doc).as_deref(), Some("Set class"));
    assert_eq!(doc, labelled);
    assert!(h.redo(&mut doc).is_none());

    // a new edit after an undo clears the redo steps
    h.undo(&mut doc);
    h.record(&doc, "Rename");
    doc.body_mut(id).unwrap().name = "b".into();
    assert!(!h.can_redo() && h.redo_label().is_none());
    h.undo(&mut doc);
    assert_eq!(doc, added);

    h.clear();
    assert!(!h.can_undo() && !h.can_redo());
}

#[test]
fn one_drag_is_one_undo_step() {
    let mut doc = Project::new("room.glb");
    let a = doc.add_body("a", "stand", params(1.0), 1);
    let b = doc.add_body("b", "stand", params(2.0), 2);
    let start = doc.clone();
    let mut h = History::new(100);

    // dragging a: five steps, one undo entry holding the state before the drag
    for k in 1..=5 {
        h.record_coalesced(&doc, "Move body", a);
        doc = moved(&doc, a, k as f32);
    }
    let after_a = doc.clone();
    h.break_coalescing();
    // a second drag of the same body is a second step
    for k in 1..=3 {
        h.record_coalesced(&doc, "Move body", a);
        doc = moved(&doc, a, 10.0 + k as f32);
    }
    let after_a2 = doc.clone();
    // a different key (another body) without a break is a new step too
    h.record_coalesced(&doc, "Move body", b);
    doc = moved(&doc, b, -1.0);
    h.record_coalesced(&doc, "Move body", b);
    doc = moved(&doc, b, -2.0);
    let after_b = doc.clone();
    // so is the same key with another label
    h.record_coalesced(&doc, "Rotate body", b);
    doc.body_mut(b).unwrap().params.global_orient.y = 1.0;

    assert_eq!(h.undo(&mut doc).as_deref(), Some("Rotate body"));
    assert_eq!(doc, after_b);
    assert_eq!(h.undo(&mut doc).as_deref(), Some("Move body"));
    assert_eq!(doc, after_a2);
    assert_eq!(h.undo(&mut doc).as_deref(), Some("Move body"));
    assert_eq!(doc, after_a);
    assert_eq!(h.undo(&mut doc).as_deref(), Some("Move body"));
    assert_eq!(doc, start);
    assert!(!h.can_undo());

    // an undo ends the coalescing: the drag continued afterwards is a new step
    let mut h = History::new(100);
    let mut doc = start.clone();
    h.record_coalesced(&doc, "Move body", a);
    doc = moved(&doc, a, 1.0);
    h.record_coalesced(&doc, "Move body", a);
    doc = moved(&doc, a, 2.0);
    h.undo(&mut doc);
    assert_eq!(doc, start);
    h.record_coalesced(&doc, "Move body", a);
    doc = moved(&doc, a, 3.0);
    h.record_coalesced(&doc, "Move body", a);
    doc = moved(&doc, a, 4.0);
    h.undo(&mut doc);
    assert_eq!(doc, start);
    assert!(!h.can_undo());
    // a plain record between coalesced ones ends the coalescing as well
    h.record_coalesced(&doc, "Move body", a);
    doc = moved(&doc, a, 5.0);
    let five = doc.clone();
    h.record(&doc, "Lock");
    doc.body_mut(a).unwrap().locked = true;
    h.record_coalesced(&doc, "Move body", a);
    doc = moved(&doc, a, 6.0);
    h.undo(&mut doc);
    assert_eq!(doc.body(a).unwrap().params.transl.x, 5.0);
    assert_eq!(h.undo(&mut doc).as_deref(), Some("Lock"));
    assert_eq!(doc, five);
}

#[test]
fn history_keeps_the_newest_steps_up_to_its_limit() {
    let mut doc = Project::new("room.glb");
    let a = doc.add_body("a", "stand", params(1.0), 1);
    let mut h = History::new(3);
    for k in 1..=5 {
        h.record(&doc, &format!("step {k}"));
        doc = moved(&doc, a, k as f32);
    }
    let mut undone = Vec::new();
    while let Some(label) = h.undo(&mut doc) {
        undone.push(label);
    }
    assert_eq!(undone, ["step 5", "step 4", "step 3"]);
    // the oldest kept snapshot: after step 2
    assert_eq!(doc.body(a).unwrap().params.transl.x, 2.0);
    let mut redone = 0;
    while h.redo(&mut doc).is_some() {
        redone += 1;
    }
    assert_eq!(redone, 3);
    assert_eq!(doc.body(a).unwrap().params.transl.x, 5.0);

    let mut none = History::new(0);
    none.record(&doc, "step");
    assert!(!none.can_undo());
    none.record_coalesced(&doc, "drag", 1);
    none.record_coalesced(&doc, "drag", 1);
    assert!(!none.can_undo());
}

#[test]
fn autosave_writes_only_when_dirty_and_the_interval_has_passed() {
    let dir = tempfile::tempdir().unwrap();
    let project_file = dir.path().join("room.posa.json");
    let scene = dir.path().join("room.glb");
    let path = autosave_path(Some(&project_file), &scene);
    assert_eq!(path, dir.path().join("room.posa.autosave.json"));

    let mut doc = Project::new(&scene);
    let id = doc.add_body("a", "stand", params(1.0), 1);
    let mut auto = Autosave::new(path.clone(), Duration::from_secs(10));
    assert_eq!(auto.path(), path);
    let t0 = Instant::now();
    let s = |secs: u64| t0 + Duration::from_secs(secs);

    assert!(!auto.maybe_save(&doc, t0, false).unwrap());
    assert_eq!(auto.due_in(t0, false), None, "a clean document is never due");
    assert!(!auto.maybe_save(&doc, t0, true).unwrap(), "the clock starts at the first change");
    // an idle editor wakes itself when the autosave is due
    assert_eq!(auto.due_in(s(4), true), Some(Duration::from_secs(6)));
    assert!(!auto.maybe_save(&doc, s(9), true).unwrap());
    assert_eq!(auto.due_in(s(12), true), Some(Duration::ZERO));
    assert!(!path.exists());
    assert!(auto.maybe_save(&doc, s(10), true).unwrap());
    assert_eq!(Project::load(&path).unwrap(), doc);
    // autosaves hold absolute paths
    assert!(std::fs::read_to_string(&path).unwrap().contains(&*scene.to_string_lossy()));

    doc = moved(&doc, id, 2.0);
    assert!(!auto.maybe_save(&doc, s(15), true).unwrap(), "not before the interval");
    assert!(auto.maybe_save(&doc, s(20), true).unwrap());
    assert_eq!(Project::load(&path).unwrap(), doc);
    assert!(!auto.maybe_save(&doc, s(40), true).unwrap(), "nothing new to write");
    assert_eq!(auto.due_in(s(40), true), None, "nothing is due until the document changes");
    doc = moved(&doc, id, 3.0);
    assert!(auto.maybe_save(&doc, s(41), true).unwrap(), "changed after a long pause");

    // saved by hand: clean, and the clock starts again at the next change
    doc = moved(&doc, id, 4.0);
    assert!(!auto.maybe_save(&doc, s(100), false).unwrap());
    assert!(!auto.maybe_save(&doc, s(101), true).unwrap());
    assert!(!auto.maybe_save(&doc, s(110), true).unwrap());
    assert!(auto.maybe_save(&doc, s(111), true).unwrap());
    assert_eq!(Project::load(&path).unwrap(), doc);

    auto.discard().unwrap();
    assert!(!path.exists());
    auto.discard().unwrap();
    // after a discard the same content is written again
    assert!(auto.maybe_save(&doc, s(200), true).unwrap());
    assert!(path.exists());

    // a document that does not check out is an error naming the autosave file
    doc.bodies[0].params.betas[0] = f32::INFINITY;
    let e = auto.maybe_save(&doc, s(300), true).unwrap_err();
    assert!(message(&e).contains("room.posa.autosave.json") && message(&e).contains("betas[0]"));
}

fn set_mtime(path: &Path, t: SystemTime) {
    std::fs::File::options().write(true).open(path).unwrap().set_modified(t).unwrap();
}

#[test]
fn recovery_offers_an_autosave_only_when_newer_than_the_project_and_valid() {
    let dir = tempfile::tempdir().unwrap();
    let project_file = dir.path().join("p.json");
    let scene = dir.path().join("room.glb");
    assert!(recovery(Some(&project_file), &scene).is_none(), "no files at all");

    let mut doc = Project::new(&scene);
    let id = doc.add_body("a", "stand", params(1.0), 1);
    doc.save(&project_file).unwrap();
    let unsaved = moved(&doc, id, 9.0);
    let mut auto = Autosave::new(autosave_path(Some(&project_file), &scene), Duration::ZERO);
    assert!(auto.maybe_save(&unsaved, Instant::now(), true).unwrap());

    let t = SystemTime::now() - Duration::from_secs(3600);
    set_mtime(&project_file, t);
    set_mtime(auto.path(), t + Duration::from_secs(60));
    let r = recovery(Some(&project_file), &scene).expect("a newer autosave");
    assert_eq!(r.project, unsaved);
    assert_eq!(r.path, auto.path());
    assert_eq!(r.modified, t + Duration::from_secs(60));

    // the project saved later than the autosave (or at the same time): nothing to recover
    set_mtime(&project_file, t + Duration::from_secs(120));
    assert!(recovery(Some(&project_file), &scene).is_none());
    set_mtime(&project_file, t + Duration::from_secs(60));
    assert!(recovery(Some(&project_file), &scene).is_none());

    // no project file any more: the autosave is all there is
    std::fs::remove_file(&project_file).unwrap();
    assert!(recovery(Some(&project_file), &scene).is_some());

    // an autosave that does not parse is not offered
    std::fs::write(auto.path(), b"{\"version\": 1, \"sce").unwrap();
    assert!(recovery(Some(&project_file), &scene).is_none());

    // declined: discarded (the writer forgets what it wrote, so it writes again)
    auto.discard().unwrap();
    assert!(auto.maybe_save(&unsaved, Instant::now(), true).unwrap());
    let r = recovery(Some(&project_file), &scene).unwrap();
    r.discard().unwrap();
    assert!(!auto.path().exists());
    assert!(recovery(Some(&project_file), &scene).is_none());
}

/// Runs [`unsaved_autosave_in_the_state_dir`] in a child process with the given environment
/// (setting variables in this multi-threaded process would race with the other tests).
fn run_child(expected: &Path, env: &[(&str, Option<&Path>)]) {
    let mut cmd = std::process::Command::new(std::env::current_exe().unwrap());
    cmd.args(["--exact", "unsaved_autosave_in_the_state_dir", "--ignored", "--test-threads=1"]);
    cmd.env("POSA_TEST_EXPECTED_STATE_DIR", expected);
    for (name, value) in env {
        match value {
            Some(v) => cmd.env(name, v),
            None => cmd.env_remove(name),
        };
    }
    let out = cmd.output().unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && text.contains("1 passed"), "{text}");
}

#[test]
fn unsaved_projects_autosave_in_the_state_dir() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let state = d.join("state");
    run_child(&state, &[("POSA_STATE_DIR", Some(&state))]);
    let xdg = d.join("xdg");
    run_child(
        &xdg.join("posa"),
        &[("POSA_STATE_DIR", None), ("XDG_STATE_HOME", Some(&xdg)), ("HOME", Some(&d.join("h")))],
    );
    // a relative XDG_STATE_HOME is ignored, as the XDG specification says
    let home = d.join("home");
    run_child(
        &home.join(".local").join("state").join("posa"),
        &[
            ("POSA_STATE_DIR", None),
            ("XDG_STATE_HOME", Some(Path::new("relative"))),
            ("HOME", Some(&home)),
        ],
    );
}

#[test]
#[ignore = "run by unsaved_projects_autosave_in_the_state_dir in a child process"]
fn unsaved_autosave_in_the_state_dir() {
    let expected = PathBuf::from(
        std::env::var_os("POSA_TEST_EXPECTED_STATE_DIR")
            .expect("run by unsaved_projects_autosave_in_the_state_dir"),
    );
    assert_eq!(state_dir(), expected);
    let scene = expected.parent().unwrap().join("scenes").join("room.glb");
    let path = autosave_path(None, &scene);
    assert_eq!(path.parent(), Some(expected.as_path()));
    let name = path.file_name().unwrap().to_str().unwrap();
    let hash = name.strip_prefix("autosave-").unwrap().strip_suffix(".json").unwrap();
    assert!(hash.len() == 16 && hash.chars().all(|c| c.is_ascii_hexdigit()), "{name}");
    // the same scene written another way, same file; another scene, another file
    let same = expected.parent().unwrap().join("scenes/./x/../room.glb");
    assert_eq!(autosave_path(None, &same), path);
    assert_ne!(autosave_path(None, &scene.with_file_name("hall.glb")), path);

    assert!(recovery(None, &scene).is_none());
    let mut doc = Project::new(&scene);
    doc.add_body("a", "stand", params(1.0), 1);
    let mut auto = Autosave::new(path.clone(), Duration::ZERO);
    // the state folder does not exist yet: it is created
    assert!(!expected.exists());
    assert!(auto.maybe_save(&doc, Instant::now(), true).unwrap());
    let r = recovery(None, &scene).expect("the autosave of an unsaved project");
    assert_eq!(r.project, doc);
    auto.discard().unwrap();
    assert!(recovery(None, &scene).is_none());
}

#[test]
fn hand_fixed_labels_apply_to_the_demo_room() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/demo_room.glb");
    let mut scene = Scene::import(&path, &ImportOptions::default()).unwrap();
    let original = scene.clone();
    let stool = scene.parts.iter().position(|p| p.name == "stool_top").expect("stool_top");
    let table = class_id("table").unwrap();
    assert_ne!(scene.parts[stool].label, table);

    let mut p = Project::new(&path);
    p.set_label("stool_top", "table").unwrap();
    p.set_label("no_such_part", "chair").unwrap();
    let warnings = p.apply_labels(&mut scene).unwrap();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("no_such_part") && warnings[0].contains("demo_room.glb"));
    assert_eq!(scene.parts[stool].label, table);
    assert_eq!(scene.parts[stool].label_source, LabelSource::Override);
    // every other part is as imported
    for (i, (a, b)) in scene.parts.iter().zip(&original.parts).enumerate() {
        if i != stool {
            assert_eq!((a.label, &a.label_source), (b.label, &b.label_source), "{}", a.name);
        }
    }

    // an unknown class (pushed by hand, bypassing set_label) is an error and changes nothing
    let mut scene = original.clone();
    p.labels.push(LabelFix { part: "floor".into(), class: "flor".into() });
    let e = p.apply_labels(&mut scene).unwrap_err();
    assert!(message(&e).contains("flor"), "{e}");
    assert_eq!(scene.parts[stool].label, original.parts[stool].label);
}

/// The first ```json block of `text` among the lines that start with `prefix`, the prefix
/// stripped.
fn json_block(text: &str, prefix: &str) -> String {
    let mut out = String::new();
    let mut inside = false;
    for line in text.lines() {
        let Some(line) = line.strip_prefix(prefix) else { continue };
        if inside {
            if line.trim() == "```" {
                return out;
            }
            out.push_str(line);
            out.push('\n');
        } else if line.trim() == "```json" {
            inside = true;
        }
    }
    panic!("no json block");
}

#[test]
fn the_documented_examples_are_valid_projects() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let docs = std::fs::read_to_string(root.join("docs/project-format.md")).unwrap();
    let module = std::fs::read_to_string(root.join("src/project/mod.rs")).unwrap();
    for (name, example) in
        [("docs.json", json_block(&docs, "")), ("module.json", json_block(&module, "//! "))]
    {
        let file = dir.path().join(name);
        std::fs::write(&file, &example).unwrap();
        let p = Project::load(&file).unwrap_or_else(|e| panic!("{e}\n{example}"));
        assert_eq!(p.scene, dir.path().join("scenes").join("demo_room.glb"));
        assert_eq!(p.labels, [LabelFix { part: "stool_top".into(), class: "table".into() }]);
        assert_eq!(p.bodies.len(), 1);
        assert!(p.bodies[0].scan.is_some());
    }
}
