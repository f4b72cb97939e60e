#!/usr/bin/env python3
"""Writes the pose library (assets/poses/*.json) from readable specs in degrees.

Each joint gets a list of elementary rotations (axis, degrees) about the axes of the T-pose world
frame (+Y up, body facing +Z, its left at +X); the first listed is applied first. `both(...)`
writes the left joint and its mirror image on the right (mirroring across the YZ plane turns an
axis-angle (x, y, z) into (x, -y, -z)). Conventions on the T-pose: hip flexion is -X, knee flexion
+X, ankle plantar flexion +X, spine and neck flexion +X; the left arm is lowered by -Z and raised
forwards by -Y, the left elbow flexes about -Y. Pure Python, no dependencies:

    python3 tools/make_poses.py            # rewrites assets/poses/
"""
import json, math, os

def quat(axis, deg):
    a = math.radians(deg) / 2
    v = {'x': (1, 0, 0), 'y': (0, 1, 0), 'z': (0, 0, 1)}[axis]
    return (math.cos(a), v[0] * math.sin(a), v[1] * math.sin(a), v[2] * math.sin(a))

def qmul(p, q):
    w1, x1, y1, z1 = p; w2, x2, y2, z2 = q
    return (w1*w2 - x1*x2 - y1*y2 - z1*z2, w1*x2 + x1*w2 + y1*z2 - z1*y2,
            w1*y2 - x1*z2 + y1*w2 + z1*x2, w1*z2 + x1*y2 - y1*x2 + z1*w2)

def aa(steps):
    q = (1, 0, 0, 0)
    for axis, deg in steps:
        q = qmul(quat(axis, deg), q)  # later steps act after earlier ones
    w, x, y, z = q
    if w < 0: w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x*x + y*y + z*z)
    if s < 1e-12: return [0.0, 0.0, 0.0]
    ang = 2 * math.atan2(s, w)
    return [round(c / s * ang, 5) for c in (x, y, z)]

def mirror(r):
    return [r[0], -r[1], -r[2]]

def both(joint, steps):
    r = aa(steps)
    return {f'left_{joint}': r, f'right_{joint}': mirror(r)}

def left(joint, steps):
    return {f'left_{joint}': aa(steps)}

def right(joint, steps):
    # steps are written for the left side and mirrored
    return {f'right_{joint}': mirror(aa(steps))}

def one(joint, steps):
    return {joint: aa(steps)}

ARMS_DOWN = {**both('shoulder', [('z', -72)]), **both('elbow', [('y', -10)])}

POSES = [
    ('stand_arms_down', 'standing', 'Standing relaxed, arms hanging at the sides.', [], ARMS_DOWN),
    ('stand_a_pose', 'standing', 'Standing, arms 45 degrees down (the modelling A-pose).', [],
     both('shoulder', [('z', -45)])),
    ('stand_t_pose', 'standing', 'Standing, arms out horizontally (SMPL-X rest pose).', [], {}),
    ('stand_hands_on_hips', 'standing', 'Standing, hands on the hips, elbows out.', [],
     {**both('shoulder', [('x', 70), ('z', -45), ('y', 20)]), **both('elbow', [('y', -110)]),
      **both('wrist', [('z', 20)])}),
    ('stand_arms_crossed', 'standing', 'Standing, forearms folded in front of the chest.', [],
     {**both('shoulder', [('z', -65), ('y', -28)]), **both('elbow', [('y', -120)])}),
    ('stand_wave', 'standing', 'Standing, right hand raised waving, left arm down.', [],
     {**left('shoulder', [('z', -72)]), **left('elbow', [('y', -10)]),
      **right('shoulder', [('z', 20), ('y', -15)]), **right('elbow', [('z', 85)])}),
    ('walk_stance', 'walking', 'Mid-stride: left leg forward, arms swinging opposite.', [],
     {**one('left_hip', [('x', -25)]), **one('right_hip', [('x', 12)]),
      **one('left_knee', [('x', 8)]), **one('right_knee', [('x', 22)]),
      **one('right_ankle', [('x', 8)]), **one('left_ankle', [('x', -8)]),
      **left('shoulder', [('z', -75), ('x', 18)]), **right('shoulder', [('z', -75), ('x', -18)]),
      **both('elbow', [('y', -20)])}),
    ('reach_forward', 'reaching', 'Standing, leaning in, right arm reaching forwards at table height.', [],
     {**one('spine1', [('x', 12)]), **one('spine2', [('x', 8)]), **one('left_hip', [('x', -8)]),
      **one('right_hip', [('x', -8)]),
      **left('shoulder', [('z', -72)]), **right('shoulder', [('y', -85), ('x', 8)]),
      **right('elbow', [('y', -10)])}),
    ('lean_back', 'leaning', 'Standing, leaning back against a wall, arms hanging.', [('x', -9)],
     {**both('ankle', [('x', 9)]), **one('spine2', [('x', -4)]), **one('neck', [('x', 6)]), **ARMS_DOWN}),
    ('sit_upright', 'sitting', 'Sitting upright on a chair, thighs level, hands on the thighs.', [],
     {**both('hip', [('x', -90), ('y', 4)]), **both('knee', [('x', 90)]),
      **both('shoulder', [('z', -76), ('x', -12)]), **both('elbow', [('y', -55)])}),
    ('sit_relaxed', 'sitting', 'Sitting relaxed, slight slouch, knees apart, hands in the lap.', [('x', -8)],
     {**both('hip', [('x', -82), ('y', 12)]), **both('knee', [('x', 78)]), **both('ankle', [('x', 8)]),
      **one('spine1', [('x', 8)]), **one('spine2', [('x', 6)]), **one('neck', [('x', 8)]),
      **both('shoulder', [('z', -74), ('x', -14)]), **both('elbow', [('y', -70), ('z', 10)])}),
    ('sit_reclined', 'sitting', 'Reclined on a sofa, back against the backrest, legs forward.', [('x', -28)],
     {**both('hip', [('x', -64), ('y', 6)]), **both('knee', [('x', 70)]), **both('ankle', [('x', 10)]),
      **one('neck', [('x', 18)]),
      **both('shoulder', [('z', -78), ('x', -5)]), **both('elbow', [('y', -30)])}),
    ('sit_floor', 'sitting_floor', 'Sitting on the floor, legs forward with the knees a little bent, hands on the floor behind.', [('x', -10)],
     {**both('hip', [('x', -90), ('y', 8)]), **both('knee', [('x', 20)]), **both('ankle', [('x', 20)]),
      **one('spine2', [('x', 8)]), **one('neck', [('x', 8)]),
      **both('shoulder', [('z', -80), ('x', 45)]), **both('elbow', [('y', -5)])}),
    ('kneel', 'kneeling', 'Kneeling upright, shins on the floor, arms hanging.', [],
     {**both('knee', [('x', 90)]), **both('ankle', [('x', 55)]), **both('hip', [('z', 3)]), **ARMS_DOWN}),
    ('lie_back', 'lying', 'Lying on the back, arms along the body.', [('x', -90)],
     {**both('shoulder', [('z', -70)]), **both('ankle', [('x', 25)]), **both('hip', [('z', 4)])}),
    ('lie_side', 'lying', 'Lying on the left side, knees drawn up, left arm forward under the head.', [('x', -90), ('z', -90)],
     {**both('hip', [('x', -40)]), **both('knee', [('x', 55)]), **both('ankle', [('x', 20)]),
      **left('shoulder', [('y', -60), ('z', 40)]), **left('elbow', [('y', -70)]),
      **right('shoulder', [('z', -82), ('x', -8)]), **right('elbow', [('y', -20)])}),
    ('lie_front', 'lying', 'Lying face down, head turned to the right, arms along the body.', [('x', 90)],
     {**both('shoulder', [('z', -70)]), **both('ankle', [('x', 60)]), **one('neck', [('y', -40)]),
      **one('head', [('y', -30)])}),
]

def main():
    out = os.path.join(os.path.dirname(__file__), '..', 'assets', 'poses')
    os.makedirs(out, exist_ok=True)
    for name, family, desc, glob, joints in POSES:
        doc = {'name': name, 'family': family, 'description': desc,
               'global_orient': aa(glob), 'body_pose': dict(sorted(joints.items()))}
        with open(os.path.join(out, name + '.json'), 'w') as f:
            json.dump(doc, f, indent=1)
            f.write('\n')
    print(f'wrote {len(POSES)} poses to {os.path.normpath(out)}')

if __name__ == '__main__':
    main()
