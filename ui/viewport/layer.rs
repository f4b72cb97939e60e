//! Which draws of a frame are moving, for the static layer of the viewport.
//!
//! On a software rasteriser a frame of the demo room with ten bodies costs about 115 ms, nearly
//! all of it bodies that did not move (BENCHMARKS.md, "the static layer"). While the camera
//! stands still, the draws that changed within the last [`MOVING_RENDERS`] renders (a body the
//! worker refines, one being dragged) are drawn every frame over a cached picture, colour and
//! depth, of the rest; the picture is redrawn only when the camera or the still draws change.
//! This module decides the split from plain data; `resources` keeps the textures.

use super::ViewFrame;
use std::collections::{HashMap, HashSet};

/// A draw that changed within this many renders counts as moving: long enough that a body the
/// worker refines (a step every few frames) stays in the moving set until it settles, so the
/// layer is not redrawn on every step.
pub const MOVING_RENDERS: u64 = 30;

/// Draws over the layer that have come to rest, tolerated before it takes them back.
const RESTED: usize = 2;

/// How one render should be made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Plan {
    /// Draw everything (the camera moved, nothing moves, or everything does).
    Full,
    /// Draw the still draws into the layer if its key differs from `key`, copy the layer into
    /// the target, and draw the moving ones over it.
    Layered {
        /// Indices into the frame's draws that go into the layer.
        still: Vec<usize>,
        /// Indices of the draws drawn over it.
        moving: Vec<usize>,
        /// What the layer must show: equal keys, equal layers.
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
#[derive(Debug, Default)]
pub struct Motion {
    renders: u64,
    seen: HashMap<u64, Seen>,
    globals: Vec<u8>,
    /// The draws (mesh ids) drawn over the layer. A draw that stops moving stays here until
    /// the layer is redrawn for another reason: taking it back in would cost a redraw itself.
    over: HashSet<u64>,
}

impl Motion {
    /// Records the render of `view` and returns its plan.
    pub fn plan(&mut self, view: &ViewFrame) -> Plan {
        self.renders += 1;
        let now = self.renders;
        let mut recent = HashSet::new();
        for (i, d) in view.draws.iter().enumerate() {
            let state = view.draw_signature(i);
            let seen =
                self.seen.entry(d.mesh.id).or_insert(Seen { state: Vec::new(), moving_until: 0 });
            // a new draw counts as a change: a dropped body is refined next
            if seen.state != state {
                seen.state = state;
                seen.moving_until = now + MOVING_RENDERS;
            }
            if seen.moving_until > now {
                recent.insert(d.mesh.id);
            }
        }
        self.seen.retain(|id, _| view.draws.iter().any(|d| d.mesh.id == *id));
        self.over.retain(|id| self.seen.contains_key(id));
        let globals = view.globals_signature();
        let camera_still = globals == self.globals;
        self.globals = globals;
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
        let (moving, still): (Vec<usize>, Vec<usize>) =
            (0..view.draws.len()).partition(|&i| self.over.contains(&view.draws[i].mesh.id));
        if still.is_empty() {
            return Plan::Full;
        }
        let mut key = self.globals.clone();
        for &i in &still {
            key.extend_from_slice(&view.draw_signature(i));
        }
        Plan::Layered { still, moving, key }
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
            }),
            object: ObjectUniform {
                world_from_local: glam::Mat4::from_translation(glam::Vec3::X * x)
                    .to_cols_array_2d(),
                rim: [0.0; 4],
                flags: [0.0, 1.0, 0.0, 0.0],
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

    fn moving(p: &Plan) -> Option<Vec<usize>> {
        match p {
            Plan::Full => None,
            Plan::Layered { moving, .. } => Some(moving.clone()),
        }
    }

    #[test]
    fn a_moving_body_is_drawn_over_a_layer_of_the_rest_until_the_camera_moves() {
        let mut m = Motion::default();
        let mut xs = vec![0.0; 4];
        // the first frames: everything is new, so everything is drawn
        assert_eq!(m.plan(&frame(&xs, 5.0)), Plan::Full);
        for _ in 0..MOVING_RENDERS {
            m.plan(&frame(&xs, 5.0));
        }
        // body 2 (draw 3) moves: it alone is drawn over the layer, whose key stays the same
        // while it moves
        let mut keys = Vec::new();
        for step in 0..5 {
            xs[2] = 0.1 * (step + 1) as f32;
            let p = m.plan(&frame(&xs, 5.0));
            assert_eq!(moving(&p), Some(vec![3]), "step {step}");
            if let Plan::Layered { still, key, .. } = p {
                assert_eq!(still, vec![0, 1, 2, 4]);
                keys.push(key);
            }
        }
        assert!(keys.windows(2).all(|w| w[0] == w[1]));
        // another body starts moving: both are drawn over a new layer
        xs[0] = 1.0;
        let p = m.plan(&frame(&xs, 5.0));
        assert_eq!(moving(&p), Some(vec![1, 3]));
        assert!(matches!(&p, Plan::Layered { key, .. } if *key != keys[0]));
        // the camera moves: everything is drawn
        assert_eq!(m.plan(&frame(&xs, 6.0)), Plan::Full);
    }

    #[test]
    fn bodies_at_rest_go_back_into_the_layer() {
        let mut m = Motion::default();
        let mut xs = vec![0.0; 6];
        for _ in 0..=MOVING_RENDERS {
            m.plan(&frame(&xs, 5.0));
        }
        // four bodies move once, then body 5 keeps moving
        for (i, x) in xs.iter_mut().enumerate().take(4) {
            *x = 1.0 + i as f32;
        }
        assert_eq!(moving(&m.plan(&frame(&xs, 5.0))), Some(vec![1, 2, 3, 4]));
        let mut last = None;
        for step in 0..=MOVING_RENDERS {
            xs[5] = 0.01 * step as f32;
            last = moving(&m.plan(&frame(&xs, 5.0)));
        }
        // the four came to rest and the layer took them back
        assert_eq!(last, Some(vec![6]));
    }

    #[test]
    fn a_frame_where_everything_moves_is_drawn_whole() {
        let mut m = Motion::default();
        for step in 0..40 {
            let x = step as f32;
            let mut f = frame(&[x, x], 5.0);
            // the scene changes too (a relabelled part)
            Arc::make_mut(&mut f.draws[0].mesh).generation = step;
            assert_eq!(m.plan(&f), Plan::Full, "step {step}");
        }
    }
}
