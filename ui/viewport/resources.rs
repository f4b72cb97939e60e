//! Device objects of the viewport, made once and kept in egui-wgpu's callback resources: the
//! two pipelines, the frame's uniform buffer, the offscreen colour and depth targets, and the
//! meshes uploaded so far (keyed by mesh id, replaced when their generation changes).

use super::shaders::{self, FrameUniform, GridUniform, ObjectUniform, Vertex};
use super::{Draw, MeshData, ViewFrame};
use eframe::wgpu;
use std::collections::HashMap;

/// The colour format of the offscreen target: egui samples it as sRGB-encoded values.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// The depth format of the offscreen target.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// A mesh on the device.
struct GpuMesh {
    generation: u64,
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
    object: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// The offscreen targets at one size.
pub struct Target {
    /// Size in pixels.
    pub size: [u32; 2],
    /// The multisampled colour attachment (when `samples > 1`).
    msaa: Option<wgpu::TextureView>,
    /// The resolved colour texture the blit copies into egui's pass.
    pub color: wgpu::TextureView,
    depth: wgpu::TextureView,
    /// `color` bound for the blit.
    blit_group: wgpu::BindGroup,
}

/// Copies the offscreen target into egui's pass (`blit.wgsl`).
struct Blit {
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
}

impl Blit {
    /// `format` is egui's framebuffer format: an sRGB one gets linear values.
    fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("posa blit"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("posa blit"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("blit.wgsl"),
            source: wgpu::ShaderSource::Wgsl(shaders::blit_source().into()),
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("posa blit"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some(if format.is_srgb() { "fs_linear" } else { "fs_gamma" }),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        Self { pipeline, layout }
    }
}

/// Everything the viewport keeps on the device.
pub struct Resources {
    mesh_pipeline: wgpu::RenderPipeline,
    grid_pipeline: wgpu::RenderPipeline,
    object_layout: wgpu::BindGroupLayout,
    frame_buffer: wgpu::Buffer,
    frame_group: wgpu::BindGroup,
    grid_buffer: wgpu::Buffer,
    grid_group: wgpu::BindGroup,
    samples: u32,
    blit: Blit,
    /// The current offscreen target.
    pub target: Option<Target>,
    meshes: HashMap<u64, GpuMesh>,
    /// What the target shows now: a frame with the same signature is not drawn again.
    shown: Vec<u8>,
}

fn uniform_layout(device: &wgpu::Device, label: &str) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }],
    })
}

fn uniform_buffer(device: &wgpu::Device, label: &str, size: usize) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

fn bind(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    buffer: &wgpu::Buffer,
) -> wgpu::BindGroup {
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout,
        entries: &[wgpu::BindGroupEntry { binding: 0, resource: buffer.as_entire_binding() }],
    })
}

impl Resources {
    /// Makes the pipelines; `adapter` decides whether 4x multisampling is available and
    /// `target_format` is egui's framebuffer format (the blit draws into it).
    pub fn new(
        device: &wgpu::Device,
        adapter: &wgpu::Adapter,
        target_format: wgpu::TextureFormat,
    ) -> Self {
        let supported = |f| adapter.get_texture_format_features(f).flags.sample_count_supported(4);
        // POSA_VIEW_SAMPLES=1|4 overrides the choice (measurements, a slow driver)
        let forced = std::env::var("POSA_VIEW_SAMPLES").ok().and_then(|s| s.parse::<u32>().ok());
        let samples = match forced {
            Some(1) => 1,
            Some(4) if supported(COLOR_FORMAT) && supported(DEPTH_FORMAT) => 4,
            // a software rasteriser (llvmpipe) pays about 4x the frame time for it
            _ if adapter.get_info().device_type == wgpu::DeviceType::Cpu => 1,
            _ if supported(COLOR_FORMAT) && supported(DEPTH_FORMAT) => 4,
            _ => 1,
        };
        let frame_layout = uniform_layout(device, "posa frame");
        let object_layout = uniform_layout(device, "posa object");
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("posa viewport"),
            bind_group_layouts: &[Some(&frame_layout), Some(&object_layout)],
            immediate_size: 0,
        });
        let multisample = wgpu::MultisampleState { count: samples, ..Default::default() };
        let mesh_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("mesh.wgsl"),
            source: wgpu::ShaderSource::Wgsl(shaders::mesh_source().into()),
        });
        let grid_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("grid.wgsl"),
            source: wgpu::ShaderSource::Wgsl(shaders::grid_source().into()),
        });
        let blend = Some(wgpu::BlendState::ALPHA_BLENDING);
        let pipeline = |label: &str,
                        module: &wgpu::ShaderModule,
                        buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
                        depth_write: bool,
                        depth_compare: wgpu::CompareFunction| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState { cull_mode: None, ..Default::default() },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(depth_write),
                    depth_compare: Some(depth_compare),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample,
                fragment: Some(wgpu::FragmentState {
                    module,
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: COLOR_FORMAT,
                        blend,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let mesh_pipeline = pipeline(
            "posa mesh",
            &mesh_module,
            &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Vertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &wgpu::vertex_attr_array![
                    0 => Float32x3, 1 => Float32x3, 2 => Unorm8x4, 3 => Uint32
                ],
            })],
            true,
            wgpu::CompareFunction::Less,
        );
        // the grid draws over what is there (alpha) and writes no depth
        let grid_pipeline =
            pipeline("posa grid", &grid_module, &[], false, wgpu::CompareFunction::LessEqual);
        let frame_buffer =
            uniform_buffer(device, "posa frame", std::mem::size_of::<FrameUniform>());
        let frame_group = bind(device, &frame_layout, &frame_buffer);
        let grid_buffer = uniform_buffer(device, "posa grid", std::mem::size_of::<GridUniform>());
        let grid_group = bind(device, &object_layout, &grid_buffer);
        Self {
            mesh_pipeline,
            grid_pipeline,
            object_layout,
            frame_buffer,
            frame_group,
            grid_buffer,
            grid_group,
            samples,
            blit: Blit::new(device, target_format),
            target: None,
            meshes: HashMap::new(),
            shown: Vec::new(),
        }
    }

    /// Makes the targets for `size` unless they already have it.
    pub fn ensure_target(&mut self, device: &wgpu::Device, size: [u32; 2]) {
        let size = [size[0].clamp(1, 8192), size[1].clamp(1, 8192)];
        if self.target.as_ref().is_some_and(|t| t.size == size) {
            return;
        }
        let extent = wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 };
        let texture = |label, format, samples, usage| {
            device
                .create_texture(&wgpu::TextureDescriptor {
                    label: Some(label),
                    size: extent,
                    mip_level_count: 1,
                    sample_count: samples,
                    dimension: wgpu::TextureDimension::D2,
                    format,
                    usage,
                    view_formats: &[],
                })
                .create_view(&Default::default())
        };
        let color = texture(
            "posa view colour",
            COLOR_FORMAT,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::COPY_SRC,
        );
        let msaa = (self.samples > 1).then(|| {
            texture(
                "posa view msaa",
                COLOR_FORMAT,
                self.samples,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            )
        });
        let depth = texture(
            "posa view depth",
            DEPTH_FORMAT,
            self.samples,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let blit_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("posa blit"),
            layout: &self.blit.layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&color),
            }],
        });
        self.target = Some(Target { size, msaa, color, depth, blit_group });
        self.shown.clear();
    }

    fn upload(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, mesh: &MeshData) {
        if self.meshes.get(&mesh.id).is_some_and(|m| m.generation == mesh.generation) {
            return;
        }
        let bytes = bytemuck::cast_slice::<Vertex, u8>(&mesh.vertices);
        let index_bytes = bytemuck::cast_slice::<u32, u8>(&mesh.indices);
        let reuse = self.meshes.get(&mesh.id).is_some_and(|m| {
            m.vertices.size() == bytes.len() as u64 && m.indices.size() == index_bytes.len() as u64
        });
        if reuse {
            // same topology: overwrite in place (a body moving or changing colour mode)
            let m = self.meshes.get_mut(&mesh.id).expect("checked above");
            queue.write_buffer(&m.vertices, 0, bytes);
            queue.write_buffer(&m.indices, 0, index_bytes);
            m.generation = mesh.generation;
            return;
        }
        let buffer = |label, usage, contents: &[u8]| {
            let b = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (contents.len() as u64).max(4).next_multiple_of(4),
                usage: usage | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            queue.write_buffer(&b, 0, contents);
            b
        };
        let object = uniform_buffer(device, "posa object", std::mem::size_of::<ObjectUniform>());
        let bind_group = bind(device, &self.object_layout, &object);
        self.meshes.insert(
            mesh.id,
            GpuMesh {
                generation: mesh.generation,
                vertices: buffer("posa vertices", wgpu::BufferUsages::VERTEX, bytes),
                indices: buffer("posa indices", wgpu::BufferUsages::INDEX, index_bytes),
                index_count: mesh.indices.len() as u32,
                object,
                bind_group,
            },
        );
    }

    /// Uploads what changed and records the frame into the offscreen target.
    pub fn render(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        view: &ViewFrame,
    ) {
        // egui repaints for many reasons (a tooltip, the status bar); the 3D view only when
        // what it shows changed, which on a software rasteriser is most of the frame's cost
        let signature = view.signature();
        if signature == self.shown && self.target.is_some() {
            return;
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
        let Some(target) = &self.target else { return };
        let (view_tex, resolve) = match &target.msaa {
            Some(msaa) => (msaa, Some(&target.color)),
            None => (&target.color, None),
        };
        let [r, g, b] = view.background;
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("posa viewport"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: view_tex,
                depth_slice: None,
                resolve_target: resolve,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a: 1.0 }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &target.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            ..Default::default()
        });
        pass.set_pipeline(&self.mesh_pipeline);
        pass.set_bind_group(0, &self.frame_group, &[]);
        let draw = |pass: &mut wgpu::RenderPass<'_>, d: &Draw| {
            let m = &self.meshes[&d.mesh.id];
            if m.index_count == 0 {
                return;
            }
            pass.set_bind_group(1, &m.bind_group, &[]);
            pass.set_vertex_buffer(0, m.vertices.slice(..));
            pass.set_index_buffer(m.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..m.index_count, 0, 0..1);
        };
        // opaque first, then the see-through ones (a body being dragged), then the grid
        for d in view.draws.iter().filter(|d| d.object.flags[1] >= 1.0) {
            draw(&mut pass, d);
        }
        for d in view.draws.iter().filter(|d| d.object.flags[1] < 1.0) {
            draw(&mut pass, d);
        }
        if view.show_grid {
            pass.set_pipeline(&self.grid_pipeline);
            pass.set_bind_group(1, &self.grid_group, &[]);
            pass.draw(0..6, 0..1);
        }
    }

    /// Draws the target into egui's pass over the viewport egui set for the callback.
    pub fn blit(&self, pass: &mut wgpu::RenderPass<'static>) {
        let Some(target) = &self.target else { return };
        pass.set_pipeline(&self.blit.pipeline);
        pass.set_bind_group(0, &target.blit_group, &[]);
        pass.draw(0..3, 0..1);
    }
}
