//! Device objects of the viewport, made once and kept in egui-wgpu's callback resources: the
//! two pipelines, the frame's uniform buffer, the offscreen colour and depth targets, and the
//! meshes uploaded so far (keyed by mesh id, replaced when their generation changes).

use super::layer::{Motion, Plan};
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

/// Bodies drawn as one mesh (`Resources::merge`): their vertices in world space, in buffers
/// that grow as needed and are rewritten whenever the group is drawn.
struct Merged {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
}

/// The merged groups: one per pass that may draw bodies in one render (the whole render uses
/// the first), since all writes of a submission land before its first pass.
const MERGED_SLOTS: usize = 2;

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
    /// The still draws' pictures (single-sampled targets only, where copies are allowed).
    layers: Option<Layers>,
}

/// The two static pictures of `layer.rs`: the base (the scene and the grid) and the layer (the
/// base with the still bodies over it).
struct Layers {
    base: Layer,
    layer: Layer,
}

/// What [`Resources::render`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Rendered {
    /// Nothing: the target already shows the frame (or there is no target yet).
    Skipped,
    /// Every draw.
    Whole,
    /// The moving draws (indices into the frame's) over the static layer, which was redrawn
    /// first if `layer_redrawn` (over a base that was redrawn first if `base_redrawn`).
    OverLayer {
        /// The draws drawn over the layer.
        moving: Vec<usize>,
        /// Whether the layer was drawn this time.
        layer_redrawn: bool,
        /// Whether its base (the scene) was drawn this time.
        base_redrawn: bool,
    },
}

/// How many renders of each kind this process made: skipped, whole, over the layer, over a
/// redrawn layer, over a redrawn layer and base (what the frame-time script reports per frame).
pub static RENDER_COUNTS: [std::sync::atomic::AtomicU64; 5] =
    [const { std::sync::atomic::AtomicU64::new(0) }; 5];

impl Rendered {
    fn count(self) -> Self {
        let k = match &self {
            Rendered::Skipped => 0,
            Rendered::Whole => 1,
            Rendered::OverLayer { layer_redrawn: false, base_redrawn: false, .. } => 2,
            Rendered::OverLayer { base_redrawn: false, .. } => 3,
            Rendered::OverLayer { .. } => 4,
        };
        RENDER_COUNTS[k].fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self
    }
}

/// Where a pass draws.
struct Attachments<'a> {
    color: &'a wgpu::TextureView,
    resolve: Option<&'a wgpu::TextureView>,
    depth: &'a wgpu::TextureView,
    /// Clear to this background first (else load what is there).
    clear: Option<[f64; 3]>,
    /// Store the depth for a later pass.
    keep_depth: bool,
}

/// The static layer (`layer.rs`): colour and depth of the still draws, and what they show.
struct Layer {
    color: wgpu::TextureView,
    depth: wgpu::TextureView,
    key: Vec<u8>,
}

/// Copies the offscreen target into egui's pass (`blit.wgsl`).
/// The mesh pipelines: the scene's, opaque bodies', see-through bodies'.
#[derive(Debug)]
struct MeshPipelines {
    scene: wgpu::RenderPipeline,
    body: wgpu::RenderPipeline,
    see_through: wgpu::RenderPipeline,
}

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
    mesh_pipelines: MeshPipelines,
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
    /// Which draws move, for the static layer.
    motion: Motion,
    /// Whether plain bodies are drawn as one mesh (see [`Resources::merge`]).
    pub merge_bodies: bool,
    merged: [Option<Merged>; MERGED_SLOTS],
    /// The object block of merged bodies: identity placement, no rim, opaque.
    merged_group: wgpu::BindGroup,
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
        Self::with_samples(device, target_format, samples)
    }

    /// Makes the pipelines for `samples` per pixel (1 or a count the adapter supports).
    pub fn with_samples(
        device: &wgpu::Device,
        target_format: wgpu::TextureFormat,
        samples: u32,
    ) -> Self {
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
        let pipeline = |label: &str,
                        module: &wgpu::ShaderModule,
                        buffers: &[Option<wgpu::VertexBufferLayout<'_>>],
                        depth_write: bool,
                        depth_compare: wgpu::CompareFunction,
                        cull_mode: Option<wgpu::Face>,
                        blend: Option<wgpu::BlendState>| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers,
                },
                primitive: wgpu::PrimitiveState { cull_mode, ..Default::default() },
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
        let vertex_layout = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![
                0 => Float32x3, 1 => Float32x3, 2 => Unorm8x4, 3 => Uint32
            ],
        })];
        let less = wgpu::CompareFunction::Less;
        let alpha = Some(wgpu::BlendState::ALPHA_BLENDING);
        // Three mesh pipelines, because under a software rasteriser a blend reads every pixel
        // back and a culled triangle is cheaper than a drawn one (bodies cost ~40% less culled):
        // the scene two-sided (real rooms come with flipped normals) and opaque; bodies, closed
        // and outward-facing, culled at the back, opaque or see-through (while dragged).
        let mesh_pipelines = MeshPipelines {
            scene: pipeline("posa scene", &mesh_module, &vertex_layout, true, less, None, None),
            body: pipeline(
                "posa body",
                &mesh_module,
                &vertex_layout,
                true,
                less,
                Some(wgpu::Face::Back),
                None,
            ),
            see_through: pipeline(
                "posa see-through body",
                &mesh_module,
                &vertex_layout,
                true,
                less,
                Some(wgpu::Face::Back),
                alpha,
            ),
        };
        // the grid draws over what is there (alpha) and writes no depth
        let grid_pipeline = pipeline(
            "posa grid",
            &grid_module,
            &[],
            false,
            wgpu::CompareFunction::LessEqual,
            None,
            alpha,
        );
        let frame_buffer =
            uniform_buffer(device, "posa frame", std::mem::size_of::<FrameUniform>());
        let frame_group = bind(device, &frame_layout, &frame_buffer);
        let grid_buffer = uniform_buffer(device, "posa grid", std::mem::size_of::<GridUniform>());
        let grid_group = bind(device, &object_layout, &grid_buffer);
        let merged_object = wgpu::util::DeviceExt::create_buffer_init(
            device,
            &wgpu::util::BufferInitDescriptor {
                label: Some("posa merged object"),
                contents: bytemuck::bytes_of(&ObjectUniform {
                    world_from_local: glam::Mat4::IDENTITY.to_cols_array_2d(),
                    rim: [0.0; 4],
                    flags: [0.0, 1.0, 0.0, 0.0],
                }),
                usage: wgpu::BufferUsages::UNIFORM,
            },
        );
        let merged_group = bind(device, &object_layout, &merged_object);
        Self {
            mesh_pipelines,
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
            motion: Motion::default(),
            merge_bodies: true,
            merged: [None, None],
            merged_group,
        }
    }

    /// Puts the plain bodies among `which` (opaque, unselected) into merged group `slot`, one
    /// mesh in world space, when there are at least two; returns the draws left to draw one by
    /// one. Under lavapipe every mesh a pass switches to costs about 0.7 ms whatever its size
    /// (ten one-triangle meshes: 10 ms, one mesh drawn ten times: 3.4 ms; BENCHMARKS.md), more
    /// than a level-2 body's triangles; moving the vertices on the CPU costs microseconds.
    fn merge(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        slot: usize,
        view: &ViewFrame,
        which: &[usize],
    ) -> Vec<usize> {
        let plain = |d: &Draw| {
            !d.is_scene() && d.is_opaque() && d.object.rim[3] == 0.0 && !d.mesh.indices.is_empty()
        };
        let (bodies, rest): (Vec<usize>, Vec<usize>) =
            which.iter().partition(|&&i| self.merge_bodies && plain(&view.draws[i]));
        if bodies.len() < 2 {
            if let Some(m) = self.merged[slot].as_mut() {
                m.index_count = 0;
            }
            return which.to_vec();
        }
        let mut vertices: Vec<Vertex> = Vec::new();
        let mut indices: Vec<u32> = Vec::new();
        for &i in &bodies {
            let d = &view.draws[i];
            let m = glam::Mat4::from_cols_array_2d(&d.object.world_from_local);
            let first = vertices.len() as u32;
            vertices.extend(d.mesh.vertices.iter().map(|v| Vertex {
                position: m.transform_point3(v.position.into()).into(),
                normal: m.transform_vector3(v.normal.into()).into(),
                ..*v
            }));
            indices.extend(d.mesh.indices.iter().map(|k| k + first));
        }
        let bytes = bytemuck::cast_slice::<Vertex, u8>(&vertices);
        let index_bytes = bytemuck::cast_slice::<u32, u8>(&indices);
        let fits = self.merged[slot].as_ref().is_some_and(|m| {
            m.vertices.size() >= bytes.len() as u64 && m.indices.size() >= index_bytes.len() as u64
        });
        if !fits {
            let buffer = |label, usage, len: usize| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size: (len as u64).next_power_of_two().max(256),
                    usage: usage | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            };
            self.merged[slot] = Some(Merged {
                vertices: buffer("posa merged vertices", wgpu::BufferUsages::VERTEX, bytes.len()),
                indices: buffer(
                    "posa merged indices",
                    wgpu::BufferUsages::INDEX,
                    index_bytes.len(),
                ),
                index_count: 0,
            });
        }
        let m = self.merged[slot].as_mut().expect("made above");
        queue.write_buffer(&m.vertices, 0, bytes);
        queue.write_buffer(&m.indices, 0, index_bytes);
        m.index_count = indices.len() as u32;
        rest
    }

    /// Makes the targets for `size` unless they already have it.
    pub fn ensure_target(&mut self, device: &wgpu::Device, size: [u32; 2]) {
        let size = [size[0].clamp(1, 8192), size[1].clamp(1, 8192)];
        if self.target.as_ref().is_some_and(|t| t.size == size) {
            return;
        }
        let extent = wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 };
        let texture = |label: &str, format, samples, usage| {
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
        let copies = wgpu::TextureUsages::COPY_SRC | wgpu::TextureUsages::COPY_DST;
        let color = texture(
            "posa view colour",
            COLOR_FORMAT,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING | copies,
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
            wgpu::TextureUsages::RENDER_ATTACHMENT | copies,
        );
        let layer = |name: &str| Layer {
            color: texture(
                &format!("posa {name} colour"),
                COLOR_FORMAT,
                1,
                wgpu::TextureUsages::RENDER_ATTACHMENT | copies,
            ),
            depth: texture(
                &format!("posa {name} depth"),
                DEPTH_FORMAT,
                1,
                wgpu::TextureUsages::RENDER_ATTACHMENT | copies,
            ),
            key: Vec::new(),
        };
        // multisampled textures cannot be copied; a GPU draws the whole frame fast anyway
        let layers =
            (self.samples == 1).then(|| Layers { base: layer("base"), layer: layer("layer") });
        let blit_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("posa blit"),
            layout: &self.blit.layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&color),
            }],
        });
        self.target = Some(Target { size, msaa, color, depth, blit_group, layers });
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
            pass.set_vertex_buffer(0, m.vertices.slice(..));
            pass.set_index_buffer(m.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..m.index_count, 0, 0..1);
        };
        let draws = || which.iter().map(|&i| &view.draws[i]);
        let scene = |d: &&Draw| d.is_scene();
        let opaque = |d: &&Draw| d.is_opaque();
        // opaque first, the see-through ones last (the scene is always opaque)
        let groups: [(&wgpu::RenderPipeline, Vec<&Draw>); 3] = [
            (&self.mesh_pipelines.scene, draws().filter(scene).collect()),
            (&self.mesh_pipelines.body, draws().filter(|d| !scene(d) && opaque(d)).collect()),
            (
                &self.mesh_pipelines.see_through,
                draws().filter(|d| !scene(d) && !opaque(d)).collect(),
            ),
        ];
        let merged = merged.and_then(|k| self.merged[k].as_ref()).filter(|m| m.index_count > 0);
        for (k, (pipeline, group)) in groups.into_iter().enumerate() {
            let with_merged = k == 1 && merged.is_some();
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

    /// Draws the target into egui's pass over the viewport egui set for the callback.
    pub fn blit(&self, pass: &mut wgpu::RenderPass<'static>) {
        let Some(target) = &self.target else { return };
        pass.set_pipeline(&self.blit.pipeline);
        pass.set_bind_group(0, &target.blit_group, &[]);
        pass.draw(0..3, 0..1);
    }
}

/// The frame globals of a camera at `eye` looking at the origin (tests and the harness).
#[cfg(test)]
fn looking_at(eye: glam::Vec3, aspect: f32) -> shaders::FrameUniform {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ui::viewport::layer::MOVING_FRAMES;
    use crate::ui::viewport::mesh::colored_mesh;
    use crate::ui::viewport::shaders::GridUniform;
    use glam::{Mat4, Vec3};
    use std::sync::Arc;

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
        let room =
            cuboid(1, Vec3::new(-2.0, -0.1, -2.0), Vec3::new(2.0, 0.0, 2.0), [200, 180, 150]);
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
        let floor =
            cuboid(1, Vec3::new(-2.0, -0.1, -2.0), Vec3::new(2.0, 0.0, 2.0), [200, 180, 150]);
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
}

/// A measurement harness, not a test (it asserts nothing about time): what one render of the
/// demo room and of bodies at each level of detail costs on this machine's adapter. Run by
/// hand: `cargo test --release --bin posa render_costs -- --ignored --nocapture`.
#[cfg(test)]
mod timing {
    use super::*;
    use crate::ui::viewport::lod::{BodyLod, Detail};
    use crate::ui::viewport::mesh::{SceneColors, colored_mesh, scene_mesh};
    use crate::ui::viewport::shaders::GridUniform;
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
        let bodies = |detail: Detail, first_id: u64| -> Vec<Arc<MeshData>> {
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
        let frame = super::looking_at(Vec3::new(4.0, 4.0, 4.0), 750.0 / 670.0);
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
                    .chain(meshes.iter().take(n).enumerate().map(|(i, mesh)| {
                        draw(mesh, 0.1 * i as f32 + if i < m { shift } else { 0.0 })
                    }))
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
    }
}
