//! Off-screen rendering: any egui UI (the rig view, the surface view, a whole panel) rendered
//! to an RGBA image without a window, through the same egui_wgpu renderer and paint callbacks
//! as the app. Used by `dtras screenshot`, the benchmark and usable from tests.
//! Must not: pick views or run simulations (the caller does).

use super::RenderError;
use eframe::egui_wgpu::{self, wgpu, RenderState, WgpuSetup, WgpuSetupCreateNew};
use std::sync::Arc;
use std::time::Duration;

/// How long to wait for the GPU (a software rasteriser on two cores can be slow).
const WAIT: Duration = Duration::from_secs(30);

/// Set up the process environment for a headless wgpu instance: call it first thing in a
/// command that renders off-screen, before any thread is started (it sets an environment
/// variable, which is only sound while the process has one thread).
///
/// Why: Mesa's Vulkan device-select layer (`VK_LAYER_MESA_device_select`, an implicit layer
/// every Vulkan instance loads) asks the Wayland compositor which GPU drives the desktop
/// whenever the instance enables `VK_KHR_wayland_surface` — and wgpu always enables it. With
/// no Wayland session libwayland then prints "error: XDG_RUNTIME_DIR is invalid or not set in
/// the environment." on each adapter enumeration (twice per command). An off-screen renderer
/// has no display and picks its adapter itself ([`create_render_state`]), so the layer has
/// nothing to do: it is switched off with its documented variable `NODEVICE_SELECT=1`, unless
/// the user already set that or chose a device with `MESA_VK_DEVICE_SELECT`.
pub fn prepare_headless_environment() {
    if std::env::var_os("NODEVICE_SELECT").is_none()
        && std::env::var_os("MESA_VK_DEVICE_SELECT").is_none()
    {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

/// A headless wgpu render state with the renderer's resources registered.
///
/// Adapter choice: a CPU (software) adapter first, then discrete, then others; Vulkan before
/// GL. That is egui_kittest's order, so screenshots and snapshot tests use the same renderer.
/// `WGPU_BACKEND=gl|vulkan` restricts the backends.
pub fn create_render_state() -> Result<RenderState, RenderError> {
    let mut setup = WgpuSetupCreateNew::without_display_handle();
    setup
        .instance_descriptor
        .backends
        .remove(wgpu::Backends::BROWSER_WEBGPU);
    setup.native_adapter_selector = Some(Arc::new(|adapters, _surface| {
        let mut all: Vec<&wgpu::Adapter> = adapters.iter().collect();
        all.sort_by_key(|a| {
            let info = a.get_info();
            let device = match info.device_type {
                wgpu::DeviceType::Cpu => 0,
                wgpu::DeviceType::DiscreteGpu => 1,
                _ => 2,
            };
            let backend = match info.backend {
                wgpu::Backend::Metal => 0,
                wgpu::Backend::Vulkan => 1,
                wgpu::Backend::Dx12 => 2,
                wgpu::Backend::Gl => 4,
                _ => 6,
            };
            (device, backend)
        });
        all.first()
            .map(|a| (*a).clone())
            .ok_or_else(|| "no adapter found".to_owned())
    }));
    let setup = WgpuSetup::CreateNew(setup);
    let instance = pollster::block_on(setup.new_instance());
    let rs = pollster::block_on(RenderState::create(
        &egui_wgpu::WgpuConfiguration {
            wgpu_setup: setup,
            ..Default::default()
        },
        &instance,
        None,
        egui_wgpu::RendererOptions::PREDICTABLE,
    ))
    .map_err(|e| RenderError::NoAdapter {
        reason: e.to_string(),
    })?;
    super::register(&rs);
    Ok(rs)
}

/// Renders egui UIs to images, keeping one device and egui context across frames.
pub struct OffscreenRenderer {
    render_state: RenderState,
    ctx: egui::Context,
}

impl OffscreenRenderer {
    /// A renderer on a headless device (see [`create_render_state`]).
    ///
    /// The context draws the same picture for the same input every time: no animations, no
    /// blinking text cursor, no smooth scrolling (as egui_kittest sets it up).
    pub fn new() -> Result<Self, RenderError> {
        let ctx = egui::Context::default();
        ctx.all_styles_mut(|style| {
            style.visuals.text_cursor.blink = false;
            style.scroll_animation = egui::style::ScrollAnimation::none();
            style.animation_time = 0.0;
        });
        Ok(Self {
            render_state: create_render_state()?,
            ctx,
        })
    }

    /// The egui context (set the theme or fonts here).
    pub fn context(&self) -> &egui::Context {
        &self.ctx
    }

    /// The wgpu state (device, queue, egui renderer).
    pub fn render_state(&self) -> &RenderState {
        &self.render_state
    }

    /// The adapter in words, e.g. "llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu)".
    pub fn adapter_summary(&self) -> String {
        let i = self.render_state.adapter.get_info();
        format!("{} ({:?}, {:?})", i.name, i.backend, i.device_type)
    }

    /// Run `ui_fn` inside a frameless central panel for `passes` frames (≥ 1; layout settles
    /// after two) at `width`×`height` physical pixels and `pixels_per_point`, and return the
    /// last frame as an RGBA image.
    pub fn render(
        &mut self,
        width: u32,
        height: u32,
        pixels_per_point: f32,
        passes: usize,
        mut ui_fn: impl FnMut(&mut egui::Ui),
    ) -> Result<image::RgbaImage, RenderError> {
        self.render_root(width, height, pixels_per_point, passes, |ui| {
            egui::CentralPanel::default()
                .frame(egui::Frame::NONE.fill(ui.visuals().panel_fill))
                .show(ui, |ui| ui_fn(ui));
        })
    }

    /// [`Self::render`] without the central panel: `ui_fn` gets the frame's root `Ui`, as
    /// `eframe::App::ui` does (for a whole app with its own top, side and central panels).
    pub fn render_root(
        &mut self,
        width: u32,
        height: u32,
        pixels_per_point: f32,
        passes: usize,
        mut ui_fn: impl FnMut(&mut egui::Ui),
    ) -> Result<image::RgbaImage, RenderError> {
        let rs = &self.render_state;
        let max = rs.device.limits().max_texture_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(RenderError::BadSize { width, height, max });
        }
        let ppp = if pixels_per_point.is_finite() && pixels_per_point > 0.0 {
            pixels_per_point
        } else {
            1.0
        };
        let mut output = None;
        let mut pending_free = Vec::new();
        for _ in 0..passes.max(1) {
            let mut raw = egui::RawInput {
                screen_rect: Some(egui::Rect::from_min_size(
                    egui::Pos2::ZERO,
                    egui::vec2(width as f32 / ppp, height as f32 / ppp),
                )),
                ..Default::default()
            };
            if let Some(v) = raw.viewports.get_mut(&egui::ViewportId::ROOT) {
                v.native_pixels_per_point = Some(ppp);
            }
            let mut out = self.ctx.run_ui(raw, |ui| ui_fn(ui));
            // Every texture delta must reach the renderer, or epaint panics later.
            let mut renderer = rs.renderer.write();
            for (id, deltas) in out.textures_delta.set.drain() {
                for delta in &deltas {
                    renderer.update_texture(&rs.device, &rs.queue, id, delta);
                }
            }
            // Frees are applied after the frame that still draws with them.
            for id in out.textures_delta.free.drain() {
                pending_free.push(id);
            }
            drop(renderer);
            output = Some(out);
        }
        let Some(out) = output else {
            return Err(RenderError::Gpu {
                reason: "no frame produced".into(),
            });
        };
        let image = self.draw(width, height, ppp, &out);
        let mut renderer = rs.renderer.write();
        for id in &pending_free {
            renderer.free_texture(id);
        }
        image
    }

    fn draw(
        &self,
        width: u32,
        height: u32,
        ppp: f32,
        out: &egui::FullOutput,
    ) -> Result<image::RgbaImage, RenderError> {
        let rs = &self.render_state;
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [width, height],
            pixels_per_point: ppp,
        };
        let jobs = self.ctx.tessellate(out.shapes.clone(), ppp);
        let texture = rs.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("dtras offscreen frame"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: rs.target_format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let mut encoder = rs
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("dtras offscreen"),
            });
        let mut renderer = rs.renderer.write();
        let user = renderer.update_buffers(&rs.device, &rs.queue, &mut encoder, &jobs, &screen);
        {
            let mut pass = encoder
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("dtras offscreen egui"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: &view,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    ..Default::default()
                })
                .forget_lifetime();
            renderer.render(&mut pass, &jobs, &screen);
        }
        drop(renderer);

        // Copy to a mappable buffer, rows padded to wgpu's alignment.
        let unpadded = width as usize * 4;
        let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT as usize;
        let padded = unpadded.div_ceil(align) * align;
        let buffer = rs.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("dtras offscreen readback"),
            size: (padded * height as usize) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        encoder.copy_texture_to_buffer(
            texture.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &buffer,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded as u32),
                    rows_per_image: None,
                },
            },
            wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
        );
        let index = rs
            .queue
            .submit(user.into_iter().chain(std::iter::once(encoder.finish())));
        let slice = buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        rs.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(index),
                timeout: Some(WAIT),
            })
            .map_err(|e| RenderError::Gpu {
                reason: e.to_string(),
            })?;
        rx.recv_timeout(WAIT)
            .map_err(|e| RenderError::Gpu {
                reason: format!("readback never completed: {e}"),
            })?
            .map_err(|e| RenderError::Gpu {
                reason: e.to_string(),
            })?;
        let data = slice.get_mapped_range().map_err(|e| RenderError::Gpu {
            reason: e.to_string(),
        })?;
        let bgra = matches!(
            rs.target_format,
            wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
        );
        let mut pixels = Vec::with_capacity(unpadded * height as usize);
        for row in data.chunks_exact(padded) {
            for px in row[..unpadded].chunks_exact(4) {
                if bgra {
                    pixels.extend_from_slice(&[px[2], px[1], px[0], px[3]]);
                } else {
                    pixels.extend_from_slice(px);
                }
            }
        }
        drop(data);
        buffer.unmap();
        image::RgbaImage::from_raw(width, height, pixels).ok_or_else(|| RenderError::Gpu {
            reason: "readback size mismatch".into(),
        })
    }
}
