// The mesh renderer: the scene and the bodies, lit, with per-vertex base colours (scene
// materials, contact ramps, class palettes), a rim highlight for the selection and a tint on
// the scene part under the cursor. Two-sided: real rooms come with flipped normals.
// `fs_textured` also multiplies the base colour by the vertex's texture layer (bind group 2),
// for a scene with textures; `fs_main` never samples, so a scene without pays nothing.

// Bind group 1: one object.
struct Object {
    world_from_local: mat4x4<f32>,
    // rgb: the rim colour, a: its strength (0: not selected)
    rim: vec4<f32>,
    // x: 1 for the scene (part highlighting applies), y: opacity
    flags: vec4<f32>,
};
@group(1) @binding(0) var<uniform> object: Object;

// Bind group 2 (`fs_textured` only): the scene's textures, one layer each, with mips, and a
// trilinear sampler that repeats (clamping and mirroring are done here, per vertex).
@group(2) @binding(0) var base_colors: texture_2d_array<f32>;
@group(2) @binding(1) var base_sampler: sampler;

// `texture` of an untextured vertex; else the layer in bits 0-15 and the wrap modes along u
// and v in bits 16-17 and 18-19 (0 repeat, 1 clamp to edge, 2 mirrored repeat).
const NO_TEXTURE: u32 = 0xffffffffu;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    // sRGB-encoded base colour
    @location(2) color: vec4<f32>,
    @location(3) part: u32,
    @location(4) uv: vec2<f32>,
    @location(5) texture: u32,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
    @location(3) @interpolate(flat) part: u32,
    @location(4) uv: vec2<f32>,
    @location(5) @interpolate(flat) texture: u32,
};

@vertex
fn vs_main(v: VertexIn) -> VertexOut {
    var out: VertexOut;
    let world = object.world_from_local * vec4<f32>(v.position, 1.0);
    out.clip = frame.clip_from_world * world;
    out.world = world.xyz;
    out.normal = (object.world_from_local * vec4<f32>(v.normal, 0.0)).xyz;
    // decoded here, once a vertex, not once a fragment (and interpolated in linear space)
    out.color = vec4<f32>(srgb_to_linear(v.color.rgb), v.color.a);
    out.part = v.part;
    out.uv = v.uv;
    out.texture = v.texture;
    // the cutaway: a wall surface with the camera on one side and the room's centre on the
    // other would hide the room, so it is not drawn. Decided per vertex, which is per face on
    // a planar part: its vertices all go beyond the far plane and the triangle is clipped.
    // (A `discard` in the fragment shader would cost every fragment its early depth test.)
    if object.flags.x > 0.5 && frame.cutaway.w > 0.5 && (v.part & WALL_BIT) != 0u {
        var n = out.normal;
        if dot(n, frame.eye.xyz - world.xyz) < 0.0 {
            n = -n;
        }
        if dot(n, frame.cutaway.xyz - world.xyz) < 0.0 {
            out.clip = vec4<f32>(0.0, 0.0, 2.0, 1.0);
        }
    }
    return out;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    return shade(in, in.color.rgb);
}

// A coordinate folded as the wrap mode says (the sampler repeats): clamped half a texel
// inside the edge, or mirrored.
fn wrap(t: f32, mode: u32, size: f32) -> f32 {
    if mode == 1u {
        let h = 0.5 / size;
        return clamp(t, h, 1.0 - h);
    }
    if mode == 2u {
        return 1.0 - abs(fract(t * 0.5) * 2.0 - 1.0);
    }
    return t;
}

@fragment
fn fs_textured(in: VertexOut) -> @location(0) vec4<f32> {
    // derivatives of the unwrapped coordinate, in uniform control flow: the mip level does
    // not jump where a mirrored or clamped coordinate folds
    let ddx = dpdx(in.uv);
    let ddy = dpdy(in.uv);
    var base = in.color.rgb;
    if in.texture != NO_TEXTURE {
        let size = f32(textureDimensions(base_colors).x);
        let uv = vec2<f32>(
            wrap(in.uv.x, (in.texture >> 16u) & 3u, size),
            wrap(in.uv.y, (in.texture >> 18u) & 3u, size),
        );
        let layer = in.texture & 0xffffu;
        base *= textureSampleGrad(base_colors, base_sampler, uv, layer, ddx, ddy).rgb;
    }
    return shade(in, base);
}

// Lights a fragment of base colour `base` (linear) and encodes it.
fn shade(in: VertexOut, base: vec3<f32>) -> vec4<f32> {
    let len = length(in.normal);
    var n = vec3<f32>(0.0, 1.0, 0.0);
    if len > 1e-8 {
        n = in.normal / len;
    }
    let to_eye = frame.eye.xyz - in.world;
    let v = to_eye / max(length(to_eye), 1e-6);
    // light the side that faces the camera
    if dot(n, v) < 0.0 {
        n = -n;
    }
    let l = normalize(frame.light.xyz);
    let key = max(dot(n, l), 0.0);
    let sky = mix(0.28, 0.5, 0.5 + 0.5 * n.y);
    let head = 0.22 * max(dot(n, v), 0.0);
    var c = base * (sky + 0.6 * key + head);
    let facing = max(dot(n, v), 0.0);
    let rim = pow(1.0 - facing, 2.0) * object.rim.a;
    c = mix(c, object.rim.rgb, clamp(rim, 0.0, 1.0)) + object.rim.rgb * 0.08 * object.rim.a;
    if object.flags.x > 0.5 {
        let part = in.part & ~WALL_BIT;
        if part == frame.highlight.x {
            c = mix(c, vec3<f32>(1.0, 0.78, 0.25), 0.35);
        } else if part == frame.highlight.y {
            c = mix(c, vec3<f32>(0.3, 0.6, 1.0), 0.3);
        }
    }
    return vec4<f32>(linear_to_srgb(c), object.flags.y);
}
