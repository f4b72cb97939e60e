//! A render of the viewport: what is drawn again (everything, or the moving draws over the
//! static layer, redrawing the layer and its base when they changed) and the passes that draw
//! it.

use super::layer::Plan;
use super::resources::{Rendered, Resources};
use super::target::Layer;
use super::{Draw, ViewFrame};
use eframe::wgpu;

/// Where a pass draws.
struct Attachments<'a> {
    /// The colour attachment.
    color: &'a wgpu::TextureView,
    /// Where a multisampled colour attachment resolves to.
    resolve: Option<&'a wgpu::TextureView>,
    /// The depth attachment.
    depth: &'a wgpu::TextureView,
    /// Clear to this background first (else load what is there).
    clear: Option<[f64; 3]>,
    /// Store the depth for a later pass.
    keep_depth: bool,
}

impl Resources {
    /// Uploads what changed and records the frame into the offscreen target; says what it drew.
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        view: &ViewFrame,
    ) -> Rendered {
        // egui repaints for many reasons (a tooltip, the status bar); the 3D view only when
        // what it shows changed, which on a software rasteriser is most of the frame's cost
        let signature = view.signature();
        if signature == self.shown && self.target.is_some() {
            self.motion.tick();
            return Rendered::Skipped.count();
        }
        self.shown = signature;
        for d in &view.draws {
            self.upload(device, queue, &d.mesh);
        }
        // meshes no longer drawn (deleted bodies, a replaced scene) leave the device
        self.meshes.retain(|id, _| view.draws.iter().any(|d| d.mesh.id == *id));
        queue.write_buffer(&self.frame_buffer, 0, bytemuck::bytes_of(&view.frame));
        queue.write_buffer(&self.grid_buffer, 0, bytemuck::bytes_of(&view.grid));
        for d in &view.draws {
            let m = &self.meshes[&d.mesh.id];
            queue.write_buffer(&m.object, 0, bytemuck::bytes_of(&d.object));
        }
        let plan = self.motion.plan(view);
        let Some(mut target) = self.target.take() else { return Rendered::Skipped.count() };
        let extent = wgpu::Extent3d {
            width: target.size[0],
            height: target.size[1],
            depth_or_array_layers: 1,
        };
        let copy =
            |encoder: &mut wgpu::CommandEncoder, from: &Layer, to: [&wgpu::TextureView; 2]| {
                for (from, to) in [(&from.color, to[0]), (&from.depth, to[1])] {
                    encoder.copy_texture_to_texture(
                        from.texture().as_image_copy(),
                        to.texture().as_image_copy(),
                        extent,
                    );
                }
            };
        let rendered = match (plan, target.layers.as_mut()) {
            (Plan::Layered { base, still, moving, base_key, key }, Some(layers)) => {
                let base_redrawn = layers.base.key != base_key;
                if base_redrawn {
                    let into = Attachments {
                        color: &layers.base.color,
                        resolve: None,
                        depth: &layers.base.depth,
                        clear: Some(view.background),
                        keep_depth: true,
                    };
                    self.record(encoder, into, view, &base, None, true);
                    layers.base.key = base_key;
                }
                // no still bodies: the base is the layer
                let layer_redrawn = !still.is_empty() && (base_redrawn || layers.layer.key != key);
                if layer_redrawn {
                    let still = self.merge(device, queue, 0, view, &still);
                    copy(encoder, &layers.base, [&layers.layer.color, &layers.layer.depth]);
                    let into = Attachments {
                        color: &layers.layer.color,
                        resolve: None,
                        depth: &layers.layer.depth,
                        clear: None,
                        keep_depth: true,
                    };
                    self.record(encoder, into, view, &still, Some(0), false);
                    layers.layer.key = key;
                }
                let from = if still.is_empty() { &layers.base } else { &layers.layer };
                copy(encoder, from, [&target.color, &target.depth]);
                let into = Attachments {
                    color: &target.color,
                    resolve: None,
                    depth: &target.depth,
                    clear: None,
                    keep_depth: false,
                };
                let separate = self.merge(device, queue, 1, view, &moving);
                self.record(encoder, into, view, &separate, Some(1), false);
                Rendered::OverLayer { moving, layer_redrawn, base_redrawn }
            }
            _ => {
                let (color, resolve) = match &target.msaa {
                    Some(msaa) => (msaa, Some(&target.color)),
                    None => (&target.color, None),
                };
                let into = Attachments {
                    color,
                    resolve,
                    depth: &target.depth,
                    clear: Some(view.background),
                    keep_depth: false,
                };
                let all: Vec<usize> = (0..view.draws.len()).collect();
                let separate = self.merge(device, queue, 0, view, &all);
                self.record(encoder, into, view, &separate, Some(0), true);
                Rendered::Whole
            }
        };
        self.target = Some(target);
        rendered.count()
    }

    /// Records one pass into `into` of the draws `which` and merged group `merged` (opaque
    /// first, then the see-through ones, a body being dragged), then the grid if `grid` and
    /// the view shows it.
    fn record(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        into: Attachments<'_>,
        view: &ViewFrame,
        which: &[usize],
        merged: Option<usize>,
        grid: bool,
    ) {
        let (color_load, depth_load) = match into.clear {
            Some([r, g, b]) => {
                (wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a: 1.0 }), wgpu::LoadOp::Clear(1.0))
            }
            None => (wgpu::LoadOp::Load, wgpu::LoadOp::Load),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("posa viewport"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: into.color,
                depth_slice: None,
                resolve_target: into.resolve,
                ops: wgpu::Operations { load: color_load, store: wgpu::StoreOp::Store },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: into.depth,
                depth_ops: Some(wgpu::Operations {
                    load: depth_load,
                    store: if into.keep_depth {
                        wgpu::StoreOp::Store
                    } else {
                        wgpu::StoreOp::Discard
                    },
                }),
                stencil_ops: None,
            }),
            ..Default::default()
        });
        pass.set_bind_group(0, &self.frame_group, &[]);
        let draw = |pass: &mut wgpu::RenderPass<'_>, d: &Draw| {
            let m = &self.meshes[&d.mesh.id];
            if m.index_count == 0 {
                return;
            }
            pass.set_bind_group(1, &m.bind_group, &[]);
            if let Some((_, textures)) = &m.textures {
                pass.set_bind_group(2, textures, &[]);
            }
            pass.set_vertex_buffer(0, m.vertices.slice(..));
            pass.set_index_buffer(m.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..m.index_count, 0, 0..1);
        };
        let draws = || which.iter().map(|&i| &view.draws[i]);
        let scene = |d: &&Draw| d.is_scene();
        let textured = |d: &&Draw| self.meshes[&d.mesh.id].textures.is_some();
        let opaque = |d: &&Draw| d.is_opaque();
        // opaque first, the see-through ones last (the scene is always opaque); a scene
        // without textures on the pipeline that never samples
        let groups: [(&wgpu::RenderPipeline, Vec<&Draw>); 4] = [
            (&self.mesh_pipelines.scene, draws().filter(|d| scene(d) && !textured(d)).collect()),
            (
                &self.mesh_pipelines.scene_textured,
                draws().filter(|d| scene(d) && textured(d)).collect(),
            ),
            (&self.mesh_pipelines.body, draws().filter(|d| !scene(d) && opaque(d)).collect()),
            (
                &self.mesh_pipelines.see_through,
                draws().filter(|d| !scene(d) && !opaque(d)).collect(),
            ),
        ];
        let merged = merged.and_then(|k| self.merged[k].as_ref()).filter(|m| m.index_count > 0);
        for (k, (pipeline, group)) in groups.into_iter().enumerate() {
            let with_merged = k == 2 && merged.is_some();
            if group.is_empty() && !with_merged {
                continue;
            }
            pass.set_pipeline(pipeline);
            if let Some(m) = merged.filter(|_| with_merged) {
                pass.set_bind_group(1, &self.merged_group, &[]);
                pass.set_vertex_buffer(0, m.vertices.slice(..));
                pass.set_index_buffer(m.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..m.index_count, 0, 0..1);
            }
            for d in group {
                draw(&mut pass, d);
            }
        }
        if grid && view.show_grid {
            pass.set_pipeline(&self.grid_pipeline);
            pass.set_bind_group(1, &self.grid_group, &[]);
            pass.draw(0..6, 0..1);
        }
    }
}
