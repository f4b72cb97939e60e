//! A small software rasteriser for previews: orthographic views of a mesh, z-buffered, with
//! headlight Lambert shading, optional per-vertex colours and textures, into an RGB image.
//!
//! A textured face ([`FaceTextures`]) samples its texture bilinearly at the interpolated texture
//! coordinate (the projection is orthographic, so screen-space interpolation is exact) and
//! multiplies it by the vertex colours: with both sRGB-encoded by a power curve, the product of
//! encoded values is the encoding of the product, the material's factor times the texture.
//!
//! It exists so that the CLI can show a pose or a feature map without a GPU or a window (the
//! editor draws with wgpu); it is not a hot path.

use crate::texture::Texture;
use glam::{Vec2, Vec3};
use image::{Rgb, RgbImage};

/// Textures of a mesh for [`render_mesh`].
#[derive(Debug, Clone, Copy)]
pub struct FaceTextures<'a> {
    /// Texture coordinates, one per vertex (glTF's convention).
    pub uvs: &'a [Vec2],
    /// Per face, the index into `textures` of the texture it samples (`None`: untextured). A
    /// face past the end of the list is untextured.
    pub face_texture: &'a [Option<u32>],
    /// The textures.
    pub textures: &'a [&'a Texture],
}

/// A mesh to render: vertices, faces, optional colours (sRGB, one per vertex; a light grey
/// where absent) and optional textures.
#[derive(Debug, Clone, Copy)]
pub struct PreviewMesh<'a> {
    /// Vertex positions.
    pub vertices: &'a [Vec3],
    /// Triangles.
    pub faces: &'a [[u32; 3]],
    /// Per-vertex colours; a textured face's multiply its texture.
    pub colors: Option<&'a [[u8; 3]]>,
    /// Per-face textures.
    pub textures: Option<FaceTextures<'a>>,
}

/// A linear RGBA colour (a material's base colour) as 8-bit sRGB for pictures (gamma 2.2).
pub fn linear_to_srgb8(c: [f32; 4]) -> [u8; 3] {
    [c[0], c[1], c[2]].map(|x| (x.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0) as u8)
}

/// A view direction for [`render_views`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewDir {
    /// From +Z, facing the body's front (the body's left is on the image's right).
    Front,
    /// From +X, the body's left side (its front is on the image's left).
    Left,
    /// From above, front towards the bottom of the image.
    Top,
    /// From above the +X, +Z corner, looking down at 35 degrees (a room overview).
    Iso,
}

impl ViewDir {
    /// The camera's right and up axes, and the direction towards the viewer.
    fn basis(self) -> (Vec3, Vec3, Vec3) {
        match self {
            ViewDir::Front => (Vec3::X, Vec3::Y, Vec3::Z),
            ViewDir::Left => (-Vec3::Z, Vec3::Y, Vec3::X),
            ViewDir::Top => (Vec3::X, -Vec3::Z, Vec3::Y),
            ViewDir::Iso => {
                let toward = Vec3::new(1.0, 1.0, 1.0).normalize();
                let right = Vec3::new(1.0, 0.0, -1.0).normalize();
                (right, toward.cross(right), toward)
            }
        }
    }
}

/// Renders `views` side by side, each `size` pixels square, one scale for all of them so that
/// sizes compare. `colors` (one per vertex) default to a light grey.
pub fn render_views(
    vertices: &[Vec3],
    faces: &[[u32; 3]],
    colors: Option<&[[u8; 3]]>,
    views: &[ViewDir],
    size: u32,
) -> RgbImage {
    render_views_with(vertices, faces, colors, views, size, false)
}

/// [`render_views`] with back-face culling on or off: culling lets a view look into a room
/// through the walls that face away from it.
pub fn render_views_with(
    vertices: &[Vec3],
    faces: &[[u32; 3]],
    colors: Option<&[[u8; 3]]>,
    views: &[ViewDir],
    size: u32,
    cull_back_faces: bool,
) -> RgbImage {
    let mesh = PreviewMesh { vertices, faces, colors, textures: None };
    render_mesh(&mesh, views, size, cull_back_faces)
}

/// [`render_views_with`] of a mesh that may be textured.
pub fn render_mesh(
    mesh: &PreviewMesh,
    views: &[ViewDir],
    size: u32,
    cull_back_faces: bool,
) -> RgbImage {
    let PreviewMesh { vertices, faces, colors, textures } = *mesh;
    // a texture set whose coordinates are not one per vertex is left out
    let textures = textures.filter(|t| t.uvs.len() == vertices.len());
    let mut img = RgbImage::from_pixel(size * views.len() as u32, size, Rgb([245, 245, 248]));
    if vertices.is_empty() {
        return img;
    }
    let (lo, hi) =
        vertices.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    let center = (lo + hi) * 0.5;
    let extent = (hi - lo).max_element().max(1e-6);
    let scale = size as f32 * 0.9 / extent;
    for (k, view) in views.iter().enumerate() {
        let (right, up, toward) = view.basis();
        let mut depth = vec![f32::MIN; (size * size) as usize];
        let project = |p: Vec3| {
            let d = p - center;
            Vec2::new(
                size as f32 * 0.5 + d.dot(right) * scale,
                size as f32 * 0.5 - d.dot(up) * scale,
            )
        };
        for (face, f) in faces.iter().enumerate() {
            let [a, b, c] = f.map(|i| vertices[i as usize]);
            let n = (b - a).cross(c - a);
            let len = n.length();
            if len < 1e-12 || (cull_back_faces && n.dot(toward) < 0.0) {
                continue;
            }
            let shade = 0.25 + 0.75 * (n / len).dot(toward).abs();
            let color = |i: u32| colors.map_or([200, 200, 205], |c| c[i as usize]);
            let cs = f.map(|i| Vec3::from(color(i).map(|x| x as f32)));
            let texture = textures.and_then(|t| {
                let k = t.face_texture.get(face).copied().flatten()?;
                Some((*t.textures.get(k as usize)?, f.map(|i| t.uvs[i as usize])))
            });
            let (pa, pb, pc) = (project(a), project(b), project(c));
            let (da, db, dc) = (a.dot(toward), b.dot(toward), c.dot(toward));
            let min = pa.min(pb).min(pc).max(Vec2::ZERO);
            let max = pa.max(pb).max(pc).min(Vec2::splat(size as f32 - 1.0));
            let area = (pb - pa).perp_dot(pc - pa);
            if area.abs() < 1e-12 || min.x > max.x || min.y > max.y {
                continue;
            }
            for y in min.y as u32..=max.y as u32 {
                for x in min.x as u32..=max.x as u32 {
                    let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                    let w0 = (pc - pb).perp_dot(p - pb) / area;
                    let w1 = (pa - pc).perp_dot(p - pc) / area;
                    let w2 = 1.0 - w0 - w1;
                    if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                        continue;
                    }
                    let z = w0 * da + w1 * db + w2 * dc;
                    let slot = &mut depth[(y * size + x) as usize];
                    if z > *slot {
                        *slot = z;
                        let mut c = (cs[0] * w0 + cs[1] * w1 + cs[2] * w2) * shade;
                        if let Some((t, uv)) = texture {
                            let [r, g, b, _] = t.sample(uv[0] * w0 + uv[1] * w1 + uv[2] * w2);
                            c *= Vec3::new(r as f32, g as f32, b as f32) / 255.0;
                        }
                        img.put_pixel(
                            k as u32 * size + x,
                            y,
                            Rgb(c.to_array().map(|v| v.clamp(0.0, 255.0) as u8)),
                        );
                    }
                }
            }
        }
    }
    img
}
