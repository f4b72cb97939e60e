//! Poses a rigged, clothed character (glTF with a skin) with its own skeleton and bakes it into
//! a static mesh: the stand-ins for clothed scans in `assets/scans/` (see its README).
//!
//! ```sh
//! cargo run --release --example bake_character -- IN.glb sit OUT.glb
//! ```
//!
//! Poses: `stand` (arms lowered from the T-pose), `sit` (thighs forward, shins down, forearms
//! on the lap), `lie` (on the back, arms at the sides). Each is a world-frame rotation per bone
//! role (hips, thighs, knees, upper arms, forearms) composed down the chain from the rest pose,
//! so it does not depend on the rig's bone axes; the bones are found by name (Quaternius-style
//! `UpperLeg.L`, Unreal/Mesh2Motion-style `thigh_l`, Mixamo-style `LeftUpLeg`).

use anyhow::{Context, bail};
use glam::{Mat4, Quat, Vec3};
use std::collections::HashMap;
use std::path::Path;

/// The bone names each role goes by, by rig style.
const ROLES: [(&str, &[&str]); 9] = [
    ("root", &["Root", "root", "Hips", "pelvis", "mixamorig:Hips"]),
    ("thigh_l", &["UpperLeg.L", "thigh_l", "mixamorig:LeftUpLeg"]),
    ("thigh_r", &["UpperLeg.R", "thigh_r", "mixamorig:RightUpLeg"]),
    ("knee_l", &["LowerLeg.L", "calf_l", "mixamorig:LeftLeg"]),
    ("knee_r", &["LowerLeg.R", "calf_r", "mixamorig:RightLeg"]),
    ("arm_l", &["UpperArm.L", "upperarm_l", "mixamorig:LeftArm"]),
    ("arm_r", &["UpperArm.R", "upperarm_r", "mixamorig:RightArm"]),
    ("elbow_l", &["LowerArm.L", "lowerarm_l", "mixamorig:LeftForeArm"]),
    ("elbow_r", &["LowerArm.R", "lowerarm_r", "mixamorig:RightForeArm"]),
];

/// World-frame rotations per role for a pose, for a character facing +Z with its left at +X.
fn pose(name: &str) -> anyhow::Result<Vec<(&'static str, Quat)>> {
    let d = f32::to_radians;
    // the arms down from a T-pose, a little away from the body
    let arms =
        [("arm_l", Quat::from_rotation_z(d(-72.0))), ("arm_r", Quat::from_rotation_z(d(72.0)))];
    Ok(match name {
        "stand" => arms.to_vec(),
        "sit" => {
            let mut v = arms.to_vec();
            v.extend([
                ("thigh_l", Quat::from_rotation_x(d(-88.0))),
                ("thigh_r", Quat::from_rotation_x(d(-88.0))),
                ("knee_l", Quat::from_rotation_x(d(85.0))),
                ("knee_r", Quat::from_rotation_x(d(85.0))),
                ("elbow_l", Quat::from_rotation_x(d(-60.0))),
                ("elbow_r", Quat::from_rotation_x(d(-60.0))),
            ]);
            v
        }
        "lie" => {
            let mut v = arms.to_vec();
            v.push(("root", Quat::from_rotation_x(d(-90.0))));
            v
        }
        other => bail!("unknown pose `{other}`: stand, sit or lie"),
    })
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (input, pose_name, output, preview) = match args.as_slice() {
        [i, p, o] => (i, p, o, None),
        [i, p, o, v] => (i, p, o, Some(v)),
        _ => bail!("usage: bake_character IN.glb stand|sit|lie OUT.glb [PREVIEW.png]"),
    };
    let (doc, buffers, _) = gltf::import(input).with_context(|| format!("reading {input}"))?;
    let scene = doc.default_scene().or_else(|| doc.scenes().next()).context("no scene")?;
    // every node's parent and rest local transform
    let mut parent: HashMap<usize, usize> = HashMap::new();
    for n in doc.nodes() {
        for c in n.children() {
            parent.insert(c.index(), n.index());
        }
    }
    let local: Vec<Mat4> =
        doc.nodes().map(|n| Mat4::from_cols_array_2d(&n.transform().matrix())).collect();
    let rest_global = |mut i: usize| {
        let mut m = local[i];
        while let Some(&p) = parent.get(&i) {
            m = local[p] * m;
            i = p;
        }
        m
    };
    let by_name: HashMap<String, usize> =
        doc.nodes().filter_map(|n| n.name().map(|s| (s.to_string(), n.index()))).collect();
    let role_node = |role: &str| {
        ROLES
            .iter()
            .find(|(r, _)| *r == role)
            .and_then(|(_, names)| names.iter().find_map(|n| by_name.get(*n).copied()))
    };
    // which way the character faces: its toes are in front of its knees' line (+Z or -Z)
    let knee = role_node("knee_l").context("no left knee bone (LowerLeg.L, calf_l, LeftLeg)")?;
    let thigh = role_node("thigh_l").context("no left thigh bone")?;
    let knee_z = rest_global(knee).w_axis.z;
    let mut rotations: HashMap<usize, Quat> = HashMap::new();
    for (role, q) in pose(pose_name)? {
        let Some(node) = role_node(role) else { bail!("no bone for `{role}` in {input}") };
        rotations.insert(node, q);
    }
    let faces_plus_z = {
        // the toes (the ankle's child) ahead of the ankle, else the knee ahead of the hip
        let ankle = doc.nodes().find(|n| parent.get(&n.index()) == Some(&knee)).map(|n| n.index());
        let toe = ankle.and_then(|a| doc.nodes().find(|n| parent.get(&n.index()) == Some(&a)));
        match (ankle, toe) {
            (Some(a), Some(t)) => rest_global(t.index()).w_axis.z >= rest_global(a).w_axis.z,
            _ => knee_z >= rest_global(thigh).w_axis.z,
        }
    };
    // a character facing -Z is turned half round about +Y: its rotations mirror in X and Z
    let facing =
        if faces_plus_z { Quat::IDENTITY } else { Quat::from_rotation_y(std::f32::consts::PI) };
    // posed global transforms: Q(j) composes down the chain, conjugated into each rest frame
    let mut posed: HashMap<usize, Mat4> = HashMap::new();
    fn posed_of(
        i: usize,
        parent: &HashMap<usize, usize>,
        local: &[Mat4],
        rotations: &HashMap<usize, Quat>,
        facing: Quat,
        rest_global: &dyn Fn(usize) -> Mat4,
        memo: &mut HashMap<usize, Mat4>,
    ) -> Mat4 {
        if let Some(m) = memo.get(&i) {
            return *m;
        }
        let up = parent
            .get(&i)
            .map(|&p| posed_of(p, parent, local, rotations, facing, rest_global, memo))
            .unwrap_or(Mat4::IDENTITY);
        let mut l = local[i];
        if let Some(q) = rotations.get(&i) {
            let q = facing * *q * facing.inverse();
            let (_, g, _) = rest_global(i).to_scale_rotation_translation();
            l *= Mat4::from_quat(g.inverse() * q * g);
        }
        let m = up * l;
        memo.insert(i, m);
        m
    }
    let mut parts = Vec::new();
    let mut stack: Vec<gltf::Node> = scene.nodes().collect();
    while let Some(node) = stack.pop() {
        stack.extend(node.children());
        let (Some(mesh), Some(skin)) = (node.mesh(), node.skin()) else { continue };
        let joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
        let reader = skin.reader(|b| Some(&buffers[b.index()]));
        let ibms: Vec<Mat4> = match reader.read_inverse_bind_matrices() {
            Some(it) => it.map(|m| Mat4::from_cols_array_2d(&m)).collect(),
            None => vec![Mat4::IDENTITY; joints.len()],
        };
        let skinning: Vec<Mat4> = joints
            .iter()
            .zip(&ibms)
            .map(|(&j, ibm)| {
                posed_of(j, &parent, &local, &rotations, facing, &rest_global, &mut posed) * *ibm
            })
            .collect();
        for prim in mesh.primitives() {
            let r = prim.reader(|b| Some(&buffers[b.index()]));
            let pos: Vec<Vec3> = r
                .read_positions()
                .context("a primitive without positions")?
                .map(Vec3::from)
                .collect();
            let js: Vec<[u16; 4]> = r.read_joints(0).context("no JOINTS_0")?.into_u16().collect();
            let ws: Vec<[f32; 4]> = r.read_weights(0).context("no WEIGHTS_0")?.into_f32().collect();
            let positions: Vec<Vec3> = pos
                .iter()
                .zip(&js)
                .zip(&ws)
                .map(|((p, j), w)| {
                    let mut m = Mat4::ZERO;
                    for k in 0..4 {
                        m += skinning[j[k] as usize] * w[k];
                    }
                    m.transform_point3(*p)
                })
                .collect();
            let idx: Vec<u32> = match r.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..positions.len() as u32).collect(),
            };
            let triangles: Vec<[u32; 3]> =
                idx.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
            let base_color = prim.material().pbr_metallic_roughness().base_color_factor();
            parts.push(posa::meshes::MeshExport {
                name: format!("{}_{}", node.name().unwrap_or("part"), parts.len()),
                positions,
                triangles,
                colors: None,
                base_color,
                extras: None,
            });
        }
    }
    if parts.is_empty() {
        bail!("{input}: no skinned mesh");
    }
    // on the ground, centred: the lowest point at y = 0
    let lo = parts.iter().flat_map(|p| &p.positions).fold(Vec3::MAX, |a, b| a.min(*b));
    let hi = parts.iter().flat_map(|p| &p.positions).fold(Vec3::MIN, |a, b| a.max(*b));
    let shift = Vec3::new(-(lo.x + hi.x) * 0.5, -lo.y, -(lo.z + hi.z) * 0.5);
    for p in &mut parts {
        p.positions.iter_mut().for_each(|v| *v += shift);
    }
    posa::export::write_populated(
        Path::new(output),
        &posa::export::Populated {
            scene: None,
            bodies: &parts,
            body_textures: &[],
            body_skins: &[],
        },
    )?;
    let n: usize = parts.iter().map(|p| p.positions.len()).sum();
    if let Some(png) = preview {
        let (mut v, mut f) = (Vec::new(), Vec::new());
        for p in &parts {
            let base = v.len() as u32;
            v.extend_from_slice(&p.positions);
            f.extend(p.triangles.iter().map(|t| t.map(|i| i + base)));
        }
        use posa::render::{ViewDir, render_views};
        render_views(&v, &f, None, &[ViewDir::Front, ViewDir::Left, ViewDir::Top], 300)
            .save(png)
            .with_context(|| format!("writing {png}"))?;
    }
    println!(
        "{output}: {pose_name}, {} parts, {n} vertices, {:.2} x {:.2} x {:.2} m (facing {})",
        parts.len(),
        hi.x - lo.x,
        hi.y - lo.y,
        hi.z - lo.z,
        if faces_plus_z { "+Z" } else { "-Z" }
    );
    Ok(())
}
