//! Scripted runs of the real window (CI's Xvfb test, the README's screenshots, the frame-time
//! figures): wait for the field, optionally populate, wait until the worker has settled, then
//! measure frame times while bodies keep being refined and/or take a screenshot with egui's own
//! `ViewportCommand::Screenshot`, and close.

use super::app::{App, BodyState};
use crate::cli::EditorArgs;
use eframe::egui;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    WaitField,
    Populating,
    Settling,
    Measuring,
    Screenshot,
    Done,
}

/// The app driven by a script.
pub struct Scripted {
    app: App,
    phase: Phase,
    populate: Option<usize>,
    poses: Vec<String>,
    place: Vec<String>,
    camera: Option<String>,
    screenshot: Option<PathBuf>,
    frame_times: Option<PathBuf>,
    frames: usize,
    started: Instant,
    settled_frames: usize,
    measured: Vec<(f32, f32, f32)>,
    /// Per measured frame: what the view's previous render was (see `render_kind`).
    kinds: Vec<&'static str>,
    counts: [u64; 5],
    last_frame: Option<Instant>,
    /// Bodies nudged while measuring whose refinement has not settled yet, since when.
    nudged: std::collections::HashMap<u64, Instant>,
    /// From a nudge to its body at rest again (ms), per settled refinement.
    settle_ms: Vec<f32>,
    screenshot_asked: bool,
    shot: std::sync::Arc<std::sync::Mutex<Option<std::sync::Arc<egui::ColorImage>>>>,
}

const TIMEOUT: Duration = Duration::from_secs(240);

/// The `p` quantile of `values` by nearest rank (NaN, written as `null`, when there are none).
fn quantile(values: &mut [f32], p: f32) -> f32 {
    posa::math::quantile(values, p).unwrap_or(f32::NAN)
}

impl Scripted {
    /// Wraps an app with the script the arguments ask for.
    pub fn new(app: App, args: &EditorArgs) -> Self {
        let poses = args
            .poses
            .as_deref()
            .unwrap_or(
                "sit_upright,lie_back,stand_arms_down,sit_relaxed,stand_hands_on_hips,sit_reclined",
            )
            .split(',')
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
            .collect();
        Self {
            app,
            phase: Phase::WaitField,
            populate: args.populate,
            poses,
            place: args.place.clone(),
            camera: args.camera.clone(),
            screenshot: args.screenshot.clone(),
            frame_times: args.frame_times.clone(),
            frames: args.frames.max(10),
            started: Instant::now(),
            settled_frames: 0,
            measured: Vec::new(),
            kinds: Vec::new(),
            counts: [0; 5],
            last_frame: None,
            nudged: std::collections::HashMap::new(),
            settle_ms: Vec::new(),
            screenshot_asked: false,
            shot: Default::default(),
        }
    }

    fn fail(&self, why: &str) -> ! {
        eprintln!(
            "posa editor script: {why} (phase {:?}, after {:.0} s)",
            self.phase,
            self.started.elapsed().as_secs_f32()
        );
        for m in &self.app.messages {
            eprintln!("  message: {}", m.text);
        }
        std::process::exit(3);
    }

    /// What the 3D view rendered since the last call (the renders of the interval just ended).
    fn render_kind(&mut self) -> &'static str {
        use crate::ui::viewport::resources::RENDER_COUNTS;
        let now: [u64; 5] =
            std::array::from_fn(|k| RENDER_COUNTS[k].load(std::sync::atomic::Ordering::Relaxed));
        let d: [u64; 5] = std::array::from_fn(|k| now[k] - self.counts[k]);
        self.counts = now;
        match d {
            [_, 0, 0, 0, 0] => "skipped",
            [_, _, 0, 0, 0] => "whole",
            [_, 0, _, 0, 0] => "over_layer",
            [_, 0, 0, _, 0] => "layer_redrawn",
            [_, 0, 0, 0, _] => "base_redrawn",
            _ => "several",
        }
    }

    fn write_frame_times(&self, path: &std::path::Path, size: egui::Vec2) {
        let pct = |k: usize, p: f32| {
            let mut v: Vec<f32> = self
                .measured
                .iter()
                .map(|m| [m.0, m.1, m.2][k])
                .filter(|x| x.is_finite())
                .collect();
            quantile(&mut v, p)
        };
        let mut settle = self.settle_ms.clone();
        let json = serde_json::json!({
            "frames": self.measured.len(),
            "bodies": self.app.project.bodies.len(),
            "window_points": [size.x, size.y],
            "refinements_finished": self.app.refinements,
            "ui_ms": {"p50": pct(0, 0.5), "p95": pct(0, 0.95), "max": pct(0, 1.0)},
            "cpu_usage_ms": {"p50": pct(1, 0.5), "p95": pct(1, 0.95), "max": pct(1, 1.0)},
            "interval_ms": {"p50": pct(2, 0.5), "p95": pct(2, 0.95), "max": pct(2, 1.0)},
            "settle_ms": {
                "count": settle.len(),
                "p50": quantile(&mut settle, 0.5),
                "p95": quantile(&mut settle, 0.95),
                "max": quantile(&mut settle, 1.0),
            },
            "per_frame": {
                "interval_ms": self.measured.iter().map(|m| m.2).collect::<Vec<_>>(),
                "cpu_usage_ms": self.measured.iter().map(|m| m.1).collect::<Vec<_>>(),
                "view": self.kinds,
            },
            "note": "ui_ms: App::ui on the UI thread; cpu_usage_ms: eframe's whole frame on the UI thread (egui, tessellation, wgpu submission) as frame.info().cpu_usage reports it; interval_ms: between frames (includes present and vsync); settle_ms: from a nudge of a body to the body at rest again (the worker's refinement: the start height, then refine_near's local candidates and Levenberg-Marquardt, the check and the observed features, after any refinement queued before it), for the nudges that settled while measuring; per_frame.view: what the 3D view's render in the interval was (skipped, whole, moving over the static layer, over a redrawn layer, over a redrawn layer and base)",
        });
        let text = serde_json::to_string_pretty(&json).unwrap_or_default();
        if let Err(e) = posa::atomic::write_atomic(path, text.as_bytes()) {
            self.fail(&format!("writing {}: {e}", path.display()));
        }
        println!("{text}");
    }
}

impl eframe::App for Scripted {
    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        eframe::App::clear_color(&self.app, visuals)
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        let t0 = Instant::now();
        eframe::App::ui(&mut self.app, ui, frame);
        let ui_ms = t0.elapsed().as_secs_f32() * 1e3;
        if self.started.elapsed() > TIMEOUT && self.phase != Phase::Done {
            self.fail("timed out");
        }
        ctx.request_repaint();
        match self.phase {
            Phase::WaitField => {
                // a scene that cannot be opened ends the run at once, with an error status
                if let super::app::FieldState::Failed(why) = &self.app.field {
                    self.fail(&format!("the scene did not load: {why}"));
                }
                if self.app.field == super::app::FieldState::Ready && self.app.scene.is_some() {
                    for spec in self.place.clone() {
                        if let Err(e) = self.app.place_spec(&spec) {
                            self.fail(&e);
                        }
                    }
                    if let Some(c) = self.camera.clone() {
                        let (angles, part) =
                            c.split_once('@').map(|(a, p)| (a, Some(p))).unwrap_or((&c, None));
                        if let Some(part) = part {
                            match self.app.part_top(part) {
                                Some(t) => self.app.camera.target = t,
                                None => self.fail(&format!(
                                    "--camera {c}: the scene has no part or class `{part}`"
                                )),
                            }
                        }
                        let v: Vec<f32> =
                            angles.split(',').filter_map(|x| x.trim().parse().ok()).collect();
                        if v.len() != 3 {
                            self.fail(&format!("--camera {c}: expected YAW,PITCH,DISTANCE"));
                        }
                        self.app.camera.yaw = v[0].to_radians();
                        self.app.camera.pitch = v[1].to_radians();
                        self.app.camera.distance = v[2];
                    }
                    self.phase = match self.populate {
                        Some(n) if n > 0 => {
                            let names: Vec<String> =
                                self.app.library.poses().iter().map(|p| p.name.clone()).collect();
                            self.app.populate_poses =
                                names.iter().map(|n| self.poses.contains(n)).collect();
                            if !self.app.populate_poses.iter().any(|b| *b) {
                                self.fail(&format!(
                                    "none of the poses {:?} is in the library",
                                    self.poses
                                ));
                            }
                            self.app.populate_count = n;
                            self.app.populate();
                            Phase::Populating
                        }
                        _ => Phase::Settling,
                    };
                }
            }
            Phase::Populating => {
                if self.app.populating.is_none() && self.app.settled() {
                    self.phase = Phase::Settling;
                }
            }
            Phase::Settling => {
                let colored = self.app.views.values().all(|v| v.contact.is_some());
                if self.app.settled() && colored {
                    self.settled_frames += 1;
                } else {
                    self.settled_frames = 0;
                }
                if self.settled_frames > 20 {
                    self.phase = if self.frame_times.is_some() {
                        Phase::Measuring
                    } else if self.screenshot.is_some() {
                        Phase::Screenshot
                    } else {
                        Phase::Done
                    };
                }
            }
            Phase::Measuring => {
                if self.last_frame.is_none() {
                    self.render_kind(); // the renders before measuring
                }
                let now = Instant::now();
                let interval =
                    self.last_frame.map(|t| (now - t).as_secs_f32() * 1e3).unwrap_or(f32::NAN);
                self.last_frame = Some(now);
                let cpu = frame.info().cpu_usage.map(|s| s * 1e3).unwrap_or(f32::NAN);
                self.measured.push((ui_ms, cpu, interval));
                let kind = self.render_kind();
                self.kinds.push(kind);
                // how long the nudged bodies took to come to rest again (a nudge of a body
                // still refining restarts it, and its time counts from the later nudge)
                let app = &self.app;
                let settled: Vec<u64> = self
                    .nudged
                    .keys()
                    .copied()
                    .filter(|id| app.views.get(id).is_some_and(|v| v.state == BodyState::Idle))
                    .collect();
                for id in settled {
                    if let Some(t) = self.nudged.remove(&id) {
                        self.settle_ms.push((now - t).as_secs_f32() * 1e3);
                    }
                }
                // keep the worker busy: nudge a body every few frames, as a drag would
                let ids: Vec<u64> = self.app.project.bodies.iter().map(|b| b.id).collect();
                let k = self.measured.len();
                if !ids.is_empty() && k.is_multiple_of(8) {
                    let id = ids[(k / 8) % ids.len()];
                    if let Some(b) = self.app.project.body_mut(id) {
                        let s = if (k / 8).is_multiple_of(2) { 0.05 } else { -0.05 };
                        b.params.transl.x += s;
                    }
                    self.app.sync_views();
                    self.app.refine(id);
                    self.nudged.insert(id, now);
                }
                if self.measured.len() >= self.frames {
                    let size = ctx.content_rect().size();
                    if let Some(p) = self.frame_times.clone() {
                        self.write_frame_times(&p, size);
                    }
                    self.phase =
                        if self.screenshot.is_some() { Phase::Settling } else { Phase::Done };
                    self.frame_times = None;
                    self.settled_frames = 0;
                }
            }
            Phase::Screenshot => {
                if !self.screenshot_asked {
                    let slot = self.shot.clone();
                    let waker = ctx.clone();
                    ctx.request_screenshot(move |image| {
                        *slot.lock().unwrap_or_else(|e| e.into_inner()) = Some(image);
                        waker.request_repaint();
                    });
                    self.screenshot_asked = true;
                }
                let shot = self.shot.lock().unwrap_or_else(|e| e.into_inner()).take();
                if let Some(image) = shot {
                    let path = self.screenshot.clone().expect("phase needs a path");
                    let [w, h] = image.size;
                    let rgba: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_array()).collect();
                    let Some(img) = image::RgbaImage::from_raw(w as u32, h as u32, rgba) else {
                        self.fail("the screenshot has the wrong size");
                    };
                    let mut bytes = Vec::new();
                    if let Err(e) =
                        img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
                    {
                        self.fail(&format!("encoding the screenshot: {e}"));
                    }
                    if let Err(e) = posa::atomic::write_atomic(&path, &bytes) {
                        self.fail(&format!("writing {}: {e}", path.display()));
                    }
                    println!("screenshot {}x{} written to {}", w, h, path.display());
                    self.phase = Phase::Done;
                }
            }
            Phase::Done => ctx.send_viewport_cmd(egui::ViewportCommand::Close),
        }
    }
}
