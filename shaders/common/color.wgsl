// Colour helpers shared by the renderers (prepended to each shader by `ui/viewport/shaders.rs`).
// The offscreen target is Rgba8Unorm and egui samples it as sRGB-encoded, so shaders light in
// linear space and encode at the end.

fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + vec3<f32>(0.055)) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}

// Three square roots instead of a pow (chilliant.com's fit of the sRGB curve): within 0.4 of
// an 8-bit step everywhere, and a fragment's pow is ~20% of the mesh shader under llvmpipe.
fn linear_to_srgb(c: vec3<f32>) -> vec3<f32> {
    let x = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
    let lo = x * 12.92;
    let s1 = sqrt(x);
    let s2 = sqrt(s1);
    let s3 = sqrt(s2);
    let hi = max(0.585122381 * s1 + 0.783140355 * s2 - 0.368262736 * s3, vec3<f32>(0.0));
    return select(hi, lo, x <= vec3<f32>(0.0031308));
}

// Bind group 0: the frame's globals, the same for every renderer.
struct Frame {
    clip_from_world: mat4x4<f32>,
    // xyz: the camera's position in the world
    eye: vec4<f32>,
    // xyz: direction towards the key light
    light: vec4<f32>,
    // x: the scene part under the cursor (0xffffffff: none), y: the selected part
    highlight: vec4<u32>,
    // xyz: the room's centre, w: 1 to cut away walls between the camera and the centre
    cutaway: vec4<f32>,
};

// Set in a scene vertex's part index for walls, doors, windows and the ceiling: the parts
// the cutaway removes on the camera's side.
const WALL_BIT: u32 = 0x80000000u;
@group(0) @binding(0) var<uniform> frame: Frame;
