// Blit our resolved scene texture (sRGB-encoded, premultiplied, transparent background) into
// the egui paint-callback rectangle over a vertical background gradient. One full-screen
// triangle; egui has already set the viewport to the callback rectangle.

struct Globals {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    light_dir: vec4<f32>,
    bg_top: vec4<f32>,
    bg_bottom: vec4<f32>,
    params: vec4<f32>,
};

@group(0) @binding(0) var scene: texture_2d<f32>;
@group(0) @binding(1) var scene_sampler: sampler;
@group(0) @binding(2) var<uniform> g: Globals;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) i: u32) -> VsOut {
    let p = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u)) * 2.0 - 1.0;
    var out: VsOut;
    out.clip = vec4<f32>(p, 0.0, 1.0);
    out.uv = vec2<f32>((p.x + 1.0) * 0.5, (1.0 - p.y) * 0.5);
    return out;
}

fn composite(uv: vec2<f32>) -> vec3<f32> {
    let c = textureSample(scene, scene_sampler, uv);
    let bg = mix(g.bg_top.rgb, g.bg_bottom.rgb, clamp(uv.y, 0.0, 1.0));
    return c.rgb + bg * (1.0 - c.a);
}

// Target without sRGB encoding (egui's usual choice): our values are already sRGB-encoded.
@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    return vec4<f32>(composite(in.uv), 1.0);
}

// sRGB target: the hardware encodes on write, so hand it linear values.
@fragment
fn fs_main_srgb(in: VsOut) -> @location(0) vec4<f32> {
    let c = composite(in.uv);
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3<f32>(2.4));
    return vec4<f32>(select(hi, lo, c <= vec3<f32>(0.04045)), 1.0);
}
