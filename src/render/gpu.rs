//! The GPU half of both views: pipelines, per-view colour + depth targets and the egui paint
//! callback. egui's render pass has no depth attachment, so [`CallbackTrait::prepare`] draws
//! the scene into our own multisampled colour + depth targets with the encoder egui passes in,
//! and [`CallbackTrait::paint`] blits the resolved texture into the callback rectangle.
//! Must not: build meshes or handle input.

use super::camera::OrbitCamera;
use super::mesh::{Mesh, Vertex};
use eframe::egui_wgpu::{self, wgpu, CallbackResources, CallbackTrait, RenderState};
use std::collections::HashMap;
use std::ops::Range;

const RIG_WGSL: &str = include_str!("../../shaders/rig.wgsl");
const SURFACE_WGSL: &str = include_str!("../../shaders/surface.wgsl");
const BLIT_WGSL: &str = include_str!("../../shaders/blit.wgsl");

/// Our own colour target: plain RGBA8, holding sRGB-encoded premultiplied colour.
const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Most views kept alive at once (older ones are dropped when exceeded).
const MAX_VIEWS: usize = 16;

/// Per-view uniforms, shared by the scene and blit shaders (`Globals` in the WGSL files).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct Globals {
    view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    light_dir: [f32; 4],
    bg_top: [f32; 4],
    bg_bottom: [f32; 4],
    params: [f32; 4],
}

/// Which pipeline a batch of triangles uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Pipeline {
    /// Rig shader, depth written.
    Opaque,
    /// Rig shader, blended, depth tested but not written.
    Translucent,
    /// Surface shader (colour by height), depth written.
    Surface,
}

/// Everything one view draws in one frame: plain values, built on the UI thread.
pub(crate) struct SceneFrame {
    id: egui::Id,
    rect: egui::Rect,
    globals: Globals,
    vertices: Vec<Vertex>,
    batches: Vec<(Pipeline, Range<u32>)>,
}

impl SceneFrame {
    /// An empty frame for the view `id` filling `rect`, seen through `camera`, over a vertical
    /// gradient from `bg_top` to `bg_bottom` (sRGB).
    pub(crate) fn new(
        id: egui::Id,
        rect: egui::Rect,
        camera: &OrbitCamera,
        bg_top: egui::Color32,
        bg_bottom: egui::Color32,
    ) -> Self {
        let aspect = rect.width() / rect.height().max(1.0);
        let m = camera.view_proj(aspect);
        let mut view_proj = [[0.0f32; 4]; 4];
        for (c, col) in view_proj.iter_mut().enumerate() {
            for (r, v) in col.iter_mut().enumerate() {
                *v = m[(r, c)];
            }
        }
        let e = camera.eye();
        // Key light from the upper front-left of the camera.
        let az = camera.azimuth_rad - 0.7;
        let light = [az.cos() * 0.6, az.sin() * 0.6, 0.8, 0.0];
        let c = |c: egui::Color32| {
            [
                f32::from(c.r()) / 255.0,
                f32::from(c.g()) / 255.0,
                f32::from(c.b()) / 255.0,
                1.0,
            ]
        };
        Self {
            id,
            rect,
            globals: Globals {
                view_proj,
                eye: [e[0], e[1], e[2], 1.0],
                light_dir: light,
                bg_top: c(bg_top),
                bg_bottom: c(bg_bottom),
                params: [0.0; 4],
            },
            vertices: Vec::new(),
            batches: Vec::new(),
        }
    }

    /// Add triangles drawn with `pipeline`.
    pub(crate) fn push(&mut self, pipeline: Pipeline, vertices: &[Vertex]) {
        if vertices.is_empty() {
            return;
        }
        let start = self.vertices.len() as u32;
        self.vertices.extend_from_slice(vertices);
        self.batches
            .push((pipeline, start..self.vertices.len() as u32));
    }

    /// Add a mesh: its opaque part with the rig shader, then its translucent part.
    pub(crate) fn push_mesh(&mut self, mesh: &Mesh) {
        self.push(Pipeline::Opaque, &mesh.opaque);
        self.push(Pipeline::Translucent, &mesh.translucent);
    }

    /// The egui shape that draws this frame (a paint callback over `rect`).
    pub(crate) fn into_shape(self) -> egui::Shape {
        let rect = self.rect;
        egui::Shape::Callback(egui_wgpu::Callback::new_paint_callback(
            rect,
            SceneCallback(self),
        ))
    }
}

/// Register the renderer's GPU resources once (e.g. in `App::new` from
/// `cc.wgpu_render_state`). Without it the views paint a notice instead of the 3D scene.
/// Assumes egui's own pass is not multisampled (eframe's default `multisampling: 0`); use
/// [`register_with_egui_msaa`] otherwise.
pub fn register(render_state: &RenderState) {
    register_with_egui_msaa(render_state, 1);
}

/// [`register`] for an egui render pass with `egui_msaa_samples` samples per pixel (eframe's
/// `NativeOptions::multisampling`; 0 and 1 both mean none). The 3D scene has its own MSAA
/// either way; this only matches the blit pipeline to egui's pass.
pub fn register_with_egui_msaa(render_state: &RenderState, egui_msaa_samples: u16) {
    let res = SceneResources::new(
        &render_state.device,
        &render_state.adapter,
        render_state.target_format,
        u32::from(egui_msaa_samples.max(1)),
    );
    render_state.renderer.write().callback_resources.insert(res);
}

struct ViewTargets {
    size: [u32; 2],
    msaa: Option<wgpu::TextureView>,
    resolved: wgpu::TextureView,
    depth: wgpu::TextureView,
    globals: wgpu::Buffer,
    globals_bg: wgpu::BindGroup,
    blit_bg: wgpu::BindGroup,
    vertices: Option<wgpu::Buffer>,
}

struct SceneResources {
    opaque: wgpu::RenderPipeline,
    translucent: wgpu::RenderPipeline,
    surface: wgpu::RenderPipeline,
    blit: wgpu::RenderPipeline,
    globals_layout: wgpu::BindGroupLayout,
    blit_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    sample_count: u32,
    views: HashMap<egui::Id, ViewTargets>,
}

impl SceneResources {
    fn new(
        device: &wgpu::Device,
        adapter: &wgpu::Adapter,
        target: wgpu::TextureFormat,
        egui_samples: u32,
    ) -> Self {
        // 4× MSAA where both formats allow it, otherwise none.
        let ok = |f: wgpu::TextureFormat| {
            adapter
                .get_texture_format_features(f)
                .flags
                .sample_count_supported(4)
        };
        let sample_count = if ok(COLOR_FORMAT) && ok(DEPTH_FORMAT) {
            4
        } else {
            1
        };

        let shader = |label: &str, src: &str| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(src.into()),
            })
        };
        let rig = shader("dtras rig.wgsl", RIG_WGSL);
        let surface = shader("dtras surface.wgsl", SURFACE_WGSL);
        let blit = shader("dtras blit.wgsl", BLIT_WGSL);

        let uniform_entry = |binding: u32, vis: wgpu::ShaderStages| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: vis,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<Globals>() as u64),
            },
            count: None,
        };
        let globals_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dtras scene globals"),
            entries: &[uniform_entry(
                0,
                wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
            )],
        });
        let blit_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("dtras blit"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
                uniform_entry(2, wgpu::ShaderStages::FRAGMENT),
            ],
        });
        let scene_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("dtras scene"),
            bind_group_layouts: &[Some(&globals_layout)],
            immediate_size: 0,
        });
        let blit_pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("dtras blit"),
            bind_group_layouts: &[Some(&blit_layout)],
            immediate_size: 0,
        });

        const ATTRS: [wgpu::VertexAttribute; 3] =
            wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x4];
        let vertex_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &ATTRS,
        };
        let premultiplied = wgpu::BlendState {
            color: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::One,
                dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                operation: wgpu::BlendOperation::Add,
            },
            alpha: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::One,
                dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                operation: wgpu::BlendOperation::Add,
            },
        };
        let scene_pipeline = |label: &str,
                              module: &wgpu::ShaderModule,
                              depth_write: bool,
                              blend: Option<wgpu::BlendState>,
                              cull: Option<wgpu::Face>| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&scene_layout),
                vertex: wgpu::VertexState {
                    module,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &[Some(vertex_layout.clone())],
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::TriangleList,
                    front_face: wgpu::FrontFace::Ccw,
                    cull_mode: cull,
                    ..Default::default()
                },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(depth_write),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState {
                    count: sample_count,
                    mask: !0,
                    alpha_to_coverage_enabled: false,
                },
                fragment: Some(wgpu::FragmentState {
                    module,
                    entry_point: Some("fs_main"),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState {
                        format: COLOR_FORMAT,
                        blend,
                        write_mask: wgpu::ColorWrites::ALL,
                    })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let opaque = scene_pipeline("dtras rig opaque", &rig, true, None, None);
        let translucent = scene_pipeline(
            "dtras rig translucent",
            &rig,
            false,
            Some(premultiplied),
            Some(wgpu::Face::Back),
        );
        let surface = scene_pipeline("dtras surface", &surface, true, None, None);

        let blit_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("dtras blit"),
            layout: Some(&blit_pipeline_layout),
            vertex: wgpu::VertexState {
                module: &blit,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState {
                count: egui_samples,
                ..Default::default()
            },
            fragment: Some(wgpu::FragmentState {
                module: &blit,
                entry_point: Some(if target.is_srgb() {
                    "fs_main_srgb"
                } else {
                    "fs_main"
                }),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: target,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("dtras blit"),
            mag_filter: wgpu::FilterMode::Nearest,
            min_filter: wgpu::FilterMode::Nearest,
            ..Default::default()
        });
        Self {
            opaque,
            translucent,
            surface,
            blit: blit_pipeline,
            globals_layout,
            blit_layout,
            sampler,
            sample_count,
            views: HashMap::new(),
        }
    }

    fn targets(&mut self, device: &wgpu::Device, id: egui::Id, size: [u32; 2]) -> &mut ViewTargets {
        let stale = self.views.get(&id).is_none_or(|v| v.size != size);
        if stale {
            if self.views.len() >= MAX_VIEWS && !self.views.contains_key(&id) {
                self.views.clear();
            }
            let t = self.create_targets(device, size);
            self.views.insert(id, t);
        }
        self.views
            .get_mut(&id)
            .expect("inserted just above when missing")
    }

    fn create_targets(&self, device: &wgpu::Device, size: [u32; 2]) -> ViewTargets {
        let extent = wgpu::Extent3d {
            width: size[0],
            height: size[1],
            depth_or_array_layers: 1,
        };
        let tex = |label: &str, format, samples, usage| {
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
                .create_view(&wgpu::TextureViewDescriptor::default())
        };
        let resolved = tex(
            "dtras scene colour",
            COLOR_FORMAT,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let msaa = (self.sample_count > 1).then(|| {
            tex(
                "dtras scene colour msaa",
                COLOR_FORMAT,
                self.sample_count,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            )
        });
        let depth = tex(
            "dtras scene depth",
            DEPTH_FORMAT,
            self.sample_count,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dtras scene globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let globals_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dtras scene globals"),
            layout: &self.globals_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        let blit_bg = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("dtras blit"),
            layout: &self.blit_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&resolved),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.sampler),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: globals.as_entire_binding(),
                },
            ],
        });
        ViewTargets {
            size,
            msaa,
            resolved,
            depth,
            globals,
            globals_bg,
            blit_bg,
            vertices: None,
        }
    }
}

struct SceneCallback(SceneFrame);

/// The callback rectangle in whole pixels, exactly as egui_wgpu sets the viewport for `paint`.
fn viewport_px(rect: egui::Rect, pixels_per_point: f32, screen_px: [u32; 2]) -> [u32; 2] {
    let v = egui::epaint::ViewportInPixels::from_points(&rect, pixels_per_point, screen_px);
    [v.width_px.max(0) as u32, v.height_px.max(0) as u32]
}

impl CallbackTrait for SceneCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        screen: &egui_wgpu::ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(res) = resources.get_mut::<SceneResources>() else {
            return Vec::new();
        };
        let f = &self.0;
        let size = viewport_px(f.rect, screen.pixels_per_point, screen.size_in_pixels);
        let max = device.limits().max_texture_dimension_2d;
        if size[0] == 0 || size[1] == 0 || size[0] > max || size[1] > max {
            return Vec::new();
        }
        let sample_count = res.sample_count;
        let (opaque, translucent, surface) = (
            res.opaque.clone(),
            res.translucent.clone(),
            res.surface.clone(),
        );
        let t = res.targets(device, f.id, size);
        queue.write_buffer(&t.globals, 0, bytemuck::bytes_of(&f.globals));
        let bytes: &[u8] = bytemuck::cast_slice(&f.vertices);
        let need = (bytes.len() as u64).max(64);
        if t.vertices.as_ref().is_none_or(|b| b.size() < need) {
            t.vertices = Some(device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("dtras scene vertices"),
                size: need.next_power_of_two(),
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
        }
        let Some(vbuf) = t.vertices.as_ref() else {
            return Vec::new();
        };
        if !bytes.is_empty() {
            queue.write_buffer(vbuf, 0, bytes);
        }
        let (view, resolve) = match &t.msaa {
            Some(m) if sample_count > 1 => (m, Some(&t.resolved)),
            _ => (&t.resolved, None),
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("dtras scene"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: resolve,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &t.depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Discard,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &t.globals_bg, &[]);
        pass.set_vertex_buffer(0, vbuf.slice(..));
        // Opaque and surface batches first, translucent ones last (over the depth they left).
        for pass_translucent in [false, true] {
            for (kind, range) in &f.batches {
                let pipeline = match (kind, pass_translucent) {
                    (Pipeline::Opaque, false) => &opaque,
                    (Pipeline::Surface, false) => &surface,
                    (Pipeline::Translucent, true) => &translucent,
                    _ => continue,
                };
                pass.set_pipeline(pipeline);
                pass.draw(range.clone(), 0..1);
            }
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        render_pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        let Some(res) = resources.get::<SceneResources>() else {
            return;
        };
        let Some(t) = res.views.get(&self.0.id) else {
            return;
        };
        render_pass.set_pipeline(&res.blit);
        render_pass.set_bind_group(0, &t.blit_bg, &[]);
        render_pass.draw(0..3, 0..1);
    }
}
