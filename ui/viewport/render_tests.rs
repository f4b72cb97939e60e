//! Renders of the viewport on the software adapter: drawing over the static layer gives the
//! picture of a whole render, and bodies drawn as one mesh look as drawn one by one.

use super::layer::MOVING_FRAMES;
use super::mesh::colored_mesh;
use super::resources::{Rendered, Resources};
use super::shaders::{self, GridUniform, ObjectUniform};
use super::{Draw, MeshData, ViewFrame};
use eframe::wgpu;
use glam::{Mat4, Vec3};
use std::sync::Arc;

/// The frame globals of a camera at `eye` looking at the origin (tests and the harness).
pub(super) fn looking_at(eye: glam::Vec3, aspect: f32) -> shaders::FrameUniform {
    use bytemuck::Zeroable;
    let mut frame = shaders::FrameUniform::zeroed();
    frame.clip_from_world = (glam::camera::rh::proj::directx::perspective(0.8, aspect, 0.05, 50.0)
        * glam::camera::rh::view::look_at_mat4(eye, glam::Vec3::ZERO, glam::Vec3::Y))
    .to_cols_array_2d();
    frame.eye = eye.extend(1.0).to_array();
    frame.light = glam::Vec3::new(0.4, 1.0, 0.3).normalize().extend(0.0).to_array();
    frame.highlight = [u32::MAX; 4];
    frame
}

fn cuboid(id: u64, lo: Vec3, hi: Vec3, color: [u8; 3]) -> Arc<MeshData> {
    let p: Vec<Vec3> = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            )
        })
        .collect();
    let quads =
        [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let faces: Vec<[u32; 3]> =
        quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
    Arc::new(colored_mesh(&p, &faces, &[color; 8], id, 1))
}

fn draw(mesh: &Arc<MeshData>, at: Vec3, opacity: f32) -> Draw {
    Draw {
        mesh: mesh.clone(),
        object: ObjectUniform {
            world_from_local: Mat4::from_translation(at).to_cols_array_2d(),
            rim: [0.0; 4],
            flags: [0.0, opacity, 0.0, 0.0],
        },
    }
}

/// `mesh` drawn as the scene, where it is (it goes into the base with the grid).
fn scene_draw(mesh: &Arc<MeshData>) -> Draw {
    let mut d = draw(mesh, Vec3::ZERO, 1.0);
    d.object.flags[0] = 1.0;
    d
}

fn read(r: &Resources, device: &wgpu::Device, queue: &wgpu::Queue) -> Vec<u8> {
    let t = r.target.as_ref().expect("a target");
    let [w, h] = t.size;
    let row = (w * 4).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: None,
        size: (row * h) as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&Default::default());
    encoder.copy_texture_to_buffer(
        t.color.texture().as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(row),
                rows_per_image: None,
            },
        },
        wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
    );
    queue.submit([encoder.finish()]);
    buffer.slice(..).map_async(wgpu::MapMode::Read, |r| r.expect("mapped"));
    device.poll(wgpu::PollType::Wait { submission_index: None, timeout: None }).unwrap();
    let data = buffer.slice(..).get_mapped_range().expect("mapped");
    (0..h as usize)
        .flat_map(|y| data[y * row as usize..y * row as usize + w as usize * 4].to_vec())
        .collect()
}

/// One render of `view` (after `before`, each rendered in turn) into a fresh target.
/// (Still bodies go into the layer, however few their triangles.)
fn picture(
    rs: &eframe::egui_wgpu::RenderState,
    before: &[ViewFrame],
    view: &ViewFrame,
) -> (Vec<u8>, Rendered) {
    picture_merged(rs, before, view, true, 0)
}

/// [`picture`], with bodies drawn as one mesh or not, and still bodies of fewer than
/// `over_base` triangles drawn over the base.
fn picture_merged(
    rs: &eframe::egui_wgpu::RenderState,
    before: &[ViewFrame],
    view: &ViewFrame,
    merge: bool,
    over_base: usize,
) -> (Vec<u8>, Rendered) {
    let mut r = Resources::with_samples(&rs.device, rs.target_format, 1);
    r.merge_bodies = merge;
    r.motion.over_base_triangles = over_base;
    r.ensure_target(&rs.device, [160, 120]);
    let mut last = Rendered::Skipped;
    for v in before.iter().chain([view]) {
        let mut encoder = rs.device.create_command_encoder(&Default::default());
        last = r.render(&rs.device, &rs.queue, &mut encoder, v);
        rs.queue.submit([encoder.finish()]);
    }
    (read(&r, &rs.device, &rs.queue), last)
}

#[test]
fn drawing_over_the_static_layer_gives_the_picture_of_a_whole_render() {
    let rs = egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        eframe::egui_wgpu::RendererOptions::PREDICTABLE,
    );
    let room = cuboid(1, Vec3::new(-2.0, -0.1, -2.0), Vec3::new(2.0, 0.0, 2.0), [200, 180, 150]);
    let still = cuboid(2, Vec3::splat(-0.3), Vec3::splat(0.3), [90, 120, 200]);
    let mover = cuboid(3, Vec3::splat(-0.25), Vec3::splat(0.25), [220, 90, 90]);
    let frame = looking_at(Vec3::new(0.0, 2.0, 4.0), 4.0 / 3.0);
    let view = |x: f32, opacity: f32| ViewFrame {
        frame,
        // the mover passes behind and through the still box: depth from the layer matters
        draws: vec![
            scene_draw(&room),
            draw(&still, Vec3::new(0.0, 0.3, 0.0), 1.0),
            draw(&mover, Vec3::new(x, 0.25, -0.2), opacity),
        ],
        grid: GridUniform { center: [0.0, 0.002, 0.0, 3.0] },
        show_grid: true,
        background: [0.17, 0.18, 0.2],
    };
    for opacity in [1.0, 0.75] {
        let steps: Vec<ViewFrame> = (0..=MOVING_FRAMES as usize + 3)
            .map(|i| view(-1.0 + 0.02 * i as f32, opacity))
            .collect();
        let (last, before) = steps.split_last().unwrap();
        let (layered, plan) = picture(&rs, before, last);
        assert_eq!(
            plan,
            Rendered::OverLayer { moving: vec![2], layer_redrawn: false, base_redrawn: false }
        );
        let (whole, plan) = picture(&rs, &[], last);
        assert_eq!(plan, Rendered::Whole);
        let differ = layered
            .chunks(4)
            .zip(whole.chunks(4))
            .filter(|(a, b)| a.iter().zip(b.iter()).any(|(x, y)| x.abs_diff(*y) > 1));
        let n = differ.count();
        // the mover is see-through at 0.75: the grid lines under it show through it over
        // the layer (the whole render draws the grid last, where depth hides it). The base
        // draws the grid before the still box: the 2 mm of the box under the grid's plane
        // are not lined (a few pixels).
        let allowed = if opacity < 1.0 { 150 } else { 8 };
        assert!(n <= allowed, "opacity {opacity}: {n} of {} pixels differ", whole.len() / 4);
        assert!(whole.chunks(4).any(|p| p[0] > 180 && p[1] < 120), "the mover is in view");
    }
}

#[test]
fn bodies_drawn_as_one_mesh_look_as_drawn_one_by_one() {
    let rs = egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        eframe::egui_wgpu::RendererOptions::PREDICTABLE,
    );
    let floor = cuboid(1, Vec3::new(-2.0, -0.1, -2.0), Vec3::new(2.0, 0.0, 2.0), [200, 180, 150]);
    let boxes: Vec<Arc<MeshData>> = (0..5)
        .map(|i| {
            let c = [60 + 35 * i as u8, 120, 220 - 30 * i as u8];
            cuboid(10 + i, Vec3::splat(-0.2), Vec3::new(0.2, 0.5, 0.2), c)
        })
        .collect();
    let frame = looking_at(Vec3::new(0.5, 2.0, 4.0), 4.0 / 3.0);
    // five bodies, turned and placed apart, overlapping on screen; body 4 is selected
    // (a rim: drawn on its own); `shift` moves bodies 0 and 1
    let view = |shift: f32| {
        let mut draws = vec![scene_draw(&floor)];
        for (i, b) in boxes.iter().enumerate() {
            let at = Vec3::new(
                -1.2 + 0.55 * i as f32 + if i < 2 { shift } else { 0.0 },
                0.0,
                -0.3 * i as f32,
            );
            let mut d = draw(b, Vec3::ZERO, 1.0);
            d.object.world_from_local = (Mat4::from_translation(at)
                * Mat4::from_rotation_y(0.4 * i as f32))
            .to_cols_array_2d();
            if i == 4 {
                d.object.rim = [1.0, 0.6, 0.2, 1.0];
            }
            draws.push(d);
        }
        ViewFrame {
            frame,
            draws,
            grid: GridUniform { center: [0.0, 0.002, 0.0, 3.0] },
            show_grid: true,
            background: [0.17, 0.18, 0.2],
        }
    };
    let differing = |a: &[u8], b: &[u8]| {
        a.chunks(4)
            .zip(b.chunks(4))
            .filter(|(p, q)| p.iter().zip(q.iter()).any(|(x, y)| x.abs_diff(*y) > 2))
            .count()
    };
    // a whole render
    let (merged, plan) = picture_merged(&rs, &[], &view(0.0), true, 0);
    assert_eq!(plan, Rendered::Whole);
    let (separate, _) = picture_merged(&rs, &[], &view(0.0), false, 0);
    // the vertices are moved on the CPU instead of in the shader: the same up to rounding
    // at the edges of triangles
    let n = differing(&merged, &separate);
    assert!(n <= 40, "{n} of {} pixels differ", merged.len() / 4);
    // bodies moving over the layer (two merged over three still, one of them selected)
    let steps: Vec<ViewFrame> = (0..6).map(|k| view(0.01 * k as f32)).collect();
    let (last, before) = steps.split_last().unwrap();
    let (whole, _) = picture_merged(&rs, &[], last, false, 0);
    let (layered, plan) = picture_merged(&rs, before, last, true, 0);
    assert!(
        matches!(plan, Rendered::OverLayer { ref moving, .. } if *moving == vec![1, 2]),
        "{plan:?}"
    );
    let n = differing(&layered, &whole);
    assert!(n <= 40, "{n} of {} pixels differ", whole.len() / 4);
    // the still bodies drawn over the base with the moving ones (the selected one on its
    // own, the rest as one mesh)
    let (over_base, plan) = picture_merged(&rs, before, last, true, 1000);
    assert!(
        matches!(plan, Rendered::OverLayer { ref moving, .. } if *moving == vec![1, 2, 3, 4, 5]),
        "{plan:?}"
    );
    let n = differing(&over_base, &whole);
    assert!(n <= 40, "{n} of {} pixels differ", whole.len() / 4);
    assert!(
        merged.chunks(4).filter(|p| p[2] > 150 && p[0] < 120).count() > 500,
        "the bodies are in view"
    );
}

/// A floor quad two metres wide textured with a red and blue checker of 2 x 2 squares of 4 x 4
/// texels, repeated twice across it; `wrap` is the texture's along both axes.
fn checker_floor(wrap: posa::texture::Wrap) -> posa::scene::Scene {
    use posa::scene::{LabelSource, Part, Scene};
    let (red, blue) = ([255, 0, 0, 255], [0, 0, 255, 255]);
    let pixels: Vec<u8> =
        (0..64).flat_map(|i| if (i % 8 < 4) == (i / 8 < 4) { red } else { blue }).collect();
    let mut checker = posa::texture::Texture::from_rgba("checker", 8, 8, pixels).unwrap();
    checker.wrap = [wrap; 2];
    Scene {
        path: "checker.glb".into(),
        vertices: vec![
            Vec3::new(-1.0, 0.0, -1.0),
            Vec3::new(1.0, 0.0, -1.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(-1.0, 0.0, 1.0),
        ],
        uvs: vec![
            glam::Vec2::new(0.0, 0.0),
            glam::Vec2::new(2.0, 0.0),
            glam::Vec2::new(2.0, 2.0),
            glam::Vec2::new(0.0, 2.0),
        ],
        part_textures: vec![Some(Arc::new(checker))],
        triangles: vec![[0, 2, 1], [0, 3, 2]],
        triangle_part: vec![0, 0],
        parts: vec![Part {
            name: "floor".into(),
            names: vec!["floor".into()],
            label: 0,
            label_source: LabelSource::Override,
            base_color: [1.0; 4],
            groups: Vec::new(),
        }],
        ..Default::default()
    }
}

#[test]
fn a_textured_floor_renders_its_texture_and_by_class_it_does_not() {
    use super::mesh::{SceneColors, scene_mesh};
    let rs = egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        eframe::egui_wgpu::RendererOptions::PREDICTABLE,
    );
    let frame = looking_at(Vec3::new(0.0, 2.5, 1.5), 4.0 / 3.0);
    let view = |mesh: &Arc<MeshData>| ViewFrame {
        frame,
        draws: vec![scene_draw(mesh)],
        grid: GridUniform { center: [0.0, 0.002, 0.0, 3.0] },
        show_grid: false,
        background: [0.17, 0.18, 0.2],
    };
    let count = |picture: &[u8]| {
        let red = picture.chunks(4).filter(|p| p[0] > 150 && p[2] < 60).count();
        let blue = picture.chunks(4).filter(|p| p[2] > 150 && p[0] < 60).count();
        (red, blue)
    };
    for wrap in [posa::texture::Wrap::Repeat, posa::texture::Wrap::MirroredRepeat] {
        let scene = checker_floor(wrap);
        let textured = Arc::new(scene_mesh(&scene, 1, 1, SceneColors::Materials));
        assert!(textured.textures.is_some());
        let (shown, _) = picture(&rs, &[], &view(&textured));
        let (red, blue) = count(&shown);
        // the quad covers thousands of pixels, half of each colour
        assert!(red > 1500 && blue > 1500, "{wrap:?}: {red} red, {blue} blue pixels");
        assert!(red.abs_diff(blue) * 3 < red + blue, "{wrap:?}: {red} red, {blue} blue");
    }
    // clamped, the coordinates beyond 1 read the edge texels: the far half of the quad (v > 1)
    // is the bottom row of the texture, blue then red
    let clamped = Arc::new(scene_mesh(
        &checker_floor(posa::texture::Wrap::ClampToEdge),
        1,
        1,
        SceneColors::Materials,
    ));
    let (shown, _) = picture(&rs, &[], &view(&clamped));
    let (red, blue) = count(&shown);
    assert!(red > 1000 && blue > 1000, "clamped: {red} red, {blue} blue pixels");
    // coloured by class: the class colour, no texture
    let scene = checker_floor(posa::texture::Wrap::Repeat);
    let by_class = Arc::new(scene_mesh(&scene, 1, 2, SceneColors::Classes));
    assert!(by_class.textures.is_none());
    let (shown, _) = picture(&rs, &[], &view(&by_class));
    let (red, blue) = count(&shown);
    assert!(red.min(blue) < 50, "by class: {red} red, {blue} blue pixels");
}
