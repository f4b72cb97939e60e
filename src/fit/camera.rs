//! A calibrated pinhole camera in the scene: intrinsics (pixels) and its pose in the world frame.
//!
//! The camera frame is OpenCV's: x right, y down, z forward (the viewing direction), so that a
//! point in front of the camera has z > 0 and projects to `u = fx x / z + cx`,
//! `v = fy y / z + cy` with the origin at the image's top-left corner, which is what OpenPose's
//! keypoints use.
//!
//! The camera file is JSON:
//!
//! ```json
//! {"width": 1280, "height": 720, "fx": 1000, "fy": 1000, "cx": 640, "cy": 360,
//!  "position": [1.0, 1.6, 0.5], "look_at": [3.0, 0.9, 3.0], "up": [0, 1, 0]}
//! ```
//!
//! or, instead of `look_at` (and `up`), `"rotation": [[r00, r01, r02], [..], [..]]`: the
//! world-to-camera rotation, row by row. `position` is the camera's centre in the world
//! (metres, y-up).

use super::FitError;
use glam::{Mat3, Vec2, Vec3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A calibrated pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Image width (pixels).
    pub width: u32,
    /// Image height (pixels).
    pub height: u32,
    /// Focal length along x (pixels).
    pub fx: f32,
    /// Focal length along y (pixels).
    pub fy: f32,
    /// Principal point x (pixels).
    pub cx: f32,
    /// Principal point y (pixels).
    pub cy: f32,
    /// World-to-camera rotation (rows: the camera's x right, y down, z forward axes in the world).
    pub rotation: Mat3,
    /// The camera's centre in the world frame (metres).
    pub position: Vec3,
}

/// The camera file as written.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    width: u32,
    height: u32,
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    position: [f32; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    look_at: Option<[f32; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    up: Option<[f32; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rotation: Option<[[f32; 3]; 3]>,
}

impl Camera {
    /// A camera at `position` looking at `target`, `up` being the world direction that appears
    /// up in the image.
    pub fn look_at(
        intrinsics: [f32; 4],
        size: [u32; 2],
        position: Vec3,
        target: Vec3,
        up: Vec3,
    ) -> Result<Self, String> {
        let z = (target - position).try_normalize().ok_or("look_at is the camera's position")?;
        let x = z.cross(up).try_normalize().ok_or("the viewing direction is parallel to `up`")?;
        let y = z.cross(x);
        let [fx, fy, cx, cy] = intrinsics;
        let cam = Self {
            width: size[0],
            height: size[1],
            fx,
            fy,
            cx,
            cy,
            rotation: Mat3::from_cols(x, y, z).transpose(),
            position,
        };
        cam.validate()?;
        Ok(cam)
    }

    fn validate(&self) -> Result<(), String> {
        if self.width == 0 || self.height == 0 || self.width > 100_000 || self.height > 100_000 {
            return Err(format!("image size {}x{} is not usable", self.width, self.height));
        }
        for (name, f) in [("fx", self.fx), ("fy", self.fy)] {
            if !(f.is_finite() && f > 1.0 && f < 1e6) {
                return Err(format!("{name} = {f} is not a focal length in pixels"));
            }
        }
        for (name, c) in [("cx", self.cx), ("cy", self.cy)] {
            if !c.is_finite() {
                return Err(format!("{name} is not finite"));
            }
        }
        if !self.position.is_finite() {
            return Err("position is not finite".into());
        }
        let r = self.rotation;
        if !r.is_finite() {
            return Err("rotation is not finite".into());
        }
        let off = (r * r.transpose() - Mat3::IDENTITY).to_cols_array();
        if off.iter().any(|v| v.abs() > 1e-3) || (r.determinant() - 1.0).abs() > 1e-3 {
            return Err("rotation is not a rotation matrix (orthonormal, determinant 1)".into());
        }
        Ok(())
    }

    /// Reads a camera file (see the module docs); errors name the file.
    pub fn load(path: &Path) -> Result<Self, FitError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| FitError::Io { path: path.into(), source: e })?;
        Self::from_json(path, &text)
    }

    /// Parses a camera file's text; `path` names it in errors.
    pub fn from_json(path: &Path, text: &str) -> Result<Self, FitError> {
        let bad = |problem: String| FitError::Camera { path: path.into(), problem };
        let f: CameraFile = serde_json::from_str(text)
            .map_err(|e| bad(format!("not a camera file: {}", super::json_problem(&e, text))))?;
        let v = |a: [f32; 3]| Vec3::from_array(a);
        let intr = [f.fx, f.fy, f.cx, f.cy];
        let size = [f.width, f.height];
        let pos = v(f.position);
        match (f.look_at, f.rotation) {
            (Some(t), None) => {
                Self::look_at(intr, size, pos, v(t), f.up.map(v).unwrap_or(Vec3::Y)).map_err(bad)
            }
            (None, Some(rows)) => {
                if f.up.is_some() {
                    return Err(bad("`up` goes with `look_at`, not with `rotation`".into()));
                }
                let rotation = Mat3::from_cols(v(rows[0]), v(rows[1]), v(rows[2])).transpose();
                let cam = Self {
                    width: f.width,
                    height: f.height,
                    fx: f.fx,
                    fy: f.fy,
                    cx: f.cx,
                    cy: f.cy,
                    rotation,
                    position: pos,
                };
                cam.validate().map_err(bad)?;
                Ok(cam)
            }
            (Some(_), Some(_)) => Err(bad("give either `look_at` or `rotation`, not both".into())),
            (None, None) => Err(bad("needs `look_at` or `rotation` (the camera's pose)".into())),
        }
    }

    /// The camera file's text (with `rotation`).
    pub fn to_json(&self) -> String {
        let r = self.rotation.transpose();
        let f = CameraFile {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            position: self.position.to_array(),
            look_at: None,
            up: None,
            rotation: Some([r.x_axis.to_array(), r.y_axis.to_array(), r.z_axis.to_array()]),
        };
        serde_json::to_string_pretty(&f).expect("serialisable")
    }

    /// The viewing direction (the camera's +z) in the world.
    pub fn forward(&self) -> Vec3 {
        self.rotation.row(2)
    }

    /// A world point in the camera frame.
    pub fn to_camera(&self, p: Vec3) -> Vec3 {
        self.rotation * (p - self.position)
    }

    /// The pixel a world point projects to; `None` behind (or within 1 cm of) the camera plane.
    pub fn project(&self, p: Vec3) -> Option<Vec2> {
        let c = self.to_camera(p);
        (c.z > 0.01)
            .then(|| Vec2::new(self.fx * c.x / c.z + self.cx, self.fy * c.y / c.z + self.cy))
    }

    /// The projection of a world point and its derivatives: `(pixel, d u / d p, d v / d p)`.
    pub fn project_with_jacobian(&self, p: Vec3) -> Option<(Vec2, Vec3, Vec3)> {
        let c = self.to_camera(p);
        if c.z <= 0.01 {
            return None;
        }
        let iz = 1.0 / c.z;
        let uv = Vec2::new(self.fx * c.x * iz + self.cx, self.fy * c.y * iz + self.cy);
        // d(u)/d(c) = fx (1/z, 0, -x/z²); d(c)/d(p) = R
        let du_dc = Vec3::new(self.fx * iz, 0.0, -self.fx * c.x * iz * iz);
        let dv_dc = Vec3::new(0.0, self.fy * iz, -self.fy * c.y * iz * iz);
        let rt = self.rotation.transpose();
        Some((uv, rt * du_dc, rt * dv_dc))
    }

    /// The unit world direction of the ray through a pixel.
    pub fn ray(&self, pixel: Vec2) -> Vec3 {
        let d = Vec3::new((pixel.x - self.cx) / self.fx, (pixel.y - self.cy) / self.fy, 1.0);
        (self.rotation.transpose() * d).normalize()
    }

    /// The world point that projects to `pixel` at `depth` along the optical axis (camera z).
    pub fn unproject(&self, pixel: Vec2, depth: f32) -> Vec3 {
        let d = Vec3::new((pixel.x - self.cx) / self.fx, (pixel.y - self.cy) / self.fy, 1.0);
        self.position + self.rotation.transpose() * (d * depth)
    }

    /// Whether a pixel is inside the image.
    pub fn in_image(&self, pixel: Vec2) -> bool {
        pixel.x >= 0.0
            && pixel.y >= 0.0
            && pixel.x < self.width as f32
            && pixel.y < self.height as f32
    }

    /// Checks that the camera sees the scene (box `lo..hi`): not more than 20 m away from it, and
    /// some of the box in front of the camera and inside the image. `path` names the camera file.
    pub fn check_sees(&self, path: &Path, lo: Vec3, hi: Vec3) -> Result<(), FitError> {
        let bad = |problem: String| FitError::Camera { path: path.into(), problem };
        let outside = (lo - self.position).max(self.position - hi).max(Vec3::ZERO).length();
        if outside > 20.0 {
            return Err(bad(format!(
                "the camera at {} is {outside:.1} m outside the scene's box {lo} .. {hi}",
                self.position
            )));
        }
        const N: usize = 12;
        let mut in_front = 0;
        let mut in_view = 0;
        for i in 0..=N {
            for j in 0..=N {
                for k in 0..=N {
                    let t = Vec3::new(i as f32, j as f32, k as f32) / N as f32;
                    let p = lo + (hi - lo) * t;
                    if self.to_camera(p).z > 0.05 {
                        in_front += 1;
                        if self.project(p).is_some_and(|px| self.in_image(px)) {
                            in_view += 1;
                        }
                    }
                }
            }
        }
        if in_front == 0 {
            return Err(bad(format!(
                "the camera at {} looks along {} and the whole scene is behind it (it points \
                 away from the scene)",
                self.position,
                self.forward()
            )));
        }
        if in_view == 0 {
            return Err(bad(format!(
                "no part of the scene is in the image: the camera at {} looking along {} points \
                 away from it",
                self.position,
                self.forward()
            )));
        }
        Ok(())
    }
}
