//! A posed body put on a real piece the way a person would use it, in the piece's frame.
//!
//! - **Sitting**: the body is turned to face away from the backrest (any way on a stool), set at
//!   a place across the seat, and lowered from above the piece until it first touches something
//!   (downward rays from its vertices). Lowered like that at every depth from the back of the
//!   piece to its front, 1.5 cm apart, the places where the buttocks or thighs are what touches
//!   a seat top, with the feet on the floor or hanging at most 10 cm above it (any height on a
//!   bar stool), are the ones a person sits at; the back-most of them has the back at the
//!   backrest. A third of the upright sitters sit a little forward of
//!   it; a reclined one never does.
//! - **Lying**: the body is turned head to the bed's head end, set at a place across the bed,
//!   and lowered in the same way at every place along it. A place is lain at when the hips
//!   rest on the mattress; where the bed has pillows, the head must rest on one (sinking up
//!   to 4 cm into it: pillows are soft), the body tilted head-up by up to 15 degrees for it;
//!   a pose that holds its head up (lying on its side, propped on an arm) has it over one.
//!   With no pillow, one of the places nearest the head end is drawn.
//!
//! Then the body sinks into the surface or floats above it by the support jitter (at most
//! 2 cm) and no vertex may be deeper than the penetration bound inside the piece.

use super::{Piece, Use};
use crate::body::{Body, BodyError, BodyParams, PosedBody};
use crate::synth::axis_angle;
use crate::synth::build::{Expect, PENETRATION, Reject, RoomWall, jit};
use crate::synth::regions::{BodyRegions, Region};
use crate::synth::rng::Rng;
use glam::{Quat, Vec3};

/// A body put on a piece.
pub(crate) struct Rested {
    /// The contacts the sample must show.
    pub expect: Vec<Expect>,
    /// A room wall behind the piece, if the room has one there.
    pub wall: Option<RoomWall>,
}

/// The scan step along the piece (metres).
const STEP: f32 = 0.015;
/// Vertices used while scanning (every n-th); the final drop uses all of them.
const SCAN_EVERY: usize = 8;
/// The lowest a seat top or a mattress may be (metres): below it, what is touched is a
/// stretcher or the floor.
const LOWEST_SUPPORT: f32 = 0.2;
/// What a lying body's hips are: they rest on the mattress, whatever rests on the pillows.
const HIPS: [Region; 3] = [Region::Buttocks, Region::PelvisFront, Region::Thigh];
/// How far above the floor a sitter's feet may hang on a seat lower than [`HIGH_SEAT`]
/// (metres): a short person sat back on a chair of 45-48 cm.
const FEET_HANG: f32 = 0.1;
/// A seat this high lets the feet hang.
const HIGH_SEAT: f32 = 0.6;

/// What lowering the body at one place gives.
struct Drop {
    /// How far the body moved down from its lifted position.
    by: f32,
    /// The gap under each scanned vertex once down (infinite where nothing is below).
    gap: Vec<f32>,
    /// Where the ray under each meets the piece, whether that is the piece (not the ground),
    /// and its class.
    under: Vec<(Vec3, bool, u8)>,
}

/// How far a head sinks into a pillow (metres): pillows are soft.
const PILLOW_GIVE: f32 = 0.04;

/// Lowers the body (its vertices `v`, those of `idx`, moved by `offset`) from above the piece
/// until it touches; with `soft`, the head's vertices over that class (pillows) sink
/// [`PILLOW_GIVE`] into it first.
fn lowered(
    piece: &Piece,
    v: &[Vec3],
    idx: &[usize],
    offset: Vec3,
    soft: Option<(&BodyRegions, u8)>,
) -> Drop {
    let low = idx.iter().map(|&i| v[i].y).fold(f32::INFINITY, f32::min);
    let lift = piece.hi.y + 0.05 - (low + offset.y);
    let max_t = piece.hi.y + 3.0;
    let mut t = Vec::with_capacity(idx.len());
    let mut under = Vec::with_capacity(idx.len());
    for &i in idx {
        let o = v[i] + offset + Vec3::Y * lift;
        match piece.bvh.ray_cast(o, Vec3::NEG_Y, max_t) {
            Some(h) => {
                let class = piece.scene.triangle_label(h.triangle as usize);
                let give = match soft {
                    Some((regions, c)) if c == class && regions.region[i] == Region::Head => {
                        PILLOW_GIVE
                    }
                    _ => 0.0,
                };
                t.push(h.t + give);
                under.push((h.point, !piece.is_ground(h.triangle), class));
            }
            None => {
                t.push(f32::INFINITY);
                under.push((Vec3::NEG_INFINITY, false, crate::scene::labels::VOID));
            }
        }
    }
    let by = t.iter().copied().fold(f32::INFINITY, f32::min);
    let gap = t.iter().map(|x| x - by).collect();
    Drop { by: by - lift, gap, under }
}

/// The least gap over the scanned vertices of `regions` whose support is the piece at a seat
/// or mattress height (and of `class`, when given).
fn support_gap(
    d: &Drop,
    idx: &[usize],
    regions: &BodyRegions,
    want: &[Region],
    class: Option<u8>,
) -> f32 {
    idx.iter()
        .enumerate()
        .filter(|(_, i)| want.contains(&regions.region[**i]))
        .filter(|(k, _)| {
            let (at, on_piece, c) = d.under[*k];
            on_piece && at.y >= LOWEST_SUPPORT && class.is_none_or(|w| w == c)
        })
        .map(|(k, _)| d.gap[k])
        .fold(f32::INFINITY, f32::min)
}

/// The seat top the buttocks and thighs rest on, if they rest on one: the seat vertices within
/// 3 cm of a support at least [`LOWEST_SUPPORT`] high must span 10 cm front to back (thighs
/// along a seat, not a backrest's top or an armrest's edge under them).
fn seat_top(
    d: &Drop,
    idx: &[usize],
    regions: &BodyRegions,
    v: &[Vec3],
    forward: Vec3,
) -> Option<f32> {
    let (mut top, mut lo, mut hi) = (f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY);
    for (k, i) in idx.iter().enumerate() {
        let (at, on_piece, _) = d.under[k];
        if Region::SEAT.contains(&regions.region[*i])
            && on_piece
            && at.y >= LOWEST_SUPPORT
            && d.gap[k] < 0.03
        {
            top = top.max(at.y);
            let along = v[*i].dot(forward);
            lo = lo.min(along);
            hi = hi.max(along);
        }
    }
    (hi - lo >= 0.10).then_some(top)
}

/// The least gap under the hips where what is under them is the mattress: within 5 cm below
/// and 8 cm above its top (sheets and covers), no pillow, short of the head end's last tenth.
fn hips_gap(d: &Drop, idx: &[usize], regions: &BodyRegions, piece: &Piece, cushion: u8) -> f32 {
    let (Some(top), Some(head)) = (piece.mattress, piece.head) else { return f32::INFINITY };
    let mid = (piece.lo + piece.hi) * 0.5;
    let half_along = ((piece.hi - piece.lo) * 0.5).dot(head.abs()).max(1e-3);
    idx.iter()
        .enumerate()
        .filter(|(k, i)| {
            let (at, on_piece, class) = d.under[*k];
            HIPS.contains(&regions.region[**i])
                && on_piece
                && class != cushion
                && (top - 0.05..=top + 0.08).contains(&at.y)
                && (at - mid).dot(head) / half_along < 0.8
        })
        .map(|(k, _)| d.gap[k])
        .fold(f32::INFINITY, f32::min)
}

fn region_gap(d: &Drop, idx: &[usize], regions: &BodyRegions, want: Region) -> (f32, f32) {
    let mut best = (f32::INFINITY, 0.0);
    for (k, i) in idx.iter().enumerate() {
        if regions.region[*i] == want && d.gap[k] < best.0 {
            best = (d.gap[k], d.under[k].0.y);
        }
    }
    best
}

/// Turns the posed body about the vertical through its pelvis by `yaw`, then tilts it by
/// `tilt` about `axis`.
fn turned(
    body: &dyn Body,
    params: &mut BodyParams,
    yaw: f32,
    tilt: (Vec3, f32),
) -> Result<PosedBody, BodyError> {
    let q = Quat::from_axis_angle(tilt.0, tilt.1) * Quat::from_rotation_y(yaw);
    params.global_orient = axis_angle(q * Quat::from_scaled_axis(params.global_orient));
    body.pose(params)
}

/// Moves a posed body (and its parameters) by `by`.
pub(crate) fn translate(posed: &mut PosedBody, params: &mut BodyParams, by: Vec3) {
    for v in posed.vertices.iter_mut().chain(&mut posed.joints).chain(&mut posed.body_joints) {
        *v += by;
    }
    for t in &mut posed.transforms {
        t.translation += glam::Vec3A::from(by);
    }
    params.transl += by;
}

/// What a body is put on a piece with.
pub(crate) struct Request<'a> {
    /// The body model (to turn the body).
    pub body: &'a dyn Body,
    /// The body's regions (all vertices).
    pub regions: &'a BodyRegions,
    /// `sitting` or `lying`.
    pub family: &'a str,
    /// A reclined pose: the back must touch the backrest.
    pub needs_backrest: bool,
}

/// Puts the body (`params`, posed as `posed`: upright bodies facing +Z, lying ones head to -Z)
/// on `piece`; `Ok(Err(reason))` when it cannot be put there.
pub(crate) fn rest_on(
    r: &Request,
    params: &mut BodyParams,
    posed: &mut PosedBody,
    piece: &Piece,
    rng: &mut Rng,
) -> Result<Result<Rested, Reject>, BodyError> {
    let lying = r.family == "lying";
    if lying != (piece.usage == Use::Bed) {
        return Ok(Err("piece unsuited"));
    }
    // the direction the body must face (sitting) or put its head to (lying)
    let (forward, yaw) = if lying {
        let h = piece.head.unwrap_or(Vec3::NEG_Z);
        (h, (-h.x).atan2(-h.z) + rng.gauss(2f32.to_radians(), 4f32.to_radians()))
    } else {
        let f = piece.faces.unwrap_or_else(|| {
            let a = rng.range(0.0, std::f32::consts::TAU);
            Vec3::new(a.sin(), 0.0, a.cos())
        });
        (f, f.x.atan2(f.z) + rng.gauss(4f32.to_radians(), 8f32.to_radians()))
    };
    let lateral = Vec3::new(forward.z, 0.0, -forward.x);
    let mid = (piece.lo + piece.hi) * 0.5;
    let half = (piece.hi - piece.lo) * 0.5;
    let half_across = half.dot(lateral.abs());
    let half_along = half.dot(forward.abs());
    // how far the body reaches to each side of its pelvis once turned: the trunk stays 10 cm
    // inside the piece, and nothing reaches more than 15 cm beyond it
    let reach = |trunk: bool| {
        let p = posed.body_joints[0];
        posed
            .vertices
            .iter()
            .zip(&r.regions.region)
            .filter(|(_, g)| !trunk || Region::TRUNK.contains(g))
            .map(|(v, _)| {
                let d = *v - p;
                // the body's own lateral axis is X before it is turned
                d.x.abs()
            })
            .fold(0.0f32, f32::max)
    };
    let room = (half_across - reach(true) - 0.1).min(half_across - reach(false) + 0.15);
    let across = rng.range(-1.0, 1.0) * room.max(0.0);
    let tilt_axis = forward.cross(Vec3::Y);
    let cushion = crate::scene::labels::class_id("cushion").unwrap_or(0);
    let soft = lying.then_some((r.regions, cushion));
    let forward_sit = !lying && !r.needs_backrest && !rng.chance(0.65);
    let sink = jit(rng);
    let draw = rng.f32();

    let start = params.clone();
    // the body turned (and tilted) for each try, and the place chosen: (try, offset)
    let mut bodies: Vec<(PosedBody, BodyParams)> = Vec::new();
    let mut chosen: Option<(usize, Vec3)> = None;
    // lying: the best place with the head over a pillow (its gap, plus a little per degree of
    // tilt), and the places where the hips rest on the mattress at no tilt
    let mut over_pillow: Option<(f32, usize, Vec3)> = None;
    let mut hips_down: Vec<(f32, Vec3)> = Vec::new();
    let tilts: &[f32] = if lying { &[0.0, 5.0, 10.0, 15.0] } else { &[0.0] };
    for (ti, &tilt) in tilts.iter().enumerate() {
        let mut p = start.clone();
        let body_now = turned(r.body, &mut p, yaw, (tilt_axis, tilt.to_radians()))?;
        let v = &body_now.vertices;
        let idx: Vec<usize> = (0..v.len()).step_by(SCAN_EVERY).collect();
        let pelvis = body_now.body_joints[0];
        // sitters from behind the piece to its front; liers from the bed's middle less a
        // quarter of its length (the pelvis of a body whose head is on the pillow is nearer)
        let from = if lying { -0.5 * half_along } else { -half_along - 0.1 };
        let steps = ((half_along + 0.1 - from) / STEP).ceil() as i32;
        let mut seated: Vec<(f32, Vec3)> = Vec::new();
        for k in 0..=steps {
            let s = from + k as f32 * STEP;
            let target = mid + lateral * across + forward * s;
            let offset = Vec3::new(target.x - pelvis.x, 0.0, target.z - pelvis.z);
            let d = lowered(piece, v, &idx, offset, soft);
            if !d.by.is_finite() {
                continue;
            }
            if lying {
                // the hips rest on the mattress (the shoulders alone on a pillow is no lying)
                if hips_gap(&d, &idx, r.regions, piece, cushion) > 0.03 {
                    continue;
                }
                if ti == 0 {
                    hips_down.push((s, offset));
                }
                let head = support_gap(&d, &idx, r.regions, &[Region::Head], Some(cushion));
                let score = head + 0.002 * tilt;
                if head.is_finite() && over_pillow.is_none_or(|b| score < b.0) {
                    over_pillow = Some((score, ti, offset));
                }
            } else {
                if support_gap(&d, &idx, r.regions, &Region::SEAT, None) > 0.015 {
                    continue;
                }
                let Some(seat_top) = seat_top(&d, &idx, r.regions, v, forward) else {
                    continue;
                };
                let (feet, _) = region_gap(&d, &idx, r.regions, Region::Foot);
                if seat_top < HIGH_SEAT && feet > FEET_HANG {
                    continue;
                }
                seated.push((s, offset));
            }
        }
        bodies.push((body_now, p));
        if let Some(first) = seated.first() {
            // the back-most place, or a little forward of it
            let want = if forward_sit { first.0 + 0.02 + 0.06 * draw } else { first.0 };
            let pick = seated.iter().rfind(|(s, _)| *s <= want + 1e-4).unwrap_or(first);
            chosen = Some((ti, pick.1));
        }
    }
    if lying {
        chosen = match over_pillow {
            Some((_, ti, offset)) => Some((ti, offset)),
            None if !hips_down.is_empty() => Some((0, pick_lying(&hips_down, draw))),
            None => None,
        };
    }
    let Some((ti, offset)) = chosen else {
        return Ok(Err(if lying { "no place to lie on the bed" } else { "no place on the seat" }));
    };
    let (mut body_now, mut p) = bodies.swap_remove(ti);
    let all: Vec<usize> = (0..body_now.vertices.len()).collect();
    let d = lowered(piece, &body_now.vertices, &all, offset, soft);
    if !d.by.is_finite() {
        return Ok(Err("off the piece"));
    }
    translate(&mut body_now, &mut p, offset + Vec3::Y * (sink - d.by));
    let deep = body_now.vertices.iter().zip(&r.regions.region).any(|(v, g)| {
        let allowed =
            if lying && *g == Region::Head { PENETRATION + PILLOW_GIVE } else { PENETRATION };
        piece.sdf.value(*v) < -allowed
    });
    if deep {
        return Ok(Err("penetration"));
    }

    let classes = piece.classes();
    let floor = crate::scene::labels::class_id("floor").unwrap_or(0);
    let mut expect = Vec::new();
    if lying {
        expect.push(Expect {
            regions: &Region::TRUNK,
            classes: classes.clone(),
            min: 3,
            reason: "trunk unsupported",
        });
    } else {
        expect.push(Expect {
            regions: &Region::SEAT,
            classes: classes.clone(),
            min: 3,
            reason: "no seat contact",
        });
        if r.needs_backrest {
            expect.push(Expect {
                regions: &[Region::TorsoBack],
                classes: classes.clone(),
                min: 2,
                reason: "back off the backrest",
            });
        }
        let feet_low = body_now
            .vertices
            .iter()
            .zip(&r.regions.region)
            .filter(|(_, g)| **g == Region::Foot)
            .map(|(v, _)| v.y)
            .fold(f32::INFINITY, f32::min);
        if feet_low < 0.03 {
            expect.push(Expect {
                regions: &[Region::Foot],
                classes: vec![floor],
                min: 1,
                reason: "feet off the floor",
            });
        }
    }
    // a wall behind the backrest or the headboard, in half the rooms
    let behind = if lying { forward } else { -forward };
    let wall =
        (behind.x.abs() < 0.5 && (piece.faces.is_some() || lying) && rng.chance(0.5)).then(|| {
            let gap = rng.range(0.0, 0.05);
            if behind.z < 0.0 {
                RoomWall { z: piece.lo.z - gap, negative: true, door: None }
            } else {
                RoomWall { z: piece.hi.z + gap, negative: false, door: None }
            }
        });
    *params = p;
    *posed = body_now;
    Ok(Ok(Rested { expect, wall }))
}

/// One of the lying places within 12 cm of the one nearest the head end, drawn by `u`.
fn pick_lying(valid: &[(f32, Vec3)], u: f32) -> Vec3 {
    let top = valid.iter().map(|x| x.0).fold(f32::NEG_INFINITY, f32::max);
    let near: Vec<Vec3> = valid.iter().filter(|x| x.0 >= top - 0.12).map(|x| x.1).collect();
    near[((u * near.len() as f32) as usize).min(near.len() - 1)]
}
