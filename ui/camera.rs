//! The viewport's orbit camera: a target point, a distance and two angles, in the library's
//! world frame (y up, metres, radians). Orbit, pan, zoom, framing, the standard views, and the
//! ray under a pixel for picking.

use glam::{Mat4, Vec2, Vec3};

/// Views along the axes, as Blender's numpad keys give them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StandardView {
    /// Looking along -Z.
    Front,
    /// Looking along -X.
    Side,
    /// Looking down.
    Top,
}

/// An orbit camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    /// The point orbited.
    pub target: Vec3,
    /// From the target to the eye (metres).
    pub distance: f32,
    /// Turn about +Y (radians; 0 looks along -Z).
    pub yaw: f32,
    /// Elevation (radians; positive looks down).
    pub pitch: f32,
    /// Vertical field of view (radians).
    pub fov_y: f32,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        Self {
            target: Vec3::new(0.0, 0.8, 0.0),
            distance: 6.0,
            yaw: 0.6,
            pitch: 0.55,
            fov_y: 45f32.to_radians(),
        }
    }
}

const PITCH_LIMIT: f32 = 1.55;

impl OrbitCamera {
    /// The eye's position.
    pub fn eye(&self) -> Vec3 {
        let dir = Vec3::new(
            self.yaw.sin() * self.pitch.cos(),
            self.pitch.sin(),
            self.yaw.cos() * self.pitch.cos(),
        );
        self.target + dir * self.distance
    }

    /// World to view.
    pub fn view_from_world(&self) -> Mat4 {
        let up = if self.pitch.abs() > PITCH_LIMIT - 1e-3 {
            Vec3::new(-self.yaw.sin(), 0.0, -self.yaw.cos())
        } else {
            Vec3::Y
        };
        glam::camera::rh::view::look_at_mat4(self.eye(), self.target, up)
    }

    /// View to clip (wgpu depth 0..1) for an aspect ratio.
    pub fn clip_from_view(&self, aspect: f32) -> Mat4 {
        let near = (self.distance * 0.005).clamp(0.005, 0.1);
        glam::camera::rh::proj::directx::perspective(self.fov_y, aspect.max(1e-3), near, 500.0)
    }

    /// World to clip.
    pub fn clip_from_world(&self, aspect: f32) -> Mat4 {
        self.clip_from_view(aspect) * self.view_from_world()
    }

    /// Turns the camera by a mouse drag (pixels).
    pub fn orbit(&mut self, delta: Vec2) {
        self.yaw -= delta.x * 0.008;
        self.pitch = (self.pitch + delta.y * 0.008).clamp(-PITCH_LIMIT, PITCH_LIMIT);
    }

    /// Moves the target in the view plane by a drag of `delta` pixels in a view `height`
    /// pixels tall, so that the point under the cursor follows it.
    pub fn pan(&mut self, delta: Vec2, height: f32) {
        let per_pixel = 2.0 * self.distance * (self.fov_y * 0.5).tan() / height.max(1.0);
        let view = self.view_from_world().inverse();
        let right = view.transform_vector3(Vec3::X);
        let up = view.transform_vector3(Vec3::Y);
        self.target += (-right * delta.x + up * delta.y) * per_pixel;
    }

    /// Zooms by a factor (>1 moves closer).
    pub fn zoom(&mut self, factor: f32) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance / factor).clamp(0.2, 200.0);
        }
    }

    /// Aims at a box so that it fills the view.
    pub fn frame(&mut self, lo: Vec3, hi: Vec3) {
        if !(lo.is_finite() && hi.is_finite()) || lo.cmpgt(hi).any() {
            return;
        }
        self.target = (lo + hi) * 0.5;
        let radius = ((hi - lo).length() * 0.5).max(0.1);
        self.distance = (radius / (self.fov_y * 0.5).sin() * 1.05).clamp(0.2, 200.0);
    }

    /// Switches to a standard view, keeping the target and distance.
    pub fn standard(&mut self, view: StandardView) {
        (self.yaw, self.pitch) = match view {
            StandardView::Front => (0.0, 0.0),
            StandardView::Side => (std::f32::consts::FRAC_PI_2, 0.0),
            StandardView::Top => (0.0, PITCH_LIMIT),
        };
    }

    /// The ray through a point of the view (pixels from its top-left corner, view `size`):
    /// origin and unit direction.
    pub fn ray(&self, pixel: Vec2, size: Vec2) -> (Vec3, Vec3) {
        let ndc =
            Vec2::new(2.0 * pixel.x / size.x.max(1.0) - 1.0, 1.0 - 2.0 * pixel.y / size.y.max(1.0));
        let world_from_clip = self.clip_from_world(size.x / size.y.max(1.0)).inverse();
        let near = world_from_clip.project_point3(ndc.extend(0.0));
        let far = world_from_clip.project_point3(ndc.extend(1.0));
        let dir = (far - near).normalize_or(Vec3::NEG_Z);
        (near, dir)
    }

    /// Where a world point lands in the view (pixels), if in front of the camera.
    pub fn project(&self, p: Vec3, size: Vec2) -> Option<Vec2> {
        let clip = self.clip_from_world(size.x / size.y.max(1.0)) * p.extend(1.0);
        (clip.w > 1e-6).then(|| {
            let ndc = clip.truncate() / clip.w;
            Vec2::new((ndc.x + 1.0) * 0.5 * size.x, (1.0 - ndc.y) * 0.5 * size.y)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ray_through_a_projected_point_passes_through_it() {
        let cam = OrbitCamera::default();
        let size = Vec2::new(1280.0, 720.0);
        for p in [Vec3::new(0.3, 0.2, -0.4), Vec3::new(-1.0, 1.5, 0.5), cam.target] {
            let px = cam.project(p, size).unwrap();
            let (o, d) = cam.ray(px, size);
            let closest = o + d * (p - o).dot(d);
            assert!((closest - p).length() < 1e-3, "{p} -> {closest}");
        }
        let (o, d) = cam.ray(size * 0.5, size);
        assert!((o + d * (cam.target - o).dot(d) - cam.target).length() < 1e-3);
    }

    #[test]
    fn framing_puts_the_box_in_view_and_controls_stay_finite() {
        let mut cam = OrbitCamera::default();
        cam.frame(Vec3::new(-2.0, 0.0, -3.0), Vec3::new(2.0, 2.5, 3.0));
        let size = Vec2::new(800.0, 800.0);
        for c in [Vec3::new(-2.0, 0.0, -3.0), Vec3::new(2.0, 2.5, 3.0)] {
            let px = cam.project(c, size).unwrap();
            assert!(px.x > -1.0 && px.x < 801.0 && px.y > -1.0 && px.y < 801.0, "{px}");
        }
        cam.orbit(Vec2::new(1e6, 1e6));
        cam.zoom(f32::NAN);
        cam.zoom(0.0);
        cam.pan(Vec2::new(10.0, -5.0), 0.0);
        cam.standard(StandardView::Top);
        assert!(cam.view_from_world().is_finite() && cam.eye().is_finite());
        cam.frame(Vec3::splat(f32::NAN), Vec3::ONE);
        assert!(cam.target.is_finite());
    }

    #[test]
    fn pan_keeps_the_point_under_the_cursor() {
        let mut cam = OrbitCamera::default();
        let size = Vec2::new(1000.0, 600.0);
        let before = cam.project(cam.target, size).unwrap();
        let target = cam.target;
        cam.pan(Vec2::new(50.0, 20.0), size.y);
        let after = cam.project(target, size).unwrap();
        assert!((after - before - Vec2::new(50.0, 20.0)).length() < 0.5, "{before} {after}");
    }
}
