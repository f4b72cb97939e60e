//! Real furniture for the synthetic dataset: pieces read from a furniture folder
//! (`assets/furniture/`: one GLB per piece, y-up, metres, standing on y = 0, and a
//! `manifest.json` naming each piece's category, the side of its backrest and the end of a bed
//! its pillows are at), and bodies put on them ([`rest`]).
//!
//! Each piece is read once: its triangles (parts labelled by their names; what no name labels
//! takes the class of the piece's category), a ground quad under it, the BVH of both and a
//! signed distance field of the piece built with the room sign rule ([`Sdf::build`]), so that the
//! inside of an open sofa closed by the floor reads negative as it would in a room. A bed's
//! pillows are labelled `cushion` by their names, or else by their shape: what rises above the
//! mattress at the head end.

mod rest;

pub(crate) use rest::{Request, rest_on, translate};

use super::SynthError;
use crate::bvh::TriangleBvh;
use crate::scene::labels::{self, LabelMap};
use crate::scene::{ImportOptions, LabelSource, Part, Scene, UpAxis};
use crate::sdf::{Sdf, SdfSettings};
use glam::Vec3;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// What a piece is for in the generator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Use {
    /// A seat: chairs, armchairs, sofas, stools, benches, toilets.
    Seat,
    /// A bed to lie on.
    Bed,
}

/// One piece of real furniture, ready to put bodies on.
pub struct Piece {
    /// The manifest's id.
    pub id: String,
    /// The manifest's category.
    pub category: String,
    /// Seat or bed.
    pub usage: Use,
    /// The direction a seated person faces (away from the backrest), or `None` for a seat
    /// with no backrest (stools, backless benches).
    pub faces: Option<Vec3>,
    /// For beds: the direction from the bed's middle to its head end (pillows, headboard).
    pub head: Option<Vec3>,
    /// Whether the piece belongs to the held-out pieces.
    pub held_out: bool,
    /// For beds: the mattress's top (the commonest height of the level surfaces in the
    /// middle half of the bed).
    pub mattress: Option<f32>,
    /// The piece (its own parts) and, as its last two triangles, the ground quad under it.
    pub scene: Scene,
    /// The first triangle of the ground quad.
    pub ground_start: u32,
    /// The BVH of `scene`.
    pub bvh: TriangleBvh,
    /// The signed distance field of `scene`.
    pub sdf: Sdf,
    /// The bounds of the piece (without the ground).
    pub lo: Vec3,
    /// See `lo`.
    pub hi: Vec3,
}

impl Piece {
    /// The class ids of the piece's parts (without the ground).
    pub fn classes(&self) -> Vec<u8> {
        let mut c: Vec<u8> = self.scene.parts.iter().skip(1).map(|p| p.label).collect();
        c.sort_unstable();
        c.dedup();
        c
    }

    /// Appends the piece's own parts (not the ground), moved by `shift`, to `scene`.
    pub fn append_to(&self, scene: &mut Scene, shift: Vec3) {
        let base = scene.vertices.len() as u32;
        let first_part = scene.parts.len() as u32;
        // the ground's four corners come first and are left out
        scene.vertices.extend(self.scene.vertices[4..].iter().map(|v| *v + shift));
        for (t, p) in self.scene.triangles.iter().zip(&self.scene.triangle_part) {
            if *p == 0 {
                continue;
            }
            scene.triangles.push(t.map(|i| i - 4 + base));
            scene.triangle_part.push(p - 1 + first_part);
        }
        scene.parts.extend(self.scene.parts[1..].iter().cloned());
    }

    /// Whether a hit triangle is the ground quad.
    pub fn is_ground(&self, triangle: u32) -> bool {
        triangle >= self.ground_start
    }
}

/// The pieces of a furniture folder that bodies can be put on.
pub struct Furniture {
    /// The folder.
    pub dir: PathBuf,
    /// The seats and beds.
    pub pieces: Vec<Piece>,
}

#[derive(Deserialize)]
struct ManifestFile {
    pieces: Vec<ManifestPiece>,
}

#[derive(Deserialize)]
struct ManifestPiece {
    id: String,
    file: String,
    category: String,
    #[serde(default)]
    backrest_side: Option<String>,
    #[serde(default)]
    head_end: Option<String>,
}

/// The class and use of each category bodies are put on.
fn category(name: &str) -> Option<(&'static str, Use)> {
    Some(match name {
        "dining_chair" | "office_chair" | "armchair" => ("chair", Use::Seat),
        "sofa" => ("sofa", Use::Seat),
        "stool" => ("stool", Use::Seat),
        "bench" => ("seating", Use::Seat),
        "toilet" => ("toilet", Use::Seat),
        "bed" => ("bed", Use::Bed),
        _ => return None,
    })
}

/// `"+z"`, `"-x"`, ... as a direction.
fn side(s: &str) -> Option<Vec3> {
    Some(match s {
        "+x" => Vec3::X,
        "-x" => Vec3::NEG_X,
        "+z" => Vec3::Z,
        "-z" => Vec3::NEG_Z,
        _ => return None,
    })
}

impl Furniture {
    /// Reads the seats and beds of the furniture folder `dir` (its `manifest.json` and GLBs);
    /// pieces whose id starts with one of `held_out` are the held-out ones. `voxel` is the
    /// spacing of each piece's field.
    pub fn load(dir: &Path, held_out: &[String], voxel: f32) -> Result<Self, SynthError> {
        let path = dir.join("manifest.json");
        let text = std::fs::read_to_string(&path)
            .map_err(|e| SynthError::Io { path: path.clone(), problem: e.to_string() })?;
        let manifest: ManifestFile = serde_json::from_str(&text)
            .map_err(|e| SynthError::Manifest { path: path.clone(), problem: e.to_string() })?;
        let bad = |problem: String| SynthError::Manifest { path: path.clone(), problem };
        let mut pieces = Vec::new();
        for m in &manifest.pieces {
            let Some((class_name, usage)) = category(&m.category) else { continue };
            let faces = match (&m.backrest_side, usage) {
                (Some(s), Use::Seat) => {
                    Some(-side(s).ok_or_else(|| bad(format!("{}: backrest_side `{s}`", m.id)))?)
                }
                _ => None,
            };
            let head = match (&m.head_end, usage) {
                (Some(s), Use::Bed) => {
                    Some(side(s).ok_or_else(|| bad(format!("{}: head_end `{s}`", m.id)))?)
                }
                (None, Use::Bed) => return Err(bad(format!("{}: a bed needs head_end", m.id))),
                _ => None,
            };
            let class = labels::class_id(class_name).unwrap_or(labels::VOID);
            let held = held_out.iter().any(|p| m.id.starts_with(p.as_str()));
            let file = dir.join(&m.file);
            pieces.push(Piece::read(&file, m, usage, class, faces, head, held, voxel)?);
        }
        if pieces.is_empty() {
            return Err(bad("no seat or bed among the pieces".into()));
        }
        Ok(Self { dir: dir.to_path_buf(), pieces })
    }

    /// The pieces of `usage` in the held-out (`true`) or training pool; with `backrest`, only
    /// seats with one.
    pub fn pool(&self, usage: Use, held_out: bool, backrest: bool) -> Vec<usize> {
        (0..self.pieces.len())
            .filter(|&i| {
                let p = &self.pieces[i];
                p.usage == usage && p.held_out == held_out && (!backrest || p.faces.is_some())
            })
            .collect()
    }
}

impl Piece {
    #[expect(clippy::too_many_arguments, reason = "one call site, the manifest's fields")]
    fn read(
        file: &Path,
        m: &ManifestPiece,
        usage: Use,
        class: u8,
        faces: Option<Vec3>,
        head: Option<Vec3>,
        held_out: bool,
        voxel: f32,
    ) -> Result<Self, SynthError> {
        let options = ImportOptions { up: Some(UpAxis::Y), scale: Some(1.0), ..Default::default() };
        let mut piece = Scene::import(file, &options)
            .map_err(|e| SynthError::Io { path: file.to_path_buf(), problem: e.to_string() })?;
        let (lo, hi) = piece.bounds();
        if !(lo.is_finite() && hi.is_finite()) || piece.triangles.is_empty() {
            return Err(SynthError::Io { path: file.to_path_buf(), problem: "no geometry".into() });
        }
        let cushion = labels::class_id("cushion").unwrap_or(labels::VOID);
        let names = LabelMap::bundled();
        for p in &mut piece.parts {
            let named_cushion =
                p.names.iter().any(|n| names.classify_name(n).map(|c| c.0) == Some(cushion));
            p.label = if named_cushion { cushion } else { class };
            p.label_source = LabelSource::Override;
        }
        // the ground quad: part 0, so that the piece's own parts keep their order after it
        let mut scene = Scene { path: file.to_path_buf(), ..Default::default() };
        let g = 0.3;
        scene.vertices.extend([
            Vec3::new(lo.x - g, 0.0, lo.z - g),
            Vec3::new(hi.x + g, 0.0, lo.z - g),
            Vec3::new(hi.x + g, 0.0, hi.z + g),
            Vec3::new(lo.x - g, 0.0, hi.z + g),
        ]);
        scene.parts.push(Part {
            name: "floor".into(),
            names: vec!["floor".into()],
            label: labels::class_id("floor").unwrap_or(labels::VOID),
            label_source: LabelSource::Override,
            base_color: [0.5, 0.5, 0.5, 1.0],
            groups: Vec::new(),
        });
        let base = scene.vertices.len() as u32;
        scene.vertices.extend(&piece.vertices);
        scene.triangles.extend(piece.triangles.iter().map(|t| t.map(|i| i + base)));
        scene.triangle_part.extend(piece.triangle_part.iter().map(|p| p + 1));
        scene.parts.extend(piece.parts);
        let ground_start = scene.triangles.len() as u32;
        scene.triangles.extend([[0, 2, 1], [0, 3, 2]]);
        scene.triangle_part.extend([0, 0]);
        let bvh = TriangleBvh::build(&scene.vertices, &scene.triangles);
        let mut mattress = None;
        if let (Use::Bed, Some(head)) = (usage, head) {
            mattress = mattress_top(&scene, &bvh, (lo, hi), head);
            if let Some(top) = mattress {
                // labels only: the triangles (and so the BVH) stay as they are
                pillows_by_shape(&mut scene, head, top, cushion);
            }
        }
        let settings = SdfSettings { voxel, padding: 0.15, sheet_thickness: 0.03 };
        let sdf = Sdf::build(&scene, &bvh, settings, &|_| true)
            .map_err(|e| SynthError::Io { path: file.to_path_buf(), problem: e.to_string() })?;
        Ok(Self {
            id: m.id.clone(),
            category: m.category.clone(),
            usage,
            faces,
            head,
            held_out,
            mattress,
            scene,
            ground_start,
            bvh,
            sdf,
            lo,
            hi,
        })
    }
}

/// How far along a bed a point is, from -1 (foot end) to 1 (head end), and across it, from 0
/// (the middle) to 1 (a side), for a bed within `lo..hi`.
fn bed_coordinates_of(lo: Vec3, hi: Vec3, head: Vec3) -> impl Fn(Vec3) -> (f32, f32) {
    let mid = (lo + hi) * 0.5;
    let half = (hi - lo) * 0.5;
    let across_axis = Vec3::new(head.z.abs(), 0.0, head.x.abs());
    let (half_along, half_across) =
        (half.dot(head.abs()).max(1e-3), half.dot(across_axis).max(1e-3));
    move |p: Vec3| {
        ((p - mid).dot(head) / half_along, (p - mid).dot(across_axis).abs() / half_across)
    }
}

/// A bed's mattress top: the median height of what rays straight down meet first over the
/// middle half of the bed's length and width.
fn mattress_top(
    scene: &Scene,
    bvh: &TriangleBvh,
    (lo, hi): (Vec3, Vec3),
    head: Vec3,
) -> Option<f32> {
    let at = bed_coordinates_of(lo, hi, head);
    let mut heights = Vec::new();
    let n = 16;
    for i in 0..n {
        for k in 0..n {
            let p = Vec3::new(
                lo.x + (hi.x - lo.x) * (i as f32 + 0.5) / n as f32,
                hi.y + 0.1,
                lo.z + (hi.z - lo.z) * (k as f32 + 0.5) / n as f32,
            );
            let (along, across) = at(p);
            if along.abs() > 0.5 || across > 0.5 {
                continue;
            }
            if let Some(h) = bvh.ray_cast(p, Vec3::NEG_Y, hi.y + 1.0)
                && scene.triangle_part[h.triangle as usize] != 0
            {
                heights.push(h.point.y);
            }
        }
    }
    heights.sort_by(f32::total_cmp);
    heights.get(heights.len() / 2).copied().filter(|h| *h >= 0.2)
}

/// Labels a bed's pillows `cushion` by their shape where no name did: the triangles at the head
/// end (the quarter of the bed's length nearest it, short of the headboard), inside the
/// mattress's width, that lie wholly between the mattress and 25 cm above it, span at most 15 cm
/// of height (a headboard's faces span more) and rise at least 2 cm above the mattress's `top`. They become a part of their own.
fn pillows_by_shape(bed: &mut Scene, head: Vec3, top: f32, cushion: u8) {
    if bed.parts.iter().any(|p| p.label == cushion) {
        return;
    }
    // the bed without its ground quad (part 0)
    let (lo, hi) = bed
        .triangles
        .iter()
        .zip(&bed.triangle_part)
        .filter(|(_, p)| **p != 0)
        .flat_map(|(t, _)| t.map(|i| bed.vertices[i as usize]))
        .fold((Vec3::MAX, Vec3::MIN), |(l, h), v| (l.min(v), h.max(v)));
    let at = bed_coordinates_of(lo, hi, head);
    let part = bed.parts.len() as u32;
    let mut any = false;
    for (t, tp) in bed.triangles.iter().zip(bed.triangle_part.iter_mut()) {
        let corners = t.map(|i| bed.vertices[i as usize]);
        let centre = corners.iter().sum::<Vec3>() / 3.0;
        let low = corners.iter().map(|c| c.y).fold(f32::INFINITY, f32::min);
        let high = corners.iter().map(|c| c.y).fold(f32::NEG_INFINITY, f32::max);
        // a pillow's triangles are small; a headboard's faces span its height
        let raised =
            low >= top - 0.01 && high <= top + 0.25 && high - low <= 0.15 && centre.y >= top + 0.02;
        let (along, across) = at(centre);
        if raised && (0.45..0.9).contains(&along) && across < 0.92 {
            *tp = part;
            any = true;
        }
    }
    if any {
        bed.parts.push(Part {
            name: "pillow (by shape)".into(),
            names: vec!["pillow".into()],
            label: cushion,
            label_source: LabelSource::Shape { rule: "raised at a bed's head end".into() },
            base_color: [0.9, 0.9, 0.9, 1.0],
            groups: Vec::new(),
        });
    }
}
