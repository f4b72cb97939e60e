//! Device objects of the viewport, made once and kept in egui-wgpu's callback resources
//! ([`Resources`]). Their jobs are in files of their own: the pipelines ([`super::pipelines`]),
//! the meshes uploaded so far and the merged bodies ([`super::buffers`]), the offscreen colour
//! and depth targets ([`super::target`]) and the passes of a render ([`super::passes`]).

use super::buffers::{GpuMesh, MERGED_SLOTS, Merged, bind, uniform_buffer};
use super::layer::Motion;
use super::pipelines::{
    Blit, MeshPipelines, Pipelines, texture_layout, texture_sampler, uniform_layout,
};
use super::shaders::{FrameUniform, GridUniform, ObjectUniform};
use super::target::{COLOR_FORMAT, DEPTH_FORMAT, Target};
use eframe::wgpu;
use std::collections::HashMap;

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
    /// Counts this render in [`RENDER_COUNTS`].
    pub(super) fn count(self) -> Self {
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

/// Everything the viewport keeps on the device.
pub struct Resources {
    /// The scene's and the bodies' pipelines.
    pub(super) mesh_pipelines: MeshPipelines,
    /// The floor grid's pipeline.
    pub(super) grid_pipeline: wgpu::RenderPipeline,
    /// The layout of an object's uniform block (each mesh has one).
    pub(super) object_layout: wgpu::BindGroupLayout,
    /// The layout of a textured scene's textures.
    pub(super) texture_layout: wgpu::BindGroupLayout,
    /// The sampler of the scene's textures.
    pub(super) texture_sampler: wgpu::Sampler,
    /// The frame's globals.
    pub(super) frame_buffer: wgpu::Buffer,
    /// `frame_buffer` bound.
    pub(super) frame_group: wgpu::BindGroup,
    /// Where the grid lies.
    pub(super) grid_buffer: wgpu::Buffer,
    /// `grid_buffer` bound.
    pub(super) grid_group: wgpu::BindGroup,
    /// Samples per pixel of the targets.
    pub(super) samples: u32,
    /// Copies the target into egui's pass.
    pub(super) blit: Blit,
    /// The current offscreen target.
    pub target: Option<Target>,
    /// The meshes on the device, by mesh id.
    pub(super) meshes: HashMap<u64, GpuMesh>,
    /// What the target shows now: a frame with the same signature is not drawn again.
    pub(super) shown: Vec<u8>,
    /// Which draws move, for the static layer.
    pub(super) motion: Motion,
    /// Whether plain bodies are drawn as one mesh (see [`Resources::merge`]).
    pub merge_bodies: bool,
    /// The merged groups of bodies, one per pass of a render that may draw bodies.
    pub(super) merged: [Option<Merged>; MERGED_SLOTS],
    /// The object block of merged bodies: identity placement, no rim, opaque.
    pub(super) merged_group: wgpu::BindGroup,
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
        let texture_layout = texture_layout(device);
        let Pipelines { mesh: mesh_pipelines, grid: grid_pipeline } =
            Pipelines::new(device, [&frame_layout, &object_layout, &texture_layout], samples);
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
            texture_layout,
            texture_sampler: texture_sampler(device),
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

    /// Draws the target into egui's pass over the viewport egui set for the callback.
    pub fn blit(&self, pass: &mut wgpu::RenderPass<'static>) {
        let Some(target) = &self.target else { return };
        pass.set_pipeline(&self.blit.pipeline);
        pass.set_bind_group(0, &target.blit_group, &[]);
        pass.draw(0..3, 0..1);
    }
}
