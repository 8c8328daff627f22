// Fuzzy control surface: coloured by height (viridis), rule-cell grid lines at the input set
// centres and contour lines every 10 % DC, lit like the rig. The vertex colour carries data,
// not a colour: x = height t in [0, 1], y and z = grid coordinates (e, ė) in input-set units
// (0 … 8, one per set centre), w = alpha. See src/render/surface.rs.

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
    @location(2) data: vec4<f32>,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) data: vec4<f32>,
};

@vertex
fn vs_main(v: VsIn) -> VsOut {
    var out: VsOut;
    out.clip = g.view_proj * vec4<f32>(v.position, 1.0);
    out.world = v.position;
    out.normal = v.normal;
    out.data = v.data;
    return out;
}

// Polynomial fit of matplotlib's viridis (sRGB output); the same fit is in surface.rs.
fn viridis(t_in: f32) -> vec3<f32> {
    let t = clamp(t_in, 0.0, 1.0);
    let c0 = vec3<f32>(0.2777273, 0.0054073, 0.3340998);
    let c1 = vec3<f32>(0.1050930, 1.4046135, 1.3845902);
    let c2 = vec3<f32>(-0.3308618, 0.2148476, 0.0950952);
    let c3 = vec3<f32>(-4.6342305, -5.7991010, -19.3324410);
    let c4 = vec3<f32>(6.2282699, 14.1799334, 56.6905526);
    let c5 = vec3<f32>(4.7763850, -13.7451454, -65.3530326);
    let c6 = vec3<f32>(-5.4354559, 4.6458526, 26.3124352);
    return clamp(c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * (c5 + t * c6))))),
                 vec3<f32>(0.0), vec3<f32>(1.0));
}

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

// Distance to the nearest integer of x, in pixels (screen-space derivative).
fn line_px(x: f32) -> f32 {
    let d = abs(fract(x + 0.5) - 0.5);
    return d / max(fwidth(x), 1e-5);
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    var n = normalize(in.normal);
    let v = normalize(g.eye.xyz - in.world);
    if (dot(n, v) < 0.0) {
        n = -n;
    }
    let l = normalize(g.light_dir.xyz);
    let key = max(dot(n, l), 0.0);
    let ambient = mix(0.30, 0.48, 0.5 + 0.5 * n.z);
    let base = srgb_to_linear(viridis(in.data.x));
    var lit = base * (ambient + 0.62 * key);
    // Grid at the input set centres (-90, -67.5, …, 90) and contours every 10 % DC.
    let grid = min(line_px(in.data.y), line_px(in.data.z));
    let contour = line_px(in.data.x * 10.0);
    let gw = 1.0 - smoothstep(0.4, 1.3, grid);
    let cw = 1.0 - smoothstep(0.3, 1.1, contour);
    lit = mix(lit, lit * 0.45, gw * 0.6);
    lit = mix(lit, lit * 0.75 + vec3<f32>(0.06), cw * 0.35);
    let a = in.data.w;
    return vec4<f32>(linear_to_srgb(lit) * a, a);
}
