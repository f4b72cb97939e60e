// Copies the viewport's offscreen colour target into egui's pass, one texel per pixel.
//
// egui would draw it as a textured quad through its own pipeline (filtering, a vertex colour,
// dithering, blending); the view is opaque and pixel-aligned, so a plain load does the same
// work for a fraction of the cost on a software rasteriser.

@group(0) @binding(0) var view_color: texture_2d<f32>;

struct BlitOut {
    @builtin(position) position: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

// one triangle that covers the viewport egui sets for the callback
@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> BlitOut {
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    var out: BlitOut;
    out.position = vec4<f32>(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0, 0.0, 1.0);
    out.uv = uv;
    return out;
}

fn load(uv: vec2<f32>) -> vec4<f32> {
    let size = vec2<f32>(textureDimensions(view_color));
    let texel = clamp(vec2<i32>(uv * size), vec2<i32>(0), vec2<i32>(size) - vec2<i32>(1));
    return textureLoad(view_color, texel, 0);
}

// a target that stores what it is given (egui's usual framebuffer)
@fragment
fn fs_gamma(in: BlitOut) -> @location(0) vec4<f32> {
    return vec4<f32>(load(in.uv).rgb, 1.0);
}

// an sRGB target encodes on write: hand it linear values
@fragment
fn fs_linear(in: BlitOut) -> @location(0) vec4<f32> {
    let c = load(in.uv).rgb;
    let lower = c / 12.92;
    let higher = pow((c + 0.055) / 1.055, vec3<f32>(2.4));
    return vec4<f32>(select(higher, lower, c < vec3<f32>(0.04045)), 1.0);
}
