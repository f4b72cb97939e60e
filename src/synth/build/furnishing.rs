//! The room around a layout (a floor and four walls, one of them a support if the layout has
//! one) and the distractor furniture placed in it out of the body's reach.

use super::solids::aabb_gap;
use super::{BodyView, Built, CLASS, CLEARANCE, Role, Solid};
use crate::synth::rng::Rng;
use glam::{Quat, Vec3};

/// The room (floor and four walls, one of them `built.wall` if there is one) and distractor
/// furniture, `count` pieces at most, each at least [`CLEARANCE`] from the body.
pub(crate) fn furnish(built: &mut Built, b: &BodyView, rng: &mut Rng, count: usize) {
    let fy = built.floor_y;
    let mut occ = (b.lo, b.hi);
    for (lo, hi) in built.solids.iter().map(Solid::aabb).chain(built.keep_clear.iter().copied()) {
        occ = (occ.0.min(lo), occ.1.max(hi));
    }
    let mut margin = || rng.range(0.35, 2.0);
    let (mut x0, mut x1, mut z0, mut z1) =
        (occ.0.x - margin(), occ.1.x + margin(), occ.0.z - margin(), occ.1.z + margin());
    if let Some(w) = built.wall {
        if w.negative {
            z0 = w.z;
        } else {
            z1 = w.z;
        }
    }
    x0 = x0.min(x1 - 1.5);
    x1 = x1.max(x0 + 1.5);
    let t = 0.12;
    let h = fy + rng.range(2.4, 3.0);
    let room = |name, class, lo: Vec3, hi: Vec3| Solid::aa(name, class, lo, hi, Role::Room);
    built.solids.push(room(
        "floor",
        CLASS.floor,
        Vec3::new(x0 - t, fy - 0.2, z0 - t),
        Vec3::new(x1 + t, fy, z1 + t),
    ));
    for negative in [true, false] {
        let z = if negative { z0 } else { z1 };
        let (za, zb) = if negative { (z - t, z) } else { (z, z + t) };
        let door = built.wall.filter(|w| w.negative == negative).and_then(|w| w.door);
        match door {
            Some((dx0, dx1, top, prot)) => {
                let (dz0, dz1) = if negative { (z - 0.04, z + prot) } else { (z - prot, z + 0.04) };
                built.solids.push(Solid::support(
                    "door",
                    CLASS.door,
                    Vec3::new(dx0, fy, dz0),
                    Vec3::new(dx1, top, dz1),
                ));
                let wall = |lo, hi| room("wall", CLASS.wall, lo, hi);
                built.solids.push(wall(Vec3::new(x0 - t, fy, za), Vec3::new(dx0, h, zb)));
                built.solids.push(wall(Vec3::new(dx1, fy, za), Vec3::new(x1 + t, h, zb)));
                built.solids.push(wall(Vec3::new(dx0, top, za), Vec3::new(dx1, h, zb)));
            }
            None => built.solids.push(room(
                "wall",
                CLASS.wall,
                Vec3::new(x0 - t, fy, za),
                Vec3::new(x1 + t, h, zb),
            )),
        }
    }
    built.solids.push(room("wall", CLASS.wall, Vec3::new(x0 - t, fy, z0), Vec3::new(x0, h, z1)));
    built.solids.push(room("wall", CLASS.wall, Vec3::new(x1, fy, z0), Vec3::new(x1 + t, h, z1)));
    // a room wall that is a support counts as one
    if let Some(w) = built.wall {
        for s in built.solids.iter_mut() {
            let face = if w.negative { s.hi().z } else { s.lo().z };
            if s.class == CLASS.wall && (face - w.z).abs() < 1e-4 && s.rot == Quat::IDENTITY {
                s.role = Role::Support;
            }
        }
    }

    let mut boxes: Vec<(Vec3, Vec3)> = built
        .solids
        .iter()
        .filter(|s| s.role == Role::Support && s.class != CLASS.wall && s.class != CLASS.door)
        .map(|s| s.aabb())
        .chain(built.keep_clear.iter().copied())
        .collect();
    let mut placed = 0;
    for _ in 0..count * 8 {
        if placed == count {
            break;
        }
        let (parts, size) = distractor(rng);
        let swap = rng.chance(0.5);
        let size = if swap { Vec3::new(size.z, size.y, size.x) } else { size };
        let (fx, fz) = (rng.chance(0.5), rng.chance(0.5));
        let free = Vec3::new(x1 - x0 - size.x, 0.0, z1 - z0 - size.z);
        if free.x < 0.02 || free.z < 0.02 {
            continue;
        }
        let mut at = Vec3::new(x0 + rng.f32() * free.x, fy, z0 + rng.f32() * free.z);
        if rng.chance(0.6) {
            // against a wall
            match rng.index(4) {
                0 => at.x = x0,
                1 => at.x = x1 - size.x,
                2 => at.z = z0,
                _ => at.z = z1 - size.z,
            }
        }
        let (lo, hi) = (at, at + size);
        if b.clearance(lo, hi) < CLEARANCE || boxes.iter().any(|o| aabb_gap(*o, (lo, hi)) < 0.05) {
            continue;
        }
        boxes.push((lo, hi));
        placed += 1;
        for mut p in parts {
            let (mut plo, mut phi) = (p.lo(), p.hi());
            if swap {
                plo = Vec3::new(plo.z, plo.y, plo.x);
                phi = Vec3::new(phi.z, phi.y, phi.x);
            }
            if fx {
                (plo.x, phi.x) = (size.x - phi.x, size.x - plo.x);
            }
            if fz {
                (plo.z, phi.z) = (size.z - phi.z, size.z - plo.z);
            }
            p.set(plo, phi);
            built.solids.push(p.shifted(at));
        }
    }
}

/// One piece of distractor furniture: its parts in a footprint `[0, size]` (y = 0 the floor).
pub(super) fn distractor(rng: &mut Rng) -> (Vec<Solid>, Vec3) {
    let d = |name, class, lo: Vec3, hi: Vec3| Solid::aa(name, class, lo, hi, Role::Distractor);
    let v = Vec3::new;
    let legs = |parts: &mut Vec<Solid>, name, class, size: Vec3, top: f32, s: f32| {
        for (x, z) in [(0.02, 0.02), (size.x - s - 0.02, 0.02), (0.02, size.z - s - 0.02)] {
            parts.push(d(name, class, v(x, 0.0, z), v(x + s, top, z + s)));
        }
        let (x, z) = (size.x - s - 0.02, size.z - s - 0.02);
        parts.push(d(name, class, v(x, 0.0, z), v(x + s, top, z + s)));
    };
    let mut p = Vec::new();
    let size;
    match rng.weighted(&[3.0, 3.0, 2.0, 1.5, 1.5, 1.5, 1.0, 1.0, 1.0, 1.0, 1.0]) {
        0 => {
            size = v(rng.range(0.8, 1.6), rng.range(0.7, 0.78), rng.range(0.6, 1.0));
            p.push(d("table_top", CLASS.table, v(0.0, size.y - 0.04, 0.0), size));
            legs(&mut p, "table_leg", CLASS.table, size, size.y - 0.04, 0.05);
        }
        1 => {
            size = v(0.45, 0.9, 0.45);
            p.push(d("chair_seat", CLASS.chair, v(0.0, 0.42, 0.0), v(0.45, 0.46, 0.45)));
            p.push(d("chair_back", CLASS.chair, v(0.0, 0.46, 0.0), v(0.45, 0.9, 0.03)));
            legs(&mut p, "chair_leg", CLASS.chair, size, 0.42, 0.03);
        }
        2 => {
            size = v(rng.range(0.4, 1.2), rng.range(0.6, 2.0), rng.range(0.35, 0.6));
            p.push(d("cabinet", CLASS.cabinet, Vec3::ZERO, size));
        }
        3 => {
            size = v(rng.range(0.6, 1.2), rng.range(1.4, 2.1), rng.range(0.25, 0.4));
            p.push(d("bookshelf", CLASS.shelving, Vec3::ZERO, size));
        }
        4 => {
            size = v(rng.range(1.5, 2.2), 0.85, rng.range(0.8, 0.95));
            p.push(d("sofa_seat", CLASS.sofa, v(0.0, 0.1, 0.0), v(size.x, 0.42, size.z)));
            p.push(d("sofa_back", CLASS.sofa, v(0.0, 0.42, 0.0), v(size.x, 0.85, 0.2)));
            p.push(d("sofa_arm", CLASS.sofa, v(0.0, 0.42, 0.2), v(0.18, 0.62, size.z)));
            p.push(d("sofa_arm", CLASS.sofa, v(size.x - 0.18, 0.42, 0.2), v(size.x, 0.62, size.z)));
            legs(&mut p, "sofa_leg", CLASS.sofa, size, 0.1, 0.05);
        }
        5 => {
            size = v(rng.range(1.4, 1.8), rng.range(0.9, 1.2), rng.range(2.0, 2.2));
            p.push(d("bed_frame", CLASS.bed, v(0.0, 0.0, 0.06), v(size.x, 0.3, size.z)));
            p.push(d(
                "bed_mattress",
                CLASS.bed,
                v(0.02, 0.3, 0.08),
                v(size.x - 0.02, 0.52, size.z),
            ));
            p.push(d("bed_headboard", CLASS.bed, Vec3::ZERO, v(size.x, size.y, 0.06)));
            p.push(d("pillow", CLASS.cushion, v(0.1, 0.52, 0.1), v(0.6, 0.64, 0.5)));
        }
        6 => {
            size = v(0.5, rng.range(0.8, 1.6), 0.5);
            p.push(d("plant_pot", CLASS.plant, v(0.1, 0.0, 0.1), v(0.4, 0.35, 0.4)));
            p.push(d("plant_leaves", CLASS.plant, v(0.0, 0.35, 0.0), v(0.5, size.y, 0.5)));
        }
        7 => {
            size = v(rng.range(1.0, 1.8), 1.15, 0.4);
            p.push(d("media_cabinet", CLASS.cabinet, Vec3::ZERO, v(size.x, 0.5, 0.4)));
            p.push(d(
                "tv_screen",
                CLASS.tv,
                v(0.15 * size.x, 0.55, 0.15),
                v(0.85 * size.x, 1.15, 0.2),
            ));
        }
        8 => {
            size = v(0.36, rng.range(1.4, 1.8), 0.36);
            p.push(d("lamp_pole", CLASS.lighting, v(0.16, 0.0, 0.16), v(0.2, size.y - 0.3, 0.2)));
            p.push(d("lamp_shade", CLASS.lighting, v(0.0, size.y - 0.3, 0.0), size));
        }
        9 => {
            let s = rng.range(0.3, 0.6);
            size = v(s, s * rng.range(0.6, 1.0), s * rng.range(0.7, 1.0));
            p.push(d("storage_box", CLASS.objects, Vec3::ZERO, size));
        }
        _ => {
            size = v(rng.range(0.8, 1.2), rng.range(0.8, 1.1), 0.45);
            p.push(d("chest_of_drawers", CLASS.chest, Vec3::ZERO, size));
        }
    }
    (p, size)
}
