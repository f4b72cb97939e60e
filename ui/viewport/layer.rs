//! Which draws of a frame are moving, for the static layers of the viewport.
//!
//! On a software rasteriser a frame of the demo room with ten bodies costs about 115 ms, nearly
//! all of it draws that did not move (BENCHMARKS.md, "the static layer"). While the camera
//! stands still, the draws that changed within the last [`MOVING_FRAMES`] frames (a body the
//! worker refines, one being dragged) are drawn every frame over a cached picture, colour and
//! depth, of the rest. That picture is itself made in two levels: the *base*, the scene and the
//! grid, which only the camera or the scene changes, and the *layer*, the base with the still
//! bodies drawn over it, redrawn when a still body starts moving (a copy of the base and a few
//! bodies, not the room again). Still bodies of few triangles in all
//! ([`OVER_BASE_TRIANGLES`]) skip the layer and are drawn over the base with the moving ones.
//! This module decides the split from plain data; `resources` keeps the textures.

use super::ViewFrame;
use std::collections::{HashMap, HashSet};

/// A draw that changed within this many frames of the viewport counts as moving: long enough
/// that a body the worker refines (a step every few frames) stays in the moving set until it
/// settles, so the layer is not redrawn on every step. Frames, not renders: renders are sparse
/// when little moves, and a body that moved 30 renders ago may have been still for seconds.
pub const MOVING_FRAMES: u64 = 30;

/// Draws over the layer that have come to rest, tolerated before it takes them back.
const RESTED: usize = 2;

/// Still bodies of fewer than this many triangles in all are drawn over the base on every render
/// instead of into a layer of their own: bodies drawn as one mesh cost lavapipe about 0.4 ms a
/// thousand triangles (ten level-2 bodies, 17 000 triangles: 4 ms), while redrawing the layer
/// whenever another body starts moving costs two more copies of the view and a frame that
/// stands out (BENCHMARKS.md, editor frame time: the per-draw cost and the layer plan). Bodies
/// seen whole, near the camera (27 000 triangles each), go into the layer.
pub const OVER_BASE_TRIANGLES: usize = 20_000;

/// How one render should be made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Plan {
    /// Draw everything (the camera moved, nothing moves, or everything does).
    Full,
    /// Draw the base draws (and the grid) into the base if its key differs from `base_key`;
    /// draw the still draws over a copy of the base into the layer if its key differs from
    /// `key`; copy the layer into the target and draw the moving ones over it.
    Layered {
        /// Indices into the frame's draws that go into the base: the still scene draws.
        base: Vec<usize>,
        /// The still draws that go into the layer over the base: the bodies at rest.
        still: Vec<usize>,
        /// Indices of the draws drawn over the layer.
        moving: Vec<usize>,
        /// What the base must show: equal keys, equal bases.
        base_key: Vec<u8>,
        /// What the layer must show (it starts with `base_key`).
        key: Vec<u8>,
    },
}

#[derive(Debug)]
struct Seen {
    state: Vec<u8>,
    moving_until: u64,
}

/// Remembers each draw's last state and when it last changed, and which draws the layer
/// leaves out.
#[derive(Debug)]
pub struct Motion {
    frames: u64,
    seen: HashMap<u64, Seen>,
    globals: Vec<u8>,
    /// The draws (mesh ids) drawn over the layer. A draw that stops moving stays here until
    /// the layer is redrawn for another reason: taking it back in would cost a redraw itself.
    over: HashSet<u64>,
    /// Still bodies of fewer triangles are drawn over the base every render (see
    /// [`OVER_BASE_TRIANGLES`], the default).
    pub over_base_triangles: usize,
}

impl Default for Motion {
    fn default() -> Self {
        Self {
            frames: 0,
            seen: HashMap::new(),
            globals: Vec::new(),
            over: HashSet::new(),
            over_base_triangles: OVER_BASE_TRIANGLES,
        }
    }
}

impl Motion {
    /// Counts a frame of the viewport that was not rendered (it showed what it showed).
    pub fn tick(&mut self) {
        self.frames += 1;
    }

    /// Records the render of `view` (a frame too) and returns its plan.
    pub fn plan(&mut self, view: &ViewFrame) -> Plan {
        self.frames += 1;
        let now = self.frames;
        let globals = view.globals_signature();
        let camera_still = globals == self.globals;
        self.globals = globals;
        let mut recent = HashSet::new();
        for (i, d) in view.draws.iter().enumerate() {
            let state = view.draw_signature(i);
            let seen =
                self.seen.entry(d.mesh.id).or_insert(Seen { state: Vec::new(), moving_until: 0 });
            // a new draw counts as a change: a dropped body is refined next
            if seen.state != state {
                seen.state = state;
                seen.moving_until = now + MOVING_FRAMES;
            }
            if !camera_still {
                // the whole frame is drawn now, so whatever changed with it has been drawn:
                // motion is counted afresh from here (else every draw that appeared with the
                // view, the room and all its bodies, would count as moving for the next
                // frames, and those renders would all be whole)
                seen.moving_until = 0;
            }
            if seen.moving_until > now {
                recent.insert(d.mesh.id);
            }
        }
        self.seen.retain(|id, _| view.draws.iter().any(|d| d.mesh.id == *id));
        self.over.retain(|id| self.seen.contains_key(id));
        if !camera_still || recent.is_empty() {
            self.over.clear();
            return Plan::Full;
        }
        // Redraw the layer with what moves now when a draw in it moved (it must be redrawn
        // anyway), when nothing would be left in it, or when more than a few draws drawn over
        // it have come to rest (each costs a body's draw on every frame).
        let rested = self.over.len().saturating_sub(recent.len());
        if !recent.is_subset(&self.over) || self.over.len() >= view.draws.len() || rested > RESTED {
            self.over = recent;
        }
        let (mut moving, resting): (Vec<usize>, Vec<usize>) =
            (0..view.draws.len()).partition(|&i| self.over.contains(&view.draws[i].mesh.id));
        if resting.is_empty() {
            return Plan::Full;
        }
        let (base, mut still): (Vec<usize>, Vec<usize>) =
            resting.into_iter().partition(|&i| view.draws[i].is_scene());
        let still_triangles: usize =
            still.iter().map(|&i| view.draws[i].mesh.indices.len() / 3).sum();
        if still_triangles < self.over_base_triangles {
            // cheap enough to draw every time: no layer to redraw when one of them moves
            moving.append(&mut still);
            moving.sort_unstable();
        }
        let mut base_key = self.globals.clone();
        for &i in &base {
            base_key.extend_from_slice(&view.draw_signature(i));
        }
        let mut key = base_key.clone();
        key.push(0xff); // the base's draws end here
        for &i in &still {
            key.extend_from_slice(&view.draw_signature(i));
        }
        Plan::Layered { base, still, moving, base_key, key }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ui::viewport::shaders::{FrameUniform, GridUniform, ObjectUniform};
    use crate::ui::viewport::{Draw, MeshData};
    use bytemuck::Zeroable;
    use std::sync::Arc;

    fn frame(bodies_x: &[f32], eye: f32) -> ViewFrame {
        let draw = |id: u64, x: f32| Draw {
            mesh: Arc::new(MeshData {
                id,
                generation: 1,
                vertices: Vec::new(),
                indices: Vec::new(),
                textures: None,
            }),
            object: ObjectUniform {
                world_from_local: glam::Mat4::from_translation(glam::Vec3::X * x)
                    .to_cols_array_2d(),
                rim: [0.0; 4],
                // draw 0 (id 1) is the scene
                flags: [if id == 1 { 1.0 } else { 0.0 }, 1.0, 0.0, 0.0],
            },
        };
        let mut draws = vec![draw(1, 0.0)];
        draws.extend(bodies_x.iter().enumerate().map(|(i, &x)| draw(10 + i as u64, x)));
        let mut f = FrameUniform::zeroed();
        f.eye = [eye, 0.0, 0.0, 1.0];
        ViewFrame {
            frame: f,
            draws,
            grid: GridUniform::zeroed(),
            show_grid: true,
            background: [0.0; 3],
        }
    }

    /// Motion that keeps every still body in the layer (the tests' meshes have no triangles).
    fn layered() -> Motion {
        Motion { over_base_triangles: 0, ..Motion::default() }
    }

    fn moving(p: &Plan) -> Option<Vec<usize>> {
        match p {
            Plan::Full => None,
            Plan::Layered { moving, .. } => Some(moving.clone()),
        }
    }

    #[test]
    fn a_moving_body_is_drawn_over_a_layer_of_the_rest_until_the_camera_moves() {
        let mut m = layered();
        let mut xs = vec![0.0; 4];
        // the first frame: everything is new and the camera too, so everything is drawn
        assert_eq!(m.plan(&frame(&xs, 5.0)), Plan::Full);
        // body 2 (draw 3) moves: it alone is drawn over the layer, whose key stays the same
        // while it moves
        let mut keys = Vec::new();
        for step in 0..5 {
            xs[2] = 0.1 * (step + 1) as f32;
            let p = m.plan(&frame(&xs, 5.0));
            assert_eq!(moving(&p), Some(vec![3]), "step {step}");
            if let Plan::Layered { base, still, base_key, key, .. } = p {
                assert_eq!(base, vec![0]);
                assert_eq!(still, vec![1, 2, 4]);
                keys.push((base_key, key));
            }
        }
        assert!(keys.windows(2).all(|w| w[0] == w[1]));
        // another body starts moving: both are drawn over a new layer on the same base
        xs[0] = 1.0;
        let p = m.plan(&frame(&xs, 5.0));
        assert_eq!(moving(&p), Some(vec![1, 3]));
        let Plan::Layered { base_key, key, .. } = &p else { panic!("{p:?}") };
        assert_eq!(*base_key, keys[0].0, "the scene's base is kept");
        assert_ne!(*key, keys[0].1, "the layer of still bodies is redrawn");
        // the camera moves: everything is drawn
        assert_eq!(m.plan(&frame(&xs, 6.0)), Plan::Full);
        // and what moved before counts as still: the next body to move is drawn alone
        xs[3] = 2.0;
        assert_eq!(moving(&m.plan(&frame(&xs, 6.0))), Some(vec![4]));
    }

    #[test]
    fn motion_is_counted_in_frames_shown_not_in_renders() {
        let mut m = layered();
        let mut xs = vec![0.0; 3];
        m.plan(&frame(&xs, 5.0));
        xs[0] = 1.0;
        assert_eq!(moving(&m.plan(&frame(&xs, 5.0))), Some(vec![1]));
        // frames go by with nothing new to draw
        for _ in 0..MOVING_FRAMES {
            m.tick();
        }
        // body 0 has been still for a while: the next mover is drawn alone, and since body 0
        // is the only one drawn over the layer, the layer is redrawn without either
        xs[1] = 1.0;
        assert_eq!(moving(&m.plan(&frame(&xs, 5.0))), Some(vec![2]));
    }

    #[test]
    fn a_body_dropped_into_a_still_view_is_drawn_over_the_layer() {
        let mut m = layered();
        m.plan(&frame(&[0.0, 1.0], 5.0));
        // a new draw while the camera stands still counts as a change
        assert_eq!(moving(&m.plan(&frame(&[0.0, 1.0, 2.0], 5.0))), Some(vec![3]));
    }

    #[test]
    fn bodies_at_rest_go_back_into_the_layer() {
        let mut m = layered();
        let mut xs = vec![0.0; 6];
        for _ in 0..=MOVING_FRAMES {
            m.plan(&frame(&xs, 5.0));
        }
        // four bodies move once, then body 5 keeps moving
        for (i, x) in xs.iter_mut().enumerate().take(4) {
            *x = 1.0 + i as f32;
        }
        assert_eq!(moving(&m.plan(&frame(&xs, 5.0))), Some(vec![1, 2, 3, 4]));
        let mut last = None;
        for step in 0..=MOVING_FRAMES {
            xs[5] = 0.01 * step as f32;
            last = moving(&m.plan(&frame(&xs, 5.0)));
        }
        // the four came to rest and the layer took them back
        assert_eq!(last, Some(vec![6]));
    }

    #[test]
    fn cheap_still_bodies_are_drawn_over_the_base_and_need_no_layer() {
        let mut m = Motion::default();
        let mut xs = vec![0.0; 4];
        m.plan(&frame(&xs, 5.0));
        xs[2] = 1.0;
        let p = m.plan(&frame(&xs, 5.0));
        let Plan::Layered { base, still, moving, .. } = &p else { panic!("{p:?}") };
        assert_eq!((base.as_slice(), still.as_slice()), (&[0][..], &[][..]));
        assert_eq!(*moving, vec![1, 2, 3, 4]);
    }

    #[test]
    fn a_frame_where_everything_moves_is_drawn_whole() {
        let mut m = layered();
        for step in 0..40 {
            let x = step as f32;
            let mut f = frame(&[x, x], 5.0);
            // the scene changes too (a relabelled part)
            Arc::make_mut(&mut f.draws[0].mesh).generation = step;
            assert_eq!(m.plan(&f), Plan::Full, "step {step}");
        }
    }
}
