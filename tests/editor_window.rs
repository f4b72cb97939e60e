//! The real editor window under a display: `posa editor` is run on the demo room with a
//! scripted population, measures a few frames while the worker refines, waits for it to settle
//! and saves a screenshot taken with egui's own `ViewportCommand::Screenshot`. On a machine without a display the test starts
//! Xvfb (CI installs `xvfb` and `mesa-vulkan-drivers`, which gives wgpu Mesa's lavapipe).

use std::process::{Command, Stdio};
use std::time::Duration;

/// A display to run the window on: the one we are in, or a new Xvfb (killed on drop).
struct Display {
    name: String,
    xvfb: Option<std::process::Child>,
}

impl Drop for Display {
    fn drop(&mut self) {
        if let Some(x) = &mut self.xvfb {
            let _ = x.kill();
            let _ = x.wait();
        }
    }
}

fn display() -> Display {
    if let Ok(d) = std::env::var("DISPLAY")
        && !d.is_empty()
    {
        return Display { name: d, xvfb: None };
    }
    // one display per test: the tests of this file run in parallel
    static NEXT: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let k = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = format!(":{}", 90 + (std::process::id() % 500) * 8 + k);
    let xvfb = Command::new("Xvfb")
        .args([name.as_str(), "-screen", "0", "1280x800x24", "-nolisten", "tcp"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("Xvfb is needed for this test (apt-get install xvfb mesa-vulkan-drivers)");
    std::thread::sleep(Duration::from_secs(2));
    Display { name, xvfb: Some(xvfb) }
}

#[test]
fn the_editor_window_populates_the_demo_room_and_takes_a_screenshot() {
    let d = display();
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("window.png");
    let frames = dir.path().join("frames.json");
    let out = Command::new(env!("CARGO_BIN_EXE_posa"))
        .args(["editor", "--populate", "3", "--frames", "40", "--frame-times"])
        .arg(&frames)
        .arg("--screenshot")
        .arg(&shot)
        .env("DISPLAY", &d.name)
        .env("POSA_STATE_DIR", dir.path())
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the editor failed: {stderr}");
    // the frame times of the 40 frames measured while the worker refined nudged bodies
    let f: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&frames).unwrap()).unwrap();
    assert_eq!(f["frames"], 40, "{f}");
    assert_eq!(f["bodies"], 3, "{f}");
    assert_eq!(f["per_frame"]["interval_ms"].as_array().unwrap().len(), 40);
    assert!(f["interval_ms"]["p95"].as_f64().unwrap() >= f["interval_ms"]["p50"].as_f64().unwrap());
    let settled = f["settle_ms"]["count"].as_u64().unwrap();
    assert!(settled <= 5, "at most one settle per nudge (every 8 frames): {f}");
    let img = image::open(&shot).expect("a screenshot was written").to_rgb8();
    assert_eq!((img.width(), img.height()), (1280, 720));
    // the 3D view (the middle of the window) shows a lit room, not one flat colour
    let (w, h) = (img.width(), img.height());
    let mut colours = std::collections::HashSet::new();
    for y in (h / 5..h * 4 / 5).step_by(7) {
        for x in (w / 4..w * 3 / 4).step_by(7) {
            let p = img.get_pixel(x, y).0;
            colours.insert([p[0] / 16, p[1] / 16, p[2] / 16]);
        }
    }
    assert!(colours.len() > 40, "the view looks empty: {} colours", colours.len());
    // and the people in it carry the contact ramp's blue
    let bluish = img.pixels().filter(|p| p.0[2] > 200 && p.0[0] < 190 && p.0[1] > 150).count();
    assert!(bluish > 2000, "no body visible ({bluish} bluish pixels)");
}

/// A scripted run on a scene that cannot be opened ends at once with an error status that says
/// why, instead of waiting for its time-out.
#[test]
fn a_scripted_run_on_a_scene_that_does_not_load_fails_at_once() {
    let d = display();
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("broken.glb");
    std::fs::write(&scene, b"glTF this is no glTF binary").unwrap();
    let started = std::time::Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_posa"))
        .arg("editor")
        .arg(&scene)
        .arg("--screenshot")
        .arg(dir.path().join("never.png"))
        .env("DISPLAY", &d.name)
        .env("POSA_STATE_DIR", dir.path())
        .env_remove("WAYLAND_DISPLAY")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if started.elapsed() > Duration::from_secs(90) {
            let _ = child.kill();
            panic!("the scripted run was still waiting after 90 s");
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert!(!status.success(), "{stderr}");
    assert!(stderr.contains("did not load") && stderr.contains("broken.glb"), "{stderr}");
}

/// Work left in an idle window is not lost: a body is dropped on the sofa (by `--place`, with
/// no input at all afterwards), the window is killed (SIGKILL) once its autosave is written,
/// and the autosave offers the body back as the project's recovery.
#[test]
fn an_idle_editor_killed_after_an_edit_has_its_work_recovered() {
    let d = display();
    let dir = tempfile::tempdir().unwrap();
    let scene =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/demo_room.glb");
    let project = dir.path().join("room.posa.json");
    posa::project::Project::new(scene.clone()).save(&project).unwrap();
    let autosave = posa::project::autosave_path(Some(&project), &scene);
    // the autosave's file time must come after the project's
    std::thread::sleep(Duration::from_millis(1100));
    let started = std::time::Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_posa"))
        .arg("editor")
        .arg("--project")
        .arg(&project)
        .args(["--place", "sit_upright@sofa", "--autosave-every", "4", "--no-recovery"])
        .env("DISPLAY", &d.name)
        .env("POSA_STATE_DIR", dir.path())
        .env_remove("WAYLAND_DISPLAY")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let held = loop {
        if let Some(s) = child.try_wait().unwrap() {
            panic!("the editor ended by itself: {s}");
        }
        // written atomically, so a file that is there reads whole
        if let Ok(p) = posa::project::Project::load(&autosave)
            && !p.bodies.is_empty()
        {
            break p;
        }
        if started.elapsed() > Duration::from_secs(180) {
            let _ = child.kill();
            panic!("no autosave with the body after 180 s: {}", autosave.display());
        }
        std::thread::sleep(Duration::from_millis(250));
    };
    child.kill().unwrap(); // SIGKILL: no chance to save or clean up
    child.wait().unwrap();
    assert_eq!(held.bodies.len(), 1);
    assert_eq!(held.bodies[0].pose, "sit_upright");
    let offered = posa::project::recovery(Some(&project), &scene).expect("recovery is offered");
    assert_eq!(offered.project.bodies.len(), 1);
    assert_eq!(offered.path, autosave);
    // the project file itself is as it was saved
    assert!(posa::project::Project::load(&project).unwrap().bodies.is_empty());
}
