//! The support sets other than seats, and the dispatch to them: a rug, a counter in front, a
//! cabinet beside, a table or counter top under a reaching hand, a wall at the fingertips or
//! at the back, a door or wardrobe to lean on, a bed or sofa to lie on.

use super::seats::seat;
use super::{
    BodyView, Built, CLASS, Kind, Reject, RoomWall, Solid, expect, jit, legs_under, max_of, min_of,
};
use crate::synth::regions::Region;
use crate::synth::rng::Rng;
use glam::Vec3;

/// The regions that stand on the floor.
const FEET_ON_FLOOR: &[Region] = &[Region::Foot];

/// Builds the support set of `kind` around the body.
pub(crate) fn build(
    kind: Kind,
    family: &str,
    b: &BodyView,
    rng: &mut Rng,
    needs_backrest: bool,
) -> Result<Built, Reject> {
    // what the body rests on is at its resting regions' lowest point (minus the jitter), but
    // never more than 2.5 cm above its lowest vertex: a hand or an arm under a lying body sinks
    // into the mattress as it would, within the penetration bound
    let rests_on: &[Region] = match family {
        "sitting_floor" => &[Region::Buttocks, Region::Thigh],
        "kneeling" => &[Region::Shin],
        "lying" => &Region::TRUNK,
        _ => &[],
    };
    let support_top = match min_of(b.pts(rests_on).map(|v| v.y)) {
        Some(y) => (y - jit(rng)).min(b.lo.y + 0.025),
        None => b.lo.y - jit(rng),
    };
    let mut out = Built {
        solids: Vec::new(),
        floor_y: support_top,
        expect: Vec::new(),
        wall: None,
        rest_class: CLASS.floor,
        keep_clear: Vec::new(),
    };
    match kind {
        Kind::Floor => {}
        Kind::Rug => rug(b, rng, &mut out),
        Kind::Counter => counter_in_front(b, rng, &mut out)?,
        Kind::Cabinet => cabinet_beside(b, rng, &mut out)?,
        Kind::Table | Kind::CounterUnderHand => under_hand(kind, b, rng, &mut out)?,
        Kind::WallAtHand => wall_at_hand(b, rng, &mut out)?,
        Kind::LeanWall | Kind::LeanDoor | Kind::LeanWardrobe => lean(kind, b, rng, &mut out)?,
        Kind::Chair
        | Kind::Armchair
        | Kind::Stool
        | Kind::Sofa
        | Kind::BedEdge
        | Kind::Toilet
        | Kind::Bench => seat(kind, b, rng, needs_backrest, &mut out)?,
        Kind::LieBed => lie_bed(b, rng, &mut out)?,
        Kind::LieSofa => lie_sofa(b, rng, &mut out)?,
        // real pieces are put in place by `synth::real`, not built
        Kind::RealSeat | Kind::RealBed => return Err("real furniture is not built"),
    }
    match family {
        "sitting_floor" => out.expect.push(expect(
            &[Region::Buttocks, Region::Thigh],
            &[CLASS.floor],
            2,
            "buttocks off the floor",
        )),
        "kneeling" => {
            out.expect.push(expect(&[Region::Shin], &[CLASS.floor], 2, "knees off the floor"))
        }
        "lying" => {
            out.expect.push(expect(&Region::TRUNK, &[out.rest_class], 3, "trunk unsupported"))
        }
        _ => out.expect.push(expect(FEET_ON_FLOOR, &[CLASS.floor], 1, "feet off the floor")),
    }
    Ok(out)
}

fn rug(b: &BodyView, rng: &mut Rng, out: &mut Built) {
    let top = out.floor_y;
    out.floor_y = top - rng.range(0.008, 0.025);
    let size = Vec3::new(rng.range(1.2, 2.4), 0.0, rng.range(1.2, 3.0))
        .max(b.hi - b.lo + Vec3::splat(0.3));
    let slack = size - (b.hi - b.lo) - Vec3::splat(0.3);
    let centre = (b.lo + b.hi) * 0.5
        + Vec3::new(rng.range(-0.5, 0.5) * slack.x, 0.0, rng.range(-0.5, 0.5) * slack.z);
    out.solids.push(Solid::support(
        "rug",
        CLASS.floor,
        Vec3::new(centre.x - size.x * 0.5, out.floor_y, centre.z - size.z * 0.5),
        Vec3::new(centre.x + size.x * 0.5, top, centre.z + size.z * 0.5),
    ));
}

fn counter_in_front(b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let top = out.floor_y + rng.range(0.85, 0.95);
    let w = rng.range(1.0, 2.4);
    let cx = b.joints[0].x + rng.range(-0.3, 0.3) * (w - 0.6);
    let (x0, x1) = (cx - w * 0.5, cx + w * 0.5);
    let front = max_of(b.pts_where(|v| v.y < top + 0.03 && v.x > x0 && v.x < x1).map(|v| v.z))
        .ok_or("no body in front of the counter")?;
    let z = front + rng.range(0.0, 0.1) + jit(rng) * 0.5;
    let depth = 0.6;
    out.solids.push(Solid::support(
        "kitchen_counter",
        CLASS.counter,
        Vec3::new(x0, out.floor_y, z),
        Vec3::new(x1, top, z + depth),
    ));
    out.wall = Some(RoomWall { z: z + depth, negative: false, door: None });
    Ok(())
}

fn cabinet_beside(b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let s = rng.sign();
    let h = rng.range(0.8, 2.0);
    let (d, w) = (rng.range(0.4, 0.6), rng.range(0.5, 1.2));
    let cz = b.joints[0].z + rng.range(-0.2, 0.2);
    let (z0, z1) = (cz - w * 0.5, cz + w * 0.5);
    let pts =
        b.pts_where(|v| v.y < out.floor_y + h + 0.03 && v.z > z0 && v.z < z1).map(|v| v.x * s);
    let side = max_of(pts).ok_or("no body beside the cabinet")? * s;
    let x = side + s * (rng.range(0.0, 0.08) + jit(rng) * 0.5);
    out.solids.push(Solid::support(
        if rng.chance(0.5) { "cabinet" } else { "wardrobe" },
        CLASS.cabinet,
        Vec3::new(x, out.floor_y, z0),
        Vec3::new(x + s * d, out.floor_y + h, z1),
    ));
    Ok(())
}

/// The reaching hand: the one that reaches furthest forwards.
fn reaching_hand(b: &BodyView) -> (bool, Vec<Vec3>) {
    let side = |left: bool| -> Vec<Vec3> {
        (0..b.v.len())
            .filter(|&i| b.regions.region[i] == Region::Hand && b.regions.left[i] == left)
            .map(|i| b.v[i])
            .collect()
    };
    let (l, r) = (side(true), side(false));
    let reach = |h: &[Vec3]| max_of(h.iter().map(|v| v.z)).unwrap_or(f32::MIN);
    if reach(&l) > reach(&r) { (true, l) } else { (false, r) }
}

fn under_hand(kind: Kind, b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let (left, hand) = reaching_hand(b);
    let hand_low = min_of(hand.iter().map(|v| v.y)).ok_or("no hand")?;
    let hand_front = max_of(hand.iter().map(|v| v.z)).ok_or("no hand")?;
    let hand_x = hand.iter().map(|v| v.x).sum::<f32>() / hand.len() as f32;
    let top = hand_low - jit(rng);
    let height = top - out.floor_y;
    let counter = kind == Kind::CounterUnderHand;
    let range = if counter { 0.8..1.15 } else { 0.55..1.15 };
    if !range.contains(&height) {
        return Err("hand at no table height");
    }
    let w = rng.range(0.8, 1.6);
    let cx = hand_x + rng.range(-0.25, 0.25);
    let (x0, x1) = (cx - w * 0.5, cx + w * 0.5);
    // the rest of the body (the reaching arm aside) stays in front of the near edge
    let arm = |i: usize| {
        b.regions.left[i] == left
            && matches!(b.regions.region[i], Region::Hand | Region::Forearm | Region::UpperArm)
    };
    let body_front = max_of(
        (0..b.v.len())
            .filter(|&i| !arm(i))
            .map(|i| b.v[i])
            .filter(|v| v.y < top + 0.03 && v.x > x0 && v.x < x1)
            .map(|v| v.z),
    )
    .unwrap_or(b.joints[0].z);
    let near = (body_front + rng.range(0.02, 0.12)).max(hand_front - 0.25);
    if near > hand_front - 0.05 {
        return Err("hand beyond the table edge");
    }
    let depth = rng.range(0.6, 1.0);
    if counter {
        out.solids.push(Solid::support(
            "kitchen_counter",
            CLASS.counter,
            Vec3::new(x0, out.floor_y, near),
            Vec3::new(x1, top, near + depth),
        ));
        out.wall = Some(RoomWall { z: near + depth, negative: false, door: None });
        out.expect.push(expect(&[Region::Hand], &[CLASS.counter], 1, "hand off the counter"));
    } else {
        let t = rng.range(0.025, 0.05);
        let lo = Vec3::new(x0, top - t, near);
        let hi = Vec3::new(x1, top, near + depth);
        out.solids.push(Solid::support("table_top", CLASS.table, lo, hi));
        legs_under(out, b, ("table_leg", CLASS.table), lo, hi, rng.range(0.04, 0.07), 0.03);
        out.expect.push(expect(&[Region::Hand], &[CLASS.table], 1, "hand off the table"));
    }
    Ok(())
}

fn wall_at_hand(b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let (_, hand) = reaching_hand(b);
    let front = max_of(hand.iter().map(|v| v.z)).ok_or("no hand")?;
    if b.hi.z > front + 0.01 {
        return Err("the hand is not the front-most point");
    }
    out.wall = Some(RoomWall { z: front + jit(rng), negative: false, door: None });
    out.expect.push(expect(&[Region::Hand], &[CLASS.wall], 1, "hand off the wall"));
    Ok(())
}

fn lean(kind: Kind, b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let z = b.lo.z - jit(rng);
    let class = match kind {
        Kind::LeanWall => {
            out.wall = Some(RoomWall { z, negative: true, door: None });
            CLASS.wall
        }
        Kind::LeanDoor => {
            let w = rng.range(0.8, 0.95);
            let cx = b.joints[0].x + rng.range(-0.12, 0.12);
            let top = out.floor_y + rng.range(2.0, 2.1);
            out.wall = Some(RoomWall {
                z: z - 0.005,
                negative: true,
                door: Some((cx - w * 0.5, cx + w * 0.5, top, 0.005)),
            });
            CLASS.door
        }
        _ => {
            let w = rng.range(0.8, 1.6);
            let cx = b.joints[0].x + rng.range(-0.2, 0.2);
            let depth = rng.range(0.5, 0.62);
            out.solids.push(Solid::support(
                "wardrobe",
                CLASS.cabinet,
                Vec3::new(cx - w * 0.5, out.floor_y, z - depth),
                Vec3::new(cx + w * 0.5, out.floor_y + rng.range(1.7, 2.2), z),
            ));
            out.wall = Some(RoomWall { z: z - depth, negative: true, door: None });
            CLASS.cabinet
        }
    };
    out.expect.push(expect(&Region::BACK, &[class], 2, "back off the wall"));
    Ok(())
}

fn lie_bed(b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let top = out.floor_y;
    let size = b.hi - b.lo;
    let w = rng.range(0.9, 1.8).max(size.x + 0.1);
    let len = rng.range(1.95, 2.15).max(size.z + 0.1);
    let cx = (b.lo.x + b.hi.x) * 0.5 + rng.range(-0.5, 0.5) * (w - size.x - 0.1);
    let head_gap = rng.range(0.03, (len - size.z).clamp(0.04, 0.35));
    let z0 = b.lo.z - head_gap;
    let t = rng.range(0.15, 0.25);
    let fy = top - rng.range(0.45, 0.65);
    out.floor_y = fy;
    let (x0, x1) = (cx - w * 0.5, cx + w * 0.5);
    out.solids.push(Solid::support(
        "bed_mattress",
        CLASS.bed,
        Vec3::new(x0, top - t, z0),
        Vec3::new(x1, top, z0 + len),
    ));
    out.solids.push(Solid::support(
        "bed_frame",
        CLASS.bed,
        Vec3::new(x0 + 0.02, fy + 0.1, z0 + 0.02),
        Vec3::new(x1 - 0.02, top - t, z0 + len - 0.02),
    ));
    out.solids.push(Solid::support(
        "bed_headboard",
        CLASS.bed,
        Vec3::new(x0, fy, z0 - 0.06),
        Vec3::new(x1, top + rng.range(0.4, 0.7), z0),
    ));
    out.rest_class = CLASS.bed;
    Ok(())
}

fn lie_sofa(b: &BodyView, rng: &mut Rng, out: &mut Built) -> Result<(), Reject> {
    let top = out.floor_y;
    let fy = top - rng.range(0.38, 0.45);
    out.floor_y = fy;
    let size = b.hi - b.lo;
    // the backrest is behind the body: opposite the chest when lying on a side
    let centroid = |r: Region| {
        let p: Vec<Vec3> = b.pts(&[r]).collect();
        p.iter().sum::<Vec3>() / p.len().max(1) as f32
    };
    let facing = centroid(Region::TorsoFront).x - centroid(Region::TorsoBack).x;
    let s = if facing.abs() > 0.05 { -facing.signum() } else { rng.sign() };
    let back_top = top + rng.range(0.3, 0.45);
    let body_edge =
        max_of(b.pts_where(|v| v.y < back_top + 0.03).map(|v| v.x * s)).ok_or("empty")?;
    let inner = (body_edge + rng.range(0.0, 0.08) + jit(rng) * 0.5) * s;
    let depth = rng.range(0.55, 0.75).max(size.x + 0.06);
    let (g0, g1) = (rng.range(0.0, 0.2), rng.range(0.0, 0.2));
    let (z0, z1) = (b.lo.z - g0, b.hi.z + g1);
    let outer = inner - s * depth;
    out.solids.push(Solid::support(
        "sofa_seat",
        CLASS.sofa,
        Vec3::new(inner, fy + 0.08, z0),
        Vec3::new(outer, top, z1),
    ));
    let back_t = rng.range(0.15, 0.25);
    out.solids.push(Solid::support(
        "sofa_back",
        CLASS.sofa,
        Vec3::new(inner, fy + 0.08, z0),
        Vec3::new(inner + s * back_t, back_top, z1),
    ));
    let arm_top = top + rng.range(0.12, 0.22);
    let arm_t = rng.range(0.15, 0.2);
    for (a, b2) in [(z0 - arm_t, z0), (z1, z1 + arm_t)] {
        out.solids.push(Solid::support(
            "sofa_arm",
            CLASS.sofa,
            Vec3::new(inner + s * back_t, fy + 0.08, a),
            Vec3::new(outer, arm_top, b2),
        ));
    }
    if b.penetrates(out.solids.last().ok_or("empty")?) {
        return Err("the armrest cuts the body");
    }
    out.rest_class = CLASS.sofa;
    Ok(())
}
