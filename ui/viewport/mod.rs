//! The 3D viewport: the frame's draw data (built from the app's state and the camera, plain
//! data, no device objects), the device resources ([`resources`]: made of the pipelines, the
//! buffers, the offscreen targets and the passes of a render, each in a file of its own) and the
//! one bridge into egui: a paint callback whose `prepare` renders the frame offscreen (own
//! colour and depth targets, REFERENCE.md §7) and whose `paint` copies it into egui's pass, one
//! texel per pixel (`shaders/blit.wgsl`; an egui image of it cost a software rasteriser 25 ms a
//! frame). This works in egui_kittest's test renderer, whose pass has no depth attachment, and
//! under Xvfb with Mesa's llvmpipe.

mod buffers;
pub mod layer;
pub mod lod;
pub mod mesh;
mod passes;
mod pipelines;
#[cfg(test)]
mod render_costs;
#[cfg(test)]
mod render_tests;
pub mod resources;
pub mod shaders;
mod target;
pub mod textures;

use eframe::egui;
use eframe::egui_wgpu::{self, wgpu};
use resources::Resources;
use shaders::{FrameUniform, GridUniform, ObjectUniform, Vertex};
use std::sync::Arc;

/// A mesh to draw: its vertices in a local frame and triangles. `id` names it across frames;
/// a new `generation` means its data changed and is uploaded again.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshData {
    /// Stable identity (the scene, a body).
    pub id: u64,
    /// Bumped whenever the data changes.
    pub generation: u64,
    /// The vertices.
    pub vertices: Vec<Vertex>,
    /// Triangle list.
    pub indices: Vec<u32>,
    /// The textures its vertices sample (the scene coloured by material), uploaded with it.
    pub textures: Option<Arc<textures::TextureLayers>>,
}

/// One mesh placed in the frame.
#[derive(Debug, Clone)]
pub struct Draw {
    /// The mesh.
    pub mesh: Arc<MeshData>,
    /// Its uniform block: placement, rim highlight, flags.
    pub object: ObjectUniform,
}

impl Draw {
    /// Whether this is a scene draw (its uniform block's flag): scenes go into the static
    /// base of the view and are drawn two-sided.
    pub fn is_scene(&self) -> bool {
        self.object.flags[0] > 0.5
    }

    /// Whether it is drawn opaque (its uniform block's opacity is 1; a dragged body is not).
    pub fn is_opaque(&self) -> bool {
        self.object.flags[1] >= 1.0
    }
}

/// What one frame of the viewport shows.
#[derive(Debug, Clone)]
pub struct ViewFrame {
    /// The frame's globals (camera, light, highlighted parts).
    pub frame: FrameUniform,
    /// The meshes.
    pub draws: Vec<Draw>,
    /// Where the floor grid lies.
    pub grid: GridUniform,
    /// Whether the grid is drawn.
    pub show_grid: bool,
    /// The clear colour (linear, but written as is: it is the background's encoded value).
    pub background: [f64; 3],
}

impl ViewFrame {
    /// The bytes that decide what the frame looks like: equal signatures, equal pictures.
    pub fn signature(&self) -> Vec<u8> {
        let mut s = self.globals_signature();
        for i in 0..self.draws.len() {
            s.extend_from_slice(&self.draw_signature(i));
        }
        s
    }

    /// The part of the signature shared by all draws: camera, light, grid, background.
    pub fn globals_signature(&self) -> Vec<u8> {
        let mut s = Vec::with_capacity(160 + self.draws.len() * 112);
        s.extend_from_slice(bytemuck::bytes_of(&self.frame));
        s.extend_from_slice(bytemuck::bytes_of(&self.grid));
        s.push(self.show_grid as u8);
        for c in self.background {
            s.extend_from_slice(&c.to_le_bytes());
        }
        s
    }

    /// The part of the signature that is draw `i`'s: its mesh and its uniform block.
    pub fn draw_signature(&self, i: usize) -> Vec<u8> {
        let d = &self.draws[i];
        let mut s = Vec::with_capacity(112);
        s.extend_from_slice(&d.mesh.id.to_le_bytes());
        s.extend_from_slice(&d.mesh.generation.to_le_bytes());
        s.extend_from_slice(bytemuck::bytes_of(&d.object));
        s
    }
}

/// The paint callback: carries only the frame's data and its size in pixels.
struct ViewCallback {
    view: Arc<ViewFrame>,
    size: [u32; 2],
}

impl egui_wgpu::CallbackTrait for ViewCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &egui_wgpu::ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        match resources.get_mut::<Resources>() {
            Some(r) => {
                r.ensure_target(device, self.size);
                r.render(device, queue, encoder, &self.view);
            }
            None => log_once("the viewport's resources are missing; nothing is drawn"),
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        // the frame was rendered offscreen in `prepare`; copy it into egui's pass
        if let Some(r) = resources.get::<Resources>() {
            r.blit(pass);
        }
    }
}

fn log_once(message: &str) {
    static LOGGED: std::sync::Once = std::sync::Once::new();
    LOGGED.call_once(|| eprintln!("posa viewport: {message}"));
}

/// Installs the viewport's device objects; call once when the app starts.
pub fn install(render_state: &egui_wgpu::RenderState) {
    let r = Resources::new(&render_state.device, &render_state.adapter, render_state.target_format);
    render_state.renderer.write().callback_resources.insert(r);
}

/// Draws `view` into `rect`: adds the callback that renders it offscreen at the rect's pixel
/// size (making or resizing the target) and copies it into egui's pass. Without a wgpu render
/// state (another renderer) it says so in the rect instead.
pub fn show(
    ui: &mut egui::Ui,
    render_state: Option<&egui_wgpu::RenderState>,
    rect: egui::Rect,
    view: ViewFrame,
) {
    if render_state.is_none() {
        ui.painter().text(
            rect.center(),
            egui::Align2::CENTER_CENTER,
            "the 3D view needs the wgpu renderer",
            egui::FontId::proportional(16.0),
            egui::Color32::LIGHT_RED,
        );
        return;
    }
    let ppp = ui.ctx().pixels_per_point();
    let size = [(rect.width() * ppp).round() as u32, (rect.height() * ppp).round() as u32];
    ui.painter_at(rect).add(egui_wgpu::Callback::new_paint_callback(
        rect,
        ViewCallback { view: Arc::new(view), size },
    ));
}
