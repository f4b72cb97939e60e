//! The viewport's render pipelines: the mesh pipelines (the scene two-sided, untextured or
//! textured, bodies culled at the back, opaque or see-through), the grid's, and the blit that
//! copies the offscreen target into egui's pass.

use super::shaders::{self, Vertex};
use super::target::{COLOR_FORMAT, DEPTH_FORMAT};
use eframe::wgpu;

/// The mesh pipelines: the scene's, opaque bodies', see-through bodies'.
#[derive(Debug)]
pub(super) struct MeshPipelines {
    /// The scene: two-sided, opaque.
    pub(super) scene: wgpu::RenderPipeline,
    /// The scene with textures (`fs_textured`, bind group 2): two-sided, opaque.
    pub(super) scene_textured: wgpu::RenderPipeline,
    /// Opaque bodies, culled at the back.
    pub(super) body: wgpu::RenderPipeline,
    /// See-through bodies (being dragged), culled at the back, blended.
    pub(super) see_through: wgpu::RenderPipeline,
}

/// The pipelines that draw into the offscreen target.
pub(super) struct Pipelines {
    /// The mesh pipelines.
    pub(super) mesh: MeshPipelines,
    /// The floor grid's.
    pub(super) grid: wgpu::RenderPipeline,
}

/// How one pipeline into the offscreen target draws.
struct PipelineSpec<'a> {
    /// Its label.
    label: &'a str,
    /// The shader module (`vs_main`, `fragment`).
    module: &'a wgpu::ShaderModule,
    /// The fragment entry point.
    fragment: &'a str,
    /// Its vertex buffers.
    buffers: &'a [Option<wgpu::VertexBufferLayout<'a>>],
    /// Whether it writes depth.
    depth_write: bool,
    /// Its depth test.
    depth_compare: wgpu::CompareFunction,
    /// The faces it culls.
    cull_mode: Option<wgpu::Face>,
    /// How it blends (none: it overwrites).
    blend: Option<wgpu::BlendState>,
}

/// Makes pipelines on one layout and sample count.
struct PipelineMaker<'a> {
    device: &'a wgpu::Device,
    layout: &'a wgpu::PipelineLayout,
    multisample: wgpu::MultisampleState,
}

impl PipelineMaker<'_> {
    /// The pipeline `spec` describes.
    fn make(&self, spec: PipelineSpec<'_>) -> wgpu::RenderPipeline {
        let PipelineSpec {
            label,
            module,
            fragment,
            buffers,
            depth_write,
            depth_compare,
            cull_mode,
            blend,
        } = spec;
        self.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some(label),
            layout: Some(self.layout),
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
            multisample: self.multisample,
            fragment: Some(wgpu::FragmentState {
                module,
                entry_point: Some(fragment),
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
    }
}

impl Pipelines {
    /// The pipelines for `samples` per pixel, on the frame's, the objects' and the textures'
    /// bind group layouts (`layouts`, in that order).
    pub(super) fn new(
        device: &wgpu::Device,
        layouts: [&wgpu::BindGroupLayout; 3],
        samples: u32,
    ) -> Self {
        let [frame_layout, object_layout, texture_layout] = layouts;
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("posa viewport"),
            bind_group_layouts: &[Some(frame_layout), Some(object_layout)],
            immediate_size: 0,
        });
        let textured_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("posa viewport textured"),
            bind_group_layouts: &[Some(frame_layout), Some(object_layout), Some(texture_layout)],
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
        let maker = PipelineMaker { device, layout: &layout, multisample };
        let vertex_layout = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &wgpu::vertex_attr_array![
                0 => Float32x3, 1 => Float32x3, 2 => Unorm8x4, 3 => Uint32, 4 => Float32x2,
                5 => Uint32
            ],
        })];
        let less = wgpu::CompareFunction::Less;
        let alpha = Some(wgpu::BlendState::ALPHA_BLENDING);
        let mesh = |label: &'static str, cull_mode, blend| PipelineSpec {
            label,
            module: &mesh_module,
            fragment: "fs_main",
            buffers: &vertex_layout,
            depth_write: true,
            depth_compare: less,
            cull_mode,
            blend,
        };
        // Three mesh pipelines, because under a software rasteriser a blend reads every pixel
        // back and a culled triangle is cheaper than a drawn one (bodies cost ~40% less culled):
        // the scene two-sided (real rooms come with flipped normals) and opaque; bodies, closed
        // and outward-facing, culled at the back, opaque or see-through (while dragged).
        let textured = PipelineMaker { device, layout: &textured_layout, multisample };
        let mesh_pipelines = MeshPipelines {
            scene: maker.make(mesh("posa scene", None, None)),
            scene_textured: textured.make(PipelineSpec {
                fragment: "fs_textured",
                ..mesh("posa textured scene", None, None)
            }),
            body: maker.make(mesh("posa body", Some(wgpu::Face::Back), None)),
            see_through: maker.make(mesh("posa see-through body", Some(wgpu::Face::Back), alpha)),
        };
        // the grid draws over what is there (alpha) and writes no depth
        let grid = maker.make(PipelineSpec {
            label: "posa grid",
            module: &grid_module,
            fragment: "fs_main",
            buffers: &[],
            depth_write: false,
            depth_compare: wgpu::CompareFunction::LessEqual,
            cull_mode: None,
            blend: alpha,
        });
        Self { mesh: mesh_pipelines, grid }
    }
}

/// Copies the offscreen target into egui's pass (`blit.wgsl`).
pub(super) struct Blit {
    /// The pipeline, drawing one triangle over the viewport.
    pub(super) pipeline: wgpu::RenderPipeline,
    /// The layout of the bind group of the texture it reads.
    pub(super) layout: wgpu::BindGroupLayout,
}

impl Blit {
    /// `format` is egui's framebuffer format: an sRGB one gets linear values.
    pub(super) fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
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

/// The layout of the scene's textures (`mesh.wgsl`'s bind group 2): the array and its sampler.
pub(super) fn texture_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("posa textures"),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: true },
                    view_dimension: wgpu::TextureViewDimension::D2Array,
                    multisampled: false,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                count: None,
            },
        ],
    })
}

/// The sampler of the scene's textures: trilinear, repeating (`mesh.wgsl` clamps and mirrors
/// coordinates itself, per vertex).
pub(super) fn texture_sampler(device: &wgpu::Device) -> wgpu::Sampler {
    device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("posa textures"),
        address_mode_u: wgpu::AddressMode::Repeat,
        address_mode_v: wgpu::AddressMode::Repeat,
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        mipmap_filter: wgpu::MipmapFilterMode::Linear,
        ..Default::default()
    })
}

/// The layout of a bind group of one uniform buffer (the frame's, an object's).
pub(super) fn uniform_layout(device: &wgpu::Device, label: &str) -> wgpu::BindGroupLayout {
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
