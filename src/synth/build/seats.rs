//! Seats built under a sitting body: a chair, an armchair, a sofa, a stool, a bench, the edge
//! of a bed or a toilet, each with its seat top at the buttocks and, where it has one, a
//! backrest tangent to the back or a little behind it.

use super::{
    BodyView, Built, CLASS, Kind, PENETRATION, Reject, Role, Solid, expect, jit, legs_under,
    max_of, min_of,
};
use crate::synth::regions::Region;
use crate::synth::rng::Rng;
use glam::{Quat, Vec3};

/// Where a seated body sits.
struct SeatFrame {
    top: f32,
    knee_z: f32,
    back_z: f32,
    thigh_x: (f32, f32),
    trunk_tilt: f32,
}

fn seat_frame(b: &BodyView, rng: &mut Rng, floor_y: f32) -> Result<SeatFrame, Reject> {
    let low = min_of(b.pts(&Region::SEAT).map(|v| v.y)).ok_or("no seat regions")?;
    let top = low - jit(rng);
    if !(0.25..=0.75).contains(&(top - floor_y)) {
        return Err("seat height out of range");
    }
    let j = b.joints;
    let knee_z = (j[4].z + j[5].z) * 0.5;
    let near = |v: &Vec3| v.y < low + 0.12;
    let back_z = min_of(b.pts(&[Region::Buttocks, Region::Thigh]).filter(near).map(|v| v.z))
        .ok_or("no buttocks")?;
    let xs: Vec<f32> = b
        .pts(&[Region::Buttocks, Region::Thigh])
        .filter(|v| v.y < low + 0.15)
        .map(|v| v.x)
        .collect();
    let thigh_x = (
        min_of(xs.iter().copied()).ok_or("no thighs")?,
        max_of(xs.iter().copied()).ok_or("no thighs")?,
    );
    let trunk = j[12] - j[0];
    Ok(SeatFrame { top, knee_z, back_z, thigh_x, trunk_tilt: (-trunk.z).atan2(trunk.y) })
}

/// A backrest to put behind a seated body (see [`backrest`]).
struct Backrest {
    /// The part's name.
    name: &'static str,
    /// The part's class.
    class: u8,
    /// Its extent along x.
    span: (f32, f32),
    /// The seat's top (y), where the backrest's front face starts.
    seat_top: f32,
    /// How far it leans back from the vertical (radians).
    tilt: f32,
    /// Its height along its own up axis (metres).
    height: f32,
    /// Its thickness (metres).
    thick: f32,
    /// The gap between its front face and the body (metres).
    gap: f32,
}

/// A backrest tilted back by `tilt` whose front face is `gap` behind the body's back-most point
/// (along its normal) between the seat and the backrest's top. Returns it and where its front
/// face meets the seat (z).
fn backrest(b: &BodyView, r: Backrest) -> Result<(Solid, f32), Reject> {
    let Backrest { name, class, span: (x0, x1), seat_top, tilt, height, thick, gap } = r;
    let n = Vec3::new(0.0, tilt.sin(), tilt.cos());
    let u = Vec3::new(0.0, tilt.cos(), -tilt.sin());
    let y_max = seat_top + height * tilt.cos() + 0.02;
    let d = min_of(
        b.pts_where(|v| v.x > x0 && v.x < x1 && v.y > seat_top - 0.01 && v.y < y_max)
            .map(|v| n.dot(v)),
    )
    .ok_or("nothing to lean on")?
        - gap;
    let z0 = (d - tilt.sin() * seat_top) / tilt.cos();
    let p0 = Vec3::new((x0 + x1) * 0.5, seat_top, z0);
    let s = Solid {
        name,
        class,
        center: p0 + u * (height * 0.5) - n * (thick * 0.5),
        half: Vec3::new((x1 - x0) * 0.5, height * 0.5, thick * 0.5),
        rot: Quat::from_rotation_x(-tilt),
        role: Role::Support,
    };
    Ok((s, z0))
}

/// Moves `faces` (axis, +1 for the max face / -1 for the min face) of an axis-aligned support
/// inwards until no vertex is deeper than [`PENETRATION`] inside; false if it gets smaller than
/// `min` along any axis.
fn fit(s: &mut Solid, b: &BodyView, faces: &[(usize, f32)], min: Vec3) -> bool {
    for _ in 0..8 {
        let (mut lo, mut hi) = (s.lo(), s.hi());
        let mut moved = false;
        for v in b.v {
            if !(v.cmpgt(lo).all() && v.cmplt(hi).all()) {
                continue;
            }
            if (*v - lo).min(hi - *v).min_element() < PENETRATION {
                continue;
            }
            let mut best: Option<(f32, usize, f32)> = None;
            for &(axis, sign) in faces {
                let need = if sign > 0.0 { hi[axis] - v[axis] } else { v[axis] - lo[axis] };
                if best.is_none_or(|x| need < x.0) {
                    best = Some((need, axis, sign));
                }
            }
            let Some((_, axis, sign)) = best else { return false };
            if sign > 0.0 {
                hi[axis] = v[axis] - 0.005;
            } else {
                lo[axis] = v[axis] + 0.005;
            }
            moved = true;
        }
        s.set(lo, hi);
        if (hi - lo).cmplt(min).any() {
            return false;
        }
        if !moved {
            return true;
        }
    }
    false
}

/// The x axis, for [`fit`]'s faces.
const X: usize = 0;
/// The z axis, for [`fit`]'s faces.
const Z: usize = 2;

/// Builds the seat of `kind` under the body (a reclined pose `needs_backrest`).
pub(super) fn seat(
    kind: Kind,
    b: &BodyView,
    rng: &mut Rng,
    needs_backrest: bool,
    out: &mut Built,
) -> Result<(), Reject> {
    let f = seat_frame(b, rng, out.floor_y)?;
    let fy = out.floor_y;
    let thigh_c = (f.thigh_x.0 + f.thigh_x.1) * 0.5;
    let thigh_w = f.thigh_x.1 - f.thigh_x.0;
    let touching = needs_backrest || rng.chance(0.65);
    let lean_tilt = (f.trunk_tilt + rng.gauss(2f32.to_radians(), 4f32.to_radians()))
        .clamp(-5f32.to_radians(), 35f32.to_radians());
    let (tilt, gap) = if touching {
        (lean_tilt, jit(rng))
    } else {
        (rng.range(0.0, 12f32.to_radians()), rng.range(0.03, 0.15))
    };
    let front = f.knee_z - rng.range(0.03, 0.12);
    let (seat_class, seat_name) = match kind {
        Kind::Chair => (CLASS.chair, "chair_seat"),
        Kind::Armchair => (CLASS.chair, "armchair_seat"),
        Kind::Stool => (CLASS.stool, "stool_seat"),
        Kind::Sofa => (CLASS.sofa, "sofa_seat"),
        Kind::BedEdge => (CLASS.bed, "bed_mattress"),
        Kind::Toilet => (CLASS.toilet, "toilet_bowl"),
        _ => (CLASS.seating, "bench_seat"),
    };
    let min_seat = Vec3::new(0.25, 0.02, 0.2);
    let seat_box = |lo: Vec3, hi: Vec3, faces: &[(usize, f32)]| -> Result<Solid, Reject> {
        let mut s = Solid::support(seat_name, seat_class, lo, hi);
        if !fit(&mut s, b, faces, min_seat) {
            return Err("the seat would cut the legs");
        }
        Ok(s)
    };
    let sides = [(Z, 1.0), (X, 1.0), (X, -1.0)];
    match kind {
        Kind::Chair | Kind::Armchair | Kind::Sofa => {
            let (w, cx, back_h, back_t, name) = match kind {
                Kind::Chair => {
                    let w = (thigh_w + 2.0 * rng.range(0.01, 0.06)).max(rng.range(0.4, 0.5));
                    (w, thigh_c, rng.range(0.35, 0.55), rng.range(0.025, 0.05), "chair_back")
                }
                Kind::Armchair => {
                    let w = thigh_w + 2.0 * rng.range(0.02, 0.06);
                    (w, thigh_c, rng.range(0.4, 0.55), rng.range(0.1, 0.15), "armchair_back")
                }
                _ => {
                    let w = rng.range(1.5, 2.2);
                    let slack = (w - thigh_w) * 0.5 - 0.05;
                    let cx = thigh_c + rng.range(-slack, slack);
                    (w, cx, rng.range(0.35, 0.5), rng.range(0.15, 0.25), "sofa_back")
                }
            };
            let (x0, x1) = (cx - w * 0.5, cx + w * 0.5);
            let back = Backrest {
                name,
                class: seat_class,
                span: (x0, x1),
                seat_top: f.top,
                tilt,
                height: back_h,
                thick: back_t,
                gap,
            };
            let (back, z0) = backrest(b, back)?;
            if front - z0 < 0.15 {
                return Err("seat too shallow");
            }
            let bottom = if kind == Kind::Chair { f.top - rng.range(0.03, 0.06) } else { fy + 0.1 };
            let s =
                seat_box(Vec3::new(x0, bottom, z0 - back_t), Vec3::new(x1, f.top, front), &sides)?;
            let (lo, hi) = (s.lo(), s.hi());
            out.solids.push(s);
            out.solids.push(back);
            let (leg_name, leg_size) = match kind {
                Kind::Chair => ("chair_leg", rng.range(0.025, 0.04)),
                Kind::Armchair => ("armchair_leg", 0.05),
                _ => ("sofa_leg", 0.05),
            };
            legs_under(out, b, (leg_name, seat_class), lo, hi, leg_size, 0.01);
            if kind != Kind::Chair {
                let arm_h = f.top + rng.range(0.15, 0.25);
                let arm_w = rng.range(0.1, 0.2);
                let arm_name = if kind == Kind::Sofa { "sofa_arm" } else { "armchair_arm" };
                for s in [-1.0f32, 1.0] {
                    let edge = if s > 0.0 { hi.x } else { lo.x };
                    let body = max_of(
                        b.pts_where(|v| v.y < arm_h + 0.03 && v.z > lo.z && v.z < hi.z)
                            .map(|v| v.x * s),
                    )
                    .unwrap_or(f32::MIN);
                    let inner = (edge * s).max(body + rng.range(0.0, 0.04) + jit(rng) * 0.5) * s;
                    let arm = Solid::support(
                        arm_name,
                        seat_class,
                        Vec3::new(inner, fy + 0.1, lo.z),
                        Vec3::new(inner + s * arm_w, arm_h, hi.z),
                    );
                    out.solids.push(arm);
                }
            }
            out.expect.push(expect(&Region::SEAT, &[seat_class], 3, "no seat contact"));
        }
        Kind::Stool | Kind::Bench | Kind::BedEdge => {
            let (w, depth, t) = match kind {
                Kind::Stool => {
                    let s = rng.range(0.32, 0.42);
                    (s, s, 0.04)
                }
                Kind::Bench => (rng.range(1.2, 2.0), rng.range(0.35, 0.45), 0.05),
                _ => (rng.range(0.9, 1.8), rng.range(1.9, 2.1), rng.range(0.15, 0.25)),
            };
            let slack = ((w - thigh_w) * 0.5 - 0.05).max(0.0);
            let cx =
                thigh_c + rng.range(-slack, slack) * if kind == Kind::Stool { 0.2 } else { 1.0 };
            let (z0, z1) = if kind == Kind::BedEdge {
                let z1 = f.knee_z - rng.range(0.05, 0.15);
                (z1 - depth, z1)
            } else {
                let z0 = f.back_z - rng.range(0.0, 0.06);
                (z0, (z0 + depth).min(front.max(z0 + 0.2)))
            };
            let lo = Vec3::new(cx - w * 0.5, f.top - t, z0);
            let hi = Vec3::new(cx + w * 0.5, f.top, z1);
            let s = seat_box(lo, hi, &sides)?;
            let (lo, hi) = (s.lo(), s.hi());
            out.solids.push(s);
            match kind {
                Kind::Stool => legs_under(out, b, ("stool_leg", CLASS.stool), lo, hi, 0.03, 0.02),
                Kind::Bench => {
                    for x in [lo.x + 0.05, hi.x - 0.1] {
                        let leg = Solid::support(
                            "bench_leg",
                            CLASS.seating,
                            Vec3::new(x, fy, lo.z + 0.02),
                            Vec3::new(x + 0.05, lo.y, hi.z - 0.02),
                        );
                        if !b.penetrates(&leg) {
                            out.solids.push(leg);
                        }
                    }
                }
                _ => {
                    let mut frame = Solid::support(
                        "bed_frame",
                        CLASS.bed,
                        Vec3::new(lo.x + 0.02, fy + 0.1, lo.z + 0.02),
                        Vec3::new(hi.x - 0.02, lo.y, hi.z - 0.02),
                    );
                    if frame.half.y > 0.01 && fit(&mut frame, b, &[(Z, 1.0)], Vec3::splat(0.02)) {
                        out.solids.push(frame);
                    }
                    out.solids.push(Solid::support(
                        "bed_headboard",
                        CLASS.bed,
                        Vec3::new(lo.x, fy, lo.z - 0.06),
                        Vec3::new(hi.x, hi.y + rng.range(0.4, 0.7), lo.z),
                    ));
                }
            }
            out.expect.push(expect(&Region::SEAT, &[seat_class], 3, "no seat contact"));
        }
        _ => {
            // a toilet: the bowl from the floor to the seat, the tank behind the back
            let w = rng.range(0.36, 0.42);
            let (tank_t, tank_h) = (rng.range(0.18, 0.22), rng.range(0.3, 0.45));
            let tank_gap = if rng.chance(0.5) { jit(rng) } else { rng.range(0.03, 0.15) };
            let tank = Backrest {
                name: "toilet_tank",
                class: CLASS.toilet,
                span: (thigh_c - 0.25, thigh_c + 0.25),
                seat_top: f.top,
                tilt: 0.0,
                height: tank_h,
                thick: tank_t,
                gap: tank_gap,
            };
            let (tank, z0) = backrest(b, tank)?;
            let z1 = (f.knee_z - 0.12).min(z0 + 0.55);
            if z1 - z0 < 0.25 {
                return Err("seat too shallow");
            }
            let s = seat_box(
                Vec3::new(thigh_c - w * 0.5, fy, z0 - tank_t),
                Vec3::new(thigh_c + w * 0.5, f.top, z1),
                &sides,
            )?;
            out.solids.push(s);
            out.solids.push(tank);
            out.expect.push(expect(&Region::SEAT, &[CLASS.toilet], 3, "no seat contact"));
        }
    }
    Ok(())
}
