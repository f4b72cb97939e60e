//! The WGSL sources of the viewport's renderers, each with the shared code of
//! `shaders/common/` prepended, and the Rust mirrors of their uniform blocks (sizes asserted).

use bytemuck::{Pod, Zeroable};

/// Shared code: colour conversions and the frame's bind group (0).
const COMMON: &str = include_str!("../../shaders/common/color.wgsl");
/// The mesh renderer's own code.
const MESH: &str = include_str!("../../shaders/mesh.wgsl");
/// The grid renderer's own code.
const GRID: &str = include_str!("../../shaders/grid.wgsl");

/// The blit into egui's pass (needs nothing shared).
const BLIT: &str = include_str!("../../shaders/blit.wgsl");

/// The blit's complete source.
pub fn blit_source() -> String {
    BLIT.to_string()
}

/// The mesh renderer's complete source.
pub fn mesh_source() -> String {
    format!("{COMMON}\n{MESH}")
}

/// The grid renderer's complete source.
pub fn grid_source() -> String {
    format!("{COMMON}\n{GRID}")
}

/// Bind group 0, `Frame` in `common/color.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct FrameUniform {
    /// World to clip space.
    pub clip_from_world: [[f32; 4]; 4],
    /// The camera's position (w unused).
    pub eye: [f32; 4],
    /// Direction towards the key light (w unused).
    pub light: [f32; 4],
    /// x: the hovered scene part, y: the selected one (`u32::MAX`: none).
    pub highlight: [u32; 4],
    /// xyz: the room's centre, w: 1 to cut away the walls on the camera's side.
    pub cutaway: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<FrameUniform>() == 128);

/// Set in a scene vertex's part index for the parts the cutaway may remove (`WALL_BIT` in
/// `common/color.wgsl`).
pub const WALL_BIT: u32 = 0x8000_0000;

/// Bind group 1 of the mesh renderer, `Object` in `mesh.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct ObjectUniform {
    /// Local to world.
    pub world_from_local: [[f32; 4]; 4],
    /// Rim colour and strength.
    pub rim: [f32; 4],
    /// x: 1 for the scene, y: opacity.
    pub flags: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<ObjectUniform>() == 96);

/// Bind group 1 of the grid renderer, `Grid` in `grid.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GridUniform {
    /// Centre on the floor (xyz) and half size (w), metres.
    pub center: [f32; 4],
}
const _: () = assert!(std::mem::size_of::<GridUniform>() == 16);

/// One vertex of the mesh renderer (`VertexIn` in `mesh.wgsl`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct Vertex {
    /// Position, local frame (metres).
    pub position: [f32; 3],
    /// Normal, local frame (need not be unit length).
    pub normal: [f32; 3],
    /// sRGB-encoded base colour and alpha.
    pub color: [u8; 4],
    /// Scene part index (`u32::MAX` for bodies).
    pub part: u32,
    /// Texture coordinate (glTF's convention), read where `texture` names a layer.
    pub uv: [f32; 2],
    /// The texture layer and its wrap modes ([`texture_slot`]), or [`NO_TEXTURE`].
    pub texture: u32,
}
const _: () = assert!(std::mem::size_of::<Vertex>() == 44);

/// `Vertex::texture` of an untextured vertex (`NO_TEXTURE` in `mesh.wgsl`).
pub const NO_TEXTURE: u32 = u32::MAX;

/// `Vertex::texture` of a vertex that samples `layer` with the given wrap modes: the layer in
/// the low 16 bits, the wrap modes along u and v in bits 16-17 and 18-19 (0 repeat, 1 clamp to
/// edge, 2 mirrored repeat), as `mesh.wgsl` unpacks it.
pub fn texture_slot(layer: u32, wrap: [posa::texture::Wrap; 2]) -> u32 {
    use posa::texture::Wrap;
    let code = |w: Wrap| match w {
        Wrap::Repeat => 0,
        Wrap::ClampToEdge => 1,
        Wrap::MirroredRepeat => 2,
    };
    (layer & 0xffff) | code(wrap[0]) << 16 | code(wrap[1]) << 18
}

#[cfg(test)]
mod tests {
    use super::*;

    fn validate(name: &str, source: &str) {
        let module = naga::front::wgsl::parse_str(source)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
    }

    #[test]
    fn every_shader_validates_with_naga() {
        validate("mesh.wgsl", &mesh_source());
        validate("grid.wgsl", &grid_source());
        validate("blit.wgsl", &blit_source());
    }

    #[test]
    fn uniform_mirrors_match_the_wgsl_layouts() {
        // a field added on one side only changes the size the shader reflects
        let module = naga::front::wgsl::parse_str(&mesh_source()).unwrap();
        let size_of = |name: &str| {
            let (_, ty) = module
                .types
                .iter()
                .find(|(_, t)| t.name.as_deref() == Some(name))
                .unwrap_or_else(|| panic!("no struct {name}"));
            ty.inner.size(module.to_ctx()) as usize
        };
        assert_eq!(size_of("Frame"), std::mem::size_of::<FrameUniform>());
        assert_eq!(size_of("Object"), std::mem::size_of::<ObjectUniform>());
        let grid = naga::front::wgsl::parse_str(&grid_source()).unwrap();
        let (_, ty) = grid.types.iter().find(|(_, t)| t.name.as_deref() == Some("Grid")).unwrap();
        assert_eq!(ty.inner.size(grid.to_ctx()) as usize, std::mem::size_of::<GridUniform>());
    }
}
