// The floor grid: one large quad on the floor plane, lines drawn in the fragment shader
// (1 m major, 0.25 m minor), fading with distance; blended over what is already drawn.

// Bind group 1: the grid's placement.
struct Grid {
    // xyz: the centre of the quad (on the floor), w: its half size (metres)
    center: vec4<f32>,
};
@group(1) @binding(0) var<uniform> grid: Grid;

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> VertexOut {
    // two triangles from the vertex index: no vertex buffer
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let c = corners[i] * grid.center.w;
    let world = vec3<f32>(grid.center.x + c.x, grid.center.y, grid.center.z + c.y);
    var out: VertexOut;
    out.clip = frame.clip_from_world * vec4<f32>(world, 1.0);
    out.world = world;
    return out;
}

fn line(coord: vec2<f32>, spacing: f32) -> f32 {
    let g = coord / spacing;
    let d = abs(fract(g - 0.5) - 0.5) / fwidth(g);
    return 1.0 - min(min(d.x, d.y), 1.0);
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let minor = line(in.world.xz, 0.25);
    let major = line(in.world.xz, 1.0);
    let dist = length(in.world - frame.eye.xyz);
    let fade = clamp(1.0 - dist / 30.0, 0.0, 1.0);
    let alpha = max(minor * 0.18, major * 0.45) * fade;
    return vec4<f32>(linear_to_srgb(vec3<f32>(0.12, 0.14, 0.18)), alpha);
}
