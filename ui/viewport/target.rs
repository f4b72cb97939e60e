//! The offscreen targets the viewport renders into: colour (multisampled or not) and depth at
//! the view's size, and the two static pictures of `layer.rs` beside them.

use super::resources::Resources;
use eframe::wgpu;

/// The colour format of the offscreen target: egui samples it as sRGB-encoded values.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// The depth format of the offscreen target.
pub const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// The offscreen targets at one size.
pub struct Target {
    /// Size in pixels.
    pub size: [u32; 2],
    /// The multisampled colour attachment (when `samples > 1`).
    pub(super) msaa: Option<wgpu::TextureView>,
    /// The resolved colour texture the blit copies into egui's pass.
    pub color: wgpu::TextureView,
    /// The depth attachment.
    pub(super) depth: wgpu::TextureView,
    /// `color` bound for the blit.
    pub(super) blit_group: wgpu::BindGroup,
    /// The still draws' pictures (single-sampled targets only, where copies are allowed).
    pub(super) layers: Option<Layers>,
}

/// The two static pictures of `layer.rs`: the base (the scene and the grid) and the layer (the
/// base with the still bodies over it).
pub(super) struct Layers {
    /// The scene and the grid.
    pub(super) base: Layer,
    /// The base with the still bodies over it.
    pub(super) layer: Layer,
}

/// The static layer (`layer.rs`): colour and depth of the still draws, and what they show.
pub(super) struct Layer {
    /// Its colour.
    pub(super) color: wgpu::TextureView,
    /// Its depth.
    pub(super) depth: wgpu::TextureView,
    /// What it shows (the plan's key; empty: nothing yet).
    pub(super) key: Vec<u8>,
}

impl Resources {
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
}
