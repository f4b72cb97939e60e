//! A measurement harness, not a test (it asserts nothing about time): what one render of the
//! demo room and of bodies at each level of detail costs on this machine's adapter. Run by
//! hand: `cargo test --release --bin posa render_costs -- --ignored --nocapture`.

use super::lod::{BodyLod, Detail};
use super::mesh::{SceneColors, colored_mesh, scene_mesh};
use super::render_tests::looking_at;
use super::resources::Resources;
use super::shaders::{GridUniform, ObjectUniform};
use super::{Draw, MeshData, ViewFrame};
use eframe::wgpu;
use glam::{Mat4, Vec3};
use posa::body::Body;
use std::sync::Arc;

/// Renders `views` in turn into one target, plain bodies merged into one mesh or not; the
/// times (ms) of those after the first `warm`, sorted, each waited for on the device.
fn times(
    rs: &eframe::egui_wgpu::RenderState,
    views: &[ViewFrame],
    warm: usize,
    merge: bool,
) -> Vec<f64> {
    let mut r = Resources::with_samples(&rs.device, rs.target_format, 1);
    r.merge_bodies = merge;
    r.ensure_target(&rs.device, [750, 670]);
    let mut out = Vec::new();
    for (k, v) in views.iter().enumerate() {
        let t = std::time::Instant::now();
        let mut encoder = rs.device.create_command_encoder(&Default::default());
        r.render(&rs.device, &rs.queue, &mut encoder, v);
        rs.queue.submit([encoder.finish()]);
        rs.device.poll(wgpu::PollType::Wait { submission_index: None, timeout: None }).unwrap();
        if k >= warm {
            out.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    out.sort_by(f64::total_cmp);
    out
}

#[test]
#[ignore = "a measurement, run by hand"]
fn render_costs() {
    let rs = egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        eframe::egui_wgpu::RendererOptions::default(),
    );
    let path = std::path::Path::new("assets/scenes/demo_room.glb");
    let scene = posa::scene::Scene::import(path, &Default::default()).unwrap();
    let room = Arc::new(scene_mesh(&scene, 1, 1, SceneColors::Materials));
    let body = posa::body::DefaultBody::bundled().unwrap();
    let library = posa::pose::PoseLibrary::bundled().unwrap();
    let posed = body.pose(&library.get("stand_arms_down").unwrap().to_params()).unwrap();
    let colors = vec![[200, 150, 150]; posed.vertices.len()];
    let lod = BodyLod::new(&posa::mesh::Hierarchy::bundled().unwrap());
    // one mesh per body (own id): bodies share no object uniform
    let bodies =
        |detail: Detail, first_id: u64| -> Vec<Arc<MeshData>> {
            (0..10)
                .map(|i| {
                    let id = first_id + i;
                    Arc::new(lod.mesh(detail, &posed.vertices, &colors, id, 1).unwrap_or_else(
                        || colored_mesh(&posed.vertices, body.faces(), &colors, id, 1),
                    ))
                })
                .collect()
        };
    let (full, coarse, far) =
        (bodies(Detail::Full, 100), bodies(Detail::Coarse, 200), bodies(Detail::Far, 300));
    // what a draw costs by itself: ten draws of one small triangle each
    let tiny: Vec<Arc<MeshData>> = (0..10)
        .map(|i| {
            let mut m = (*far[0]).clone();
            m.id = 500 + i;
            m.indices.truncate(3);
            Arc::new(m)
        })
        .collect();
    let tiny_same: Vec<Arc<MeshData>> = vec![tiny[0].clone(); 10];
    let frame = looking_at(Vec3::new(4.0, 4.0, 4.0), 750.0 / 670.0);
    let draw = |m: &Arc<MeshData>, x: f32| Draw {
        mesh: m.clone(),
        object: ObjectUniform {
            world_from_local: Mat4::from_translation(Vec3::new(x, 0.0, 0.0)).to_cols_array_2d(),
            rim: [0.0; 4],
            flags: [if m.id == 1 { 1.0 } else { 0.0 }, 1.0, 0.0, 0.0],
        },
    };
    // `with_room`, then the first `n` of `meshes`, the first `m` of them moved by `shift`
    // (a new picture)
    let view =
        |with_room: bool, meshes: &[Arc<MeshData>], n: usize, m: usize, shift: f32| ViewFrame {
            frame,
            draws: with_room
                .then(|| draw(&room, 0.0))
                .into_iter()
                .chain(
                    meshes.iter().take(n).enumerate().map(|(i, mesh)| {
                        draw(mesh, 0.1 * i as f32 + if i < m { shift } else { 0.0 })
                    }),
                )
                .collect(),
            grid: GridUniform { center: [0.0, 0.002, 0.0, 3.0] },
            show_grid: true,
            background: [0.1; 3],
        };
    // (name, the room?, meshes, bodies, bodies moving over the static layer: 0 for whole
    // renders)
    type Case<'a> = (&'a str, bool, &'a [Arc<MeshData>], usize, usize);
    let cases: [Case; 14] = [
        ("10 draws of one triangle of one mesh", false, &tiny_same, 10, 0),
        ("1 draw of one triangle", false, &tiny, 1, 0),
        ("10 draws of one triangle", false, &tiny, 10, 0),
        ("clear + grid only", false, &far, 0, 0),
        ("the room", true, &far, 0, 0),
        ("1 body, full", false, &full, 1, 0),
        ("10 bodies, full", false, &full, 10, 0),
        ("10 bodies, level 1", false, &coarse, 10, 0),
        ("10 bodies, level 2", false, &far, 10, 0),
        ("the room + 10 bodies at level 1", true, &coarse, 10, 0),
        ("the room + 10 bodies at level 2", true, &far, 10, 0),
        ("10 level-2 bodies moving over the room's static layer", true, &far, 10, 10),
        ("1 level-2 body moving over the layer of the room and 9 more", true, &far, 10, 1),
        ("3 level-2 bodies moving over the layer of the room and 7 more", true, &far, 10, 3),
    ];
    for (name, with_room, meshes, n, m) in cases {
        let layered = m > 0;
        // whole renders: the camera moves a little each time; the layered cases keep it
        // still and move the bodies, past the first renders that build the layer
        let views: Vec<ViewFrame> = (0..40)
            .map(|k| {
                let mut v = view(with_room, meshes, n, m, 1e-3 * k as f32);
                if !layered {
                    v.frame.eye[3] = 1.0 + 1e-3 * k as f32;
                }
                v
            })
            .collect();
        let (one_by_one, merged) = (times(&rs, &views, 8, false), times(&rs, &views, 8, true));
        let [a, b] = [&one_by_one, &merged].map(|t| (t[0], t[t.len() / 2]));
        eprintln!(
            "{name}: one by one min {:.1} ms, median {:.1} ms; merged min {:.1}, median {:.1}",
            a.0, a.1, b.0, b.1
        );
    }
    // a textured room (the bedroom: its furniture samples one texture) drawn textured, then
    // coloured by class (the same triangles on the pipeline that never samples)
    let path = std::path::Path::new("assets/rooms/bedroom.glb");
    let bedroom = posa::scene::Scene::import(path, &Default::default()).unwrap();
    for (name, colors) in [
        ("the bedroom, textured", SceneColors::Materials),
        ("the bedroom, by class", SceneColors::Classes),
    ] {
        let mesh = Arc::new(scene_mesh(&bedroom, 1, 1, colors));
        let views: Vec<ViewFrame> = (0..40)
            .map(|k| {
                let mut v = view(false, &far, 0, 0, 0.0);
                v.draws = vec![draw(&mesh, 0.0)];
                v.frame.eye[3] = 1.0 + 1e-3 * k as f32;
                v
            })
            .collect();
        let t = times(&rs, &views, 8, true);
        eprintln!("{name}: min {:.1} ms, median {:.1} ms", t[0], t[t.len() / 2]);
    }
}
