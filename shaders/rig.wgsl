// Rig scene: Lambert + ambient (hemispheric) + a little specular, lit in linear space,
// written sRGB-encoded and premultiplied into our own colour target (see src/render/gpu.rs).

struct Globals {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    light_dir: vec4<f32>,
    bg_top: vec4<f32>,
    bg_bottom: vec4<f32>,
    params: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;

struct VsIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

fn srgb_to_linear(c: vec3<f32>) -> vec3<f32> {
    let lo = c / 12.92;
    let hi = pow((c + 0.055) / 1.055, vec3<f32>(2.4));
    return select(hi, lo, c <= vec3<f32>(0.04045));
}

fn linear_to_srgb(c: vec3<f32>) -> vec3<f32> {
    let x = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
    let lo = x * 12.92;
    let hi = 1.055 * pow(x, vec3<f32>(1.0 / 2.4)) - 0.055;
    return select(hi, lo, x <= vec3<f32>(0.0031308));
}

@vertex
fn vs_main(v: VsIn) -> VsOut {
    var out: VsOut;
    out.clip = g.view_proj * vec4<f32>(v.position, 1.0);
    out.world = v.position;
    out.normal = v.normal;
    out.color = vec4<f32>(srgb_to_linear(v.color.rgb), v.color.a);
    return out;
}

// Lighting shared by both entry points: key light, a weaker fill from the other side, sky/ground
// ambient, Blinn-Phong highlight. Two-sided: normals facing away from the eye are flipped.
fn shade(base: vec3<f32>, world: vec3<f32>, normal_in: vec3<f32>) -> vec3<f32> {
    var n = normalize(normal_in);
    let v = normalize(g.eye.xyz - world);
    if (dot(n, v) < 0.0) {
        n = -n;
    }
    let l = normalize(g.light_dir.xyz);
    let key = max(dot(n, l), 0.0);
    let fill = max(dot(n, normalize(vec3<f32>(-l.x, -l.y, 0.35))), 0.0);
    let ambient = mix(0.16, 0.34, 0.5 + 0.5 * n.z);
    let h = normalize(l + v);
    let spec = pow(max(dot(n, h), 0.0), 40.0) * 0.22 * key;
    return base * (ambient + 0.78 * key + 0.22 * fill) + vec3<f32>(spec);
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    let lit = shade(in.color.rgb, in.world, in.normal);
    let a = in.color.a;
    return vec4<f32>(linear_to_srgb(lit) * a, a);
}
