//! The bundled demo room, made by code: a furnished 6 x 4.5 m room (floor, walls, a bed with a
//! mattress on a frame and pillows, a sofa on legs with seat and back cushions, an armchair, a
//! dining table with four chairs, a stool, a cabinet), every part named so that it labels itself.
//! `posa demo-room --out assets/scenes/demo_room.glb` rebuilds the asset.
//!
//! Shapes are rounded boxes (cushions, mattress, upholstery) and cylinders (legs), so that the
//! room reads as a room and its contacts as real ones: a seat has a top a body can rest on, a
//! backrest a back can lean on.

use crate::export::MeshExport;
use glam::Vec3;

/// A mesh being built for one part.
struct PartMesh {
    name: String,
    color: [f32; 4],
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
}

impl PartMesh {
    fn new(name: &str, color: [f32; 3]) -> Self {
        Self {
            name: name.to_string(),
            color: [color[0], color[1], color[2], 1.0],
            positions: Vec::new(),
            triangles: Vec::new(),
        }
    }

    fn export(self) -> MeshExport {
        MeshExport {
            name: self.name,
            positions: self.positions,
            triangles: self.triangles,
            colors: None,
            base_color: self.color,
            extras: None,
        }
    }

    /// A box with rounded edges of radius `r`, centred at `c` with half extents `h`, its faces
    /// facing outwards.
    fn rounded_box(mut self, c: Vec3, h: Vec3, r: f32) -> Self {
        let r = r.min(h.min_element() * 0.999).max(0.0);
        let samples = |h: f32| -> Vec<f32> {
            let mut s = vec![-h];
            if r > 0.0 {
                s.extend([1.0 / 3.0, 2.0 / 3.0].map(|k| -h + r * k));
            }
            let inner = h - r;
            let steps = ((2.0 * inner) / 0.25).ceil().max(1.0) as usize;
            for i in 0..=steps {
                s.push(-inner + 2.0 * inner * i as f32 / steps as f32);
            }
            if r > 0.0 {
                s.extend([2.0 / 3.0, 1.0 / 3.0].map(|k| h - r * k));
            }
            s.push(h);
            s.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
            s
        };
        for axis in 0..3 {
            for sign in [-1.0f32, 1.0] {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                let (su, sv) = (samples(h[u]), samples(h[v]));
                let base = self.positions.len() as u32;
                for &a in &su {
                    for &b in &sv {
                        let mut p = Vec3::ZERO;
                        p[axis] = sign * h[axis];
                        p[u] = a;
                        p[v] = b;
                        let inner = p.clamp(-(h - r), h - r);
                        let d = p - inner;
                        let q = match d.try_normalize() {
                            Some(n) if r > 0.0 => inner + n * r,
                            _ => p,
                        };
                        self.positions.push(c + q);
                    }
                }
                let nv = sv.len() as u32;
                for i in 0..su.len() as u32 - 1 {
                    for j in 0..nv - 1 {
                        let (a, b, c2, d) = (
                            base + i * nv + j,
                            base + (i + 1) * nv + j,
                            base + (i + 1) * nv + j + 1,
                            base + i * nv + j + 1,
                        );
                        // (u, v, axis) is right-handed, so u x v = +axis: flip for the -axis face
                        if sign > 0.0 {
                            self.triangles.push([a, b, c2]);
                            self.triangles.push([a, c2, d]);
                        } else {
                            self.triangles.push([a, c2, b]);
                            self.triangles.push([a, d, c2]);
                        }
                    }
                }
            }
        }
        self
    }

    /// An upright cylinder from `bottom` up by `height`, with caps.
    fn cylinder(mut self, bottom: Vec3, radius: f32, height: f32) -> Self {
        let n = 16u32;
        let base = self.positions.len() as u32;
        for k in 0..n {
            let a = k as f32 / n as f32 * std::f32::consts::TAU;
            let off = Vec3::new(a.cos() * radius, 0.0, a.sin() * radius);
            self.positions.push(bottom + off);
            self.positions.push(bottom + off + Vec3::Y * height);
        }
        let (cb, ct) = (base + 2 * n, base + 2 * n + 1);
        self.positions.push(bottom);
        self.positions.push(bottom + Vec3::Y * height);
        for k in 0..n {
            let (b0, t0) = (base + 2 * k, base + 2 * k + 1);
            let (b1, t1) = (base + 2 * ((k + 1) % n), base + 2 * ((k + 1) % n) + 1);
            self.triangles.push([b0, t0, t1]);
            self.triangles.push([b0, t1, b1]);
            self.triangles.push([cb, b0, b1]);
            self.triangles.push([ct, t1, t0]);
        }
        self
    }

    /// A single quad (an open surface, as scans and room shells are), facing along `normal`.
    fn quad(mut self, corners: [Vec3; 4], normal: Vec3) -> Self {
        let base = self.positions.len() as u32;
        self.positions.extend(corners);
        let n = (corners[1] - corners[0]).cross(corners[2] - corners[0]);
        if n.dot(normal) >= 0.0 {
            self.triangles.push([base, base + 1, base + 2]);
            self.triangles.push([base, base + 2, base + 3]);
        } else {
            self.triangles.push([base, base + 2, base + 1]);
            self.triangles.push([base, base + 3, base + 2]);
        }
        self
    }
}

const WOOD: [f32; 3] = [0.45, 0.30, 0.18];
const DARK_WOOD: [f32; 3] = [0.28, 0.18, 0.11];
const FABRIC: [f32; 3] = [0.22, 0.33, 0.52];
const LINEN: [f32; 3] = [0.85, 0.83, 0.78];
const LEATHER: [f32; 3] = [0.55, 0.27, 0.15];
const METAL: [f32; 3] = [0.35, 0.35, 0.38];

/// Four legs under a rectangular footprint: `inset` from its edges, `radius`, `height`.
struct Legs {
    inset: f32,
    radius: f32,
    height: f32,
}

fn legs(parts: &mut Vec<PartMesh>, name: &str, color: [f32; 3], centre: Vec3, half: Vec3, l: Legs) {
    for (k, (sx, sz)) in
        [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].into_iter().enumerate()
    {
        let p = centre + Vec3::new(sx * (half.x - l.inset), 0.0, sz * (half.z - l.inset));
        parts.push(PartMesh::new(&format!("{name}_leg_{}", k + 1), color).cylinder(
            Vec3::new(p.x, 0.0, p.z),
            l.radius,
            l.height,
        ));
    }
}

fn chair(parts: &mut Vec<PartMesh>, name: &str, at: Vec3, facing: f32) {
    // facing: +1 the chair faces +Z (its back at -Z), -1 faces -Z
    let seat_h = 0.45;
    parts.push(PartMesh::new(&format!("{name}_seat"), WOOD).rounded_box(
        at + Vec3::new(0.0, seat_h - 0.02, 0.0),
        Vec3::new(0.22, 0.02, 0.22),
        0.015,
    ));
    parts.push(PartMesh::new(&format!("{name}_back"), WOOD).rounded_box(
        at + Vec3::new(0.0, seat_h + 0.25, -facing * 0.2),
        Vec3::new(0.21, 0.2, 0.015),
        0.012,
    ));
    legs(
        parts,
        name,
        DARK_WOOD,
        at,
        Vec3::new(0.22, 0.0, 0.22),
        Legs { inset: 0.03, radius: 0.018, height: seat_h - 0.04 },
    );
}

/// The demo room's parts, in the world frame (floor at y = 0, the room spans x 0..6, z 0..4.5).
pub fn demo_room() -> Vec<MeshExport> {
    let (w, d, h) = (6.0f32, 4.5f32, 2.6f32);
    let mut p: Vec<PartMesh> = Vec::new();
    p.push(PartMesh::new("floor", [0.62, 0.55, 0.47]).quad(
        [Vec3::ZERO, Vec3::new(w, 0.0, 0.0), Vec3::new(w, 0.0, d), Vec3::new(0.0, 0.0, d)],
        Vec3::Y,
    ));
    let wall = [0.86, 0.85, 0.82];
    for (name, a, b, n) in [
        ("wall_north", Vec3::ZERO, Vec3::new(w, 0.0, 0.0), Vec3::Z),
        ("wall_south", Vec3::new(0.0, 0.0, d), Vec3::new(w, 0.0, d), -Vec3::Z),
        ("wall_west", Vec3::ZERO, Vec3::new(0.0, 0.0, d), Vec3::X),
        ("wall_east", Vec3::new(w, 0.0, 0.0), Vec3::new(w, 0.0, d), -Vec3::X),
    ] {
        p.push(PartMesh::new(name, wall).quad([a, b, b + Vec3::Y * h, a + Vec3::Y * h], n));
    }

    // bed against the north wall, west side: frame, mattress, pillows, headboard
    let bed = Vec3::new(1.2, 0.0, 1.15);
    p.push(PartMesh::new("bed_frame", WOOD).rounded_box(
        bed + Vec3::new(0.0, 0.3, 0.0),
        Vec3::new(0.82, 0.1, 1.05),
        0.03,
    ));
    legs(
        &mut p,
        "bed_frame",
        DARK_WOOD,
        bed,
        Vec3::new(0.82, 0.0, 1.05),
        Legs { inset: 0.08, radius: 0.035, height: 0.2 },
    );
    p.push(PartMesh::new("mattress", LINEN).rounded_box(
        bed + Vec3::new(0.0, 0.5, 0.02),
        Vec3::new(0.78, 0.1, 1.0),
        0.07,
    ));
    for (k, x) in [-0.38f32, 0.38].into_iter().enumerate() {
        p.push(PartMesh::new(&format!("pillow_{}", k + 1), [0.95, 0.95, 0.95]).rounded_box(
            bed + Vec3::new(x, 0.65, -0.82),
            Vec3::new(0.3, 0.06, 0.16),
            0.055,
        ));
    }
    p.push(PartMesh::new("bed_headboard", WOOD).rounded_box(
        bed + Vec3::new(0.0, 0.65, -1.07),
        Vec3::new(0.84, 0.45, 0.03),
        0.02,
    ));

    // sofa along the south wall: base on legs (set back under the seat, room for the heels),
    // two seat cushions, two back cushions, arms
    let sofa = Vec3::new(3.6, 0.0, 4.0);
    p.push(PartMesh::new("sofa_base", FABRIC).rounded_box(
        sofa + Vec3::new(0.0, 0.21, 0.06),
        Vec3::new(1.0, 0.09, 0.36),
        0.04,
    ));
    legs(
        &mut p,
        "sofa_base",
        DARK_WOOD,
        sofa + Vec3::new(0.0, 0.0, 0.06),
        Vec3::new(1.0, 0.0, 0.36),
        Legs { inset: 0.06, radius: 0.025, height: 0.12 },
    );
    for (k, x) in [-0.45f32, 0.45].into_iter().enumerate() {
        p.push(PartMesh::new(&format!("sofa_seat_{}", k + 1), FABRIC).rounded_box(
            sofa + Vec3::new(x, 0.365, -0.04),
            Vec3::new(0.44, 0.065, 0.31),
            0.05,
        ));
        p.push(PartMesh::new(&format!("sofa_back_cushion_{}", k + 1), FABRIC).rounded_box(
            sofa + Vec3::new(x, 0.63, 0.3),
            Vec3::new(0.44, 0.22, 0.1),
            0.08,
        ));
    }
    for (k, x) in [-1.08f32, 1.08].into_iter().enumerate() {
        p.push(PartMesh::new(&format!("sofa_arm_{}", k + 1), FABRIC).rounded_box(
            sofa + Vec3::new(x, 0.33, 0.0),
            Vec3::new(0.1, 0.27, 0.42),
            0.06,
        ));
    }

    // armchair in the south-east corner, turned towards the room
    let arm = Vec3::new(5.35, 0.0, 3.2);
    // (the base is set back under the seat on legs, as the sofa's)
    p.push(PartMesh::new("armchair_base", LEATHER).rounded_box(
        arm + Vec3::new(0.08, 0.215, 0.0),
        Vec3::new(0.3, 0.095, 0.4),
        0.04,
    ));
    legs(
        &mut p,
        "armchair_base",
        DARK_WOOD,
        arm + Vec3::new(0.08, 0.0, 0.0),
        Vec3::new(0.3, 0.0, 0.4),
        Legs { inset: 0.05, radius: 0.022, height: 0.12 },
    );
    p.push(PartMesh::new("armchair_seat", LEATHER).rounded_box(
        arm + Vec3::new(-0.03, 0.37, 0.0),
        Vec3::new(0.27, 0.06, 0.33),
        0.05,
    ));
    p.push(PartMesh::new("armchair_back", LEATHER).rounded_box(
        arm + Vec3::new(0.32, 0.62, 0.0),
        Vec3::new(0.08, 0.3, 0.44),
        0.06,
    ));
    for (k, z) in [-0.4f32, 0.4].into_iter().enumerate() {
        p.push(PartMesh::new(&format!("armchair_arm_{}", k + 1), LEATHER).rounded_box(
            arm + Vec3::new(0.0, 0.42, z),
            Vec3::new(0.38, 0.12, 0.07),
            0.05,
        ));
    }

    // dining table with four chairs in the middle-east
    let table = Vec3::new(4.3, 0.0, 1.5);
    p.push(PartMesh::new("dining_table_top", WOOD).rounded_box(
        table + Vec3::new(0.0, 0.74, 0.0),
        Vec3::new(0.7, 0.02, 0.45),
        0.01,
    ));
    legs(
        &mut p,
        "dining_table",
        DARK_WOOD,
        table,
        Vec3::new(0.7, 0.0, 0.45),
        Legs { inset: 0.06, radius: 0.03, height: 0.72 },
    );
    chair(&mut p, "chair_1", table + Vec3::new(-0.35, 0.0, -0.75), 1.0);
    chair(&mut p, "chair_2", table + Vec3::new(0.35, 0.0, -0.75), 1.0);
    chair(&mut p, "chair_3", table + Vec3::new(-0.35, 0.0, 0.75), -1.0);
    chair(&mut p, "chair_4", table + Vec3::new(0.35, 0.0, 0.75), -1.0);

    // stool by the bed, cabinet against the east wall
    let stool = Vec3::new(2.5, 0.0, 2.9);
    p.push(PartMesh::new("stool_top", LEATHER).rounded_box(
        stool + Vec3::new(0.0, 0.45, 0.0),
        Vec3::new(0.18, 0.03, 0.18),
        0.025,
    ));
    legs(
        &mut p,
        "stool",
        METAL,
        stool,
        Vec3::new(0.18, 0.0, 0.18),
        Legs { inset: 0.03, radius: 0.015, height: 0.42 },
    );
    p.push(PartMesh::new("cabinet_body", WOOD).rounded_box(
        Vec3::new(5.72, 0.45, 0.9),
        Vec3::new(0.25, 0.45, 0.5),
        0.015,
    ));
    p.push(PartMesh::new("cabinet_handle", METAL).rounded_box(
        Vec3::new(5.46, 0.6, 0.9),
        Vec3::new(0.012, 0.012, 0.08),
        0.005,
    ));

    p.into_iter().map(PartMesh::export).collect()
}
