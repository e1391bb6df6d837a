//! The wgpu back end: the same frames drawn by a graphics adapter (a GPU, or Mesa's
//! lavapipe on the CPU), offscreen or into a window surface.

use crate::{
    COLOUR_FORMAT, Camera, LineVertex, Overlay, RenderError, RenderOptions, check_samples_and_size,
    line_lists,
};
use facecap_mesh::TriMesh;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Uniforms {
    view_proj: [[f32; 4]; 4],
    eye: [f32; 4],
    params: [f32; 4],
}

const SHADER: &str = r#"
struct Uniforms { view_proj: mat4x4<f32>, eye: vec4<f32>, params: vec4<f32> };
@group(0) @binding(0) var<uniform> u: Uniforms;

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) colour: vec3<f32>,
    @location(2) world: vec3<f32>,
};

@vertex
fn vs_mesh(@location(0) pos: vec3<f32>, @location(1) normal: vec3<f32>, @location(2) colour: vec3<f32>) -> VsOut {
    var o: VsOut;
    o.clip = u.view_proj * vec4<f32>(pos, 1.0);
    o.normal = normal;
    o.colour = colour;
    o.world = pos;
    return o;
}

@fragment
fn fs_mesh(i: VsOut, @builtin(front_facing) front: bool) -> @location(0) vec4<f32> {
    var n = normalize(i.normal);
    let v = normalize(u.eye.xyz - i.world);
    if (dot(n, v) < 0.0) { n = -n; }
    let l1 = normalize(v + vec3<f32>(0.3, 0.5, 0.0));
    let l2 = normalize(vec3<f32>(-0.6, 0.2, 0.4));
    let d = 0.75 * max(dot(n, l1), 0.0) + 0.25 * max(dot(n, l2), 0.0);
    let h = normalize(l1 + v);
    let s = 0.12 * pow(max(dot(n, h), 0.0), 32.0);
    let c = i.colour * (0.18 + 0.82 * d) + vec3<f32>(s);
    return vec4<f32>(c, 1.0);
}

struct LineOut { @builtin(position) clip: vec4<f32>, @location(0) colour: vec3<f32> };

@vertex
fn vs_line(@location(0) pos: vec3<f32>, @location(1) colour: vec3<f32>) -> LineOut {
    var o: LineOut;
    var c = u.view_proj * vec4<f32>(pos, 1.0);
    c.z = c.z - u.params.x * c.w;
    o.clip = c;
    o.colour = colour;
    return o;
}

@fragment
fn fs_line(i: LineOut) -> @location(0) vec4<f32> {
    return vec4<f32>(i.colour, 1.0);
}
"#;

const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
struct GpuMesh {
    positions: wgpu::Buffer,
    normals: wgpu::Buffer,
    colours: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
    triangles: Vec<[u32; 3]>,
    edges: Vec<(u32, u32)>,
    current: Vec<[f32; 3]>,
}

/// The renderer: device, pipelines, the current mesh and an offscreen target.
pub(crate) struct GpuRenderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    mesh_pipeline: wgpu::RenderPipeline,
    wire_pipeline: wgpu::RenderPipeline,
    overlay_pipeline: wgpu::RenderPipeline,
    uniforms: wgpu::Buffer,
    wire_uniforms: wgpu::Buffer,
    overlay_uniforms: wgpu::Buffer,
    bind: wgpu::BindGroup,
    wire_bind: wgpu::BindGroup,
    overlay_bind: wgpu::BindGroup,
    mesh: Option<GpuMesh>,
    width: u32,
    height: u32,
    msaa: wgpu::TextureView,
    samples: u32,
    format: wgpu::TextureFormat,
    depth: wgpu::TextureView,
    target: Target,
    adapter_info: String,
}

/// Where frames go: a texture read back to the CPU, or a window surface.
enum Target {
    Offscreen(OffscreenTarget),
    Surface {
        surface: wgpu::Surface<'static>,
        config: wgpu::SurfaceConfiguration,
    },
}

/// The single-sampled colour texture of offscreen frames and its read-back buffer.
struct OffscreenTarget {
    resolve: wgpu::Texture,
    readback: wgpu::Buffer,
    padded_row: u32,
}

impl OffscreenTarget {
    fn new(device: &wgpu::Device, width: u32, height: u32) -> OffscreenTarget {
        let resolve = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("resolve"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: COLOUR_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let padded_row = (width * 4).div_ceil(256) * 256;
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: padded_row as u64 * height as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        OffscreenTarget {
            resolve,
            readback,
            padded_row,
        }
    }
}

/// The multisampled colour and the depth attachments of a frame size.
fn attachments(
    device: &wgpu::Device,
    format: wgpu::TextureFormat,
    samples: u32,
    width: u32,
    height: u32,
) -> (wgpu::TextureView, wgpu::TextureView) {
    let tex = |label, format, usage| {
        device
            .create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width,
                    height,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
            .create_view(&Default::default())
    };
    (
        tex("msaa", format, wgpu::TextureUsages::RENDER_ATTACHMENT),
        tex(
            "depth",
            DEPTH_FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        ),
    )
}

/// A wgpu instance on the Vulkan backend (options from the `WGPU_*` environment
/// variables), as the renderer uses; create window surfaces with it for
/// [`crate::Renderer::new_for_surface`].
pub fn vulkan_instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
    desc.backends = wgpu::Backends::VULKAN;
    wgpu::Instance::new(desc)
}

/// The Vulkan adapter wgpu would use, when it is a hardware one (a GPU): its name;
/// `None` with no adapter or with a software one (Mesa's lavapipe). A window chooses its
/// renderer by this: egui's wgpu pipeline is slow on lavapipe (BENCHMARKS.md), its OpenGL
/// one on Mesa's llvmpipe is not.
pub fn hardware_adapter() -> Option<String> {
    let instance = vulkan_instance();
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: None,
        apply_limit_buckets: false,
    }))
    .ok()?;
    let info = adapter.get_info();
    (info.device_type != wgpu::DeviceType::Cpu).then_some(info.name)
}

fn request_device(
    instance: &wgpu::Instance,
    surface: Option<&wgpu::Surface<'_>>,
) -> Result<(wgpu::Device, wgpu::Queue, String), RenderError> {
    request_device_for(instance, surface).map(|(d, q, i, _)| (d, q, i))
}

fn request_device_for(
    instance: &wgpu::Instance,
    surface: Option<&wgpu::Surface<'_>>,
) -> Result<(wgpu::Device, wgpu::Queue, String, wgpu::Adapter), RenderError> {
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: surface,
        apply_limit_buckets: false,
    }))
    .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
    let info = adapter.get_info();
    let adapter_info = format!("{} ({:?}, {:?})", info.name, info.device_type, info.backend);
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("facecap-render"),
        required_features: wgpu::Features::empty(),
        required_limits: adapter.limits(),
        ..Default::default()
    }))
    .map_err(|e| RenderError::Device(e.to_string()))?;
    Ok((device, queue, adapter_info, adapter))
}

impl GpuRenderer {
    /// A headless renderer with a chosen multisample count (1 or 4; 1 is several times
    /// faster on the CPU rasteriser).
    pub fn new_offscreen_with_samples(
        width: u32,
        height: u32,
        samples: u32,
    ) -> Result<GpuRenderer, RenderError> {
        check_samples_and_size(samples, width, height)?;
        let instance = vulkan_instance();
        let (device, queue, adapter_info) = request_device(&instance, None)?;
        let target = Target::Offscreen(OffscreenTarget::new(&device, width, height));
        Ok(Self::build(
            device,
            queue,
            adapter_info,
            COLOUR_FORMAT,
            samples,
            width,
            height,
            target,
        ))
    }

    /// The window renderer of [`crate::Renderer::new_for_surface`].
    pub fn new_for_surface(
        instance: &wgpu::Instance,
        surface: wgpu::Surface<'static>,
        width: u32,
        height: u32,
        samples: u32,
    ) -> Result<GpuRenderer, RenderError> {
        check_samples_and_size(samples, width, height)?;
        let (device, queue, adapter_info, adapter) = request_device_for(instance, Some(&surface))?;
        let caps = surface.get_capabilities(&adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| f.is_srgb())
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| {
                RenderError::Surface(format!(
                    "the surface offers no colour format on {adapter_info}"
                ))
            })?;
        let alpha_mode = caps
            .alpha_modes
            .first()
            .copied()
            .unwrap_or(wgpu::CompositeAlphaMode::Auto);
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            width,
            height,
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode,
            view_formats: vec![],
            color_space: Default::default(),
        };
        surface.configure(&device, &config);
        Ok(Self::build(
            device,
            queue,
            adapter_info,
            format,
            samples,
            width,
            height,
            Target::Surface { surface, config },
        ))
    }

    #[allow(clippy::too_many_arguments)]
    fn build(
        device: wgpu::Device,
        queue: wgpu::Queue,
        adapter_info: String,
        format: wgpu::TextureFormat,
        samples: u32,
        width: u32,
        height: u32,
        target: Target,
    ) -> GpuRenderer {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("facecap shader"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let bgl = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: None,
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: None,
            bind_group_layouts: &[Some(&bgl)],
            immediate_size: 0,
        });
        let v3 = |loc| wgpu::VertexBufferLayout {
            array_stride: 12,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: Box::leak(Box::new([wgpu::VertexAttribute {
                format: wgpu::VertexFormat::Float32x3,
                offset: 0,
                shader_location: loc,
            }])),
        };
        let depth_state = |compare, write| wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(write),
            depth_compare: Some(compare),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        };
        let colour_targets = [Some(wgpu::ColorTargetState {
            format,
            blend: None,
            write_mask: wgpu::ColorWrites::ALL,
        })];
        let ms = wgpu::MultisampleState {
            count: samples,
            ..Default::default()
        };
        let mesh_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("mesh"),
            layout: Some(&layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_mesh"),
                buffers: &[Some(v3(0)), Some(v3(1)), Some(v3(2))],
                compilation_options: Default::default(),
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                cull_mode: None,
                ..Default::default()
            },
            depth_stencil: Some(depth_state(wgpu::CompareFunction::Less, true)),
            multisample: ms,
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_mesh"),
                targets: &colour_targets,
                compilation_options: Default::default(),
            }),
            multiview_mask: None,
            cache: None,
        });
        let line_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<LineVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &[
                wgpu::VertexAttribute {
                    format: wgpu::VertexFormat::Float32x3,
                    offset: 0,
                    shader_location: 0,
                },
                wgpu::VertexAttribute {
                    format: wgpu::VertexFormat::Float32x3,
                    offset: 12,
                    shader_location: 1,
                },
            ],
        };
        let line_layout = Some(line_layout);
        let line_pipeline = |label, compare, write| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some("vs_line"),
                    buffers: std::slice::from_ref(&line_layout),
                    compilation_options: Default::default(),
                },
                primitive: wgpu::PrimitiveState {
                    topology: wgpu::PrimitiveTopology::LineList,
                    ..Default::default()
                },
                depth_stencil: Some(depth_state(compare, write)),
                multisample: ms,
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some("fs_line"),
                    targets: &colour_targets,
                    compilation_options: Default::default(),
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let wire_pipeline = line_pipeline("wire", wgpu::CompareFunction::LessEqual, false);
        let overlay_pipeline = line_pipeline("overlay", wgpu::CompareFunction::Always, false);
        let ubuf = |label| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: std::mem::size_of::<Uniforms>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let uniforms = ubuf("uniforms");
        let wire_uniforms = ubuf("wire uniforms");
        let overlay_uniforms = ubuf("overlay uniforms");
        let bg = |b: &wgpu::Buffer| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: None,
                layout: &bgl,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: b.as_entire_binding(),
                }],
            })
        };
        let bind = bg(&uniforms);
        let wire_bind = bg(&wire_uniforms);
        let overlay_bind = bg(&overlay_uniforms);

        let (msaa, depth) = attachments(&device, format, samples, width, height);
        GpuRenderer {
            device,
            queue,
            mesh_pipeline,
            wire_pipeline,
            overlay_pipeline,
            uniforms,
            wire_uniforms,
            overlay_uniforms,
            bind,
            wire_bind,
            overlay_bind,
            mesh: None,
            width,
            height,
            msaa,
            samples,
            format,
            depth,
            target,
            adapter_info,
        }
    }

    /// The adapter in use, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Cpu, Vulkan)`.
    pub fn adapter_info(&self) -> &str {
        &self.adapter_info
    }

    /// Frame size.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Uploads a mesh (topology, per-part colours, positions and normals).
    pub fn set_mesh(&mut self, mesh: &TriMesh) {
        let colours = crate::vertex_colours(mesh);
        let make = |label, data: &[u8], usage| {
            let b = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (data.len() as u64).max(16).div_ceil(4) * 4,
                usage: usage | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.queue.write_buffer(&b, 0, data);
            b
        };
        let pos = mesh.positions_f32();
        let normals = mesh.normals_f32();
        let idx = mesh.indices_flat();
        let vertices = |label, data: &[u8]| make(label, data, wgpu::BufferUsages::VERTEX);
        let positions = vertices("positions", bytemuck::cast_slice(&pos));
        let normals = vertices("normals", bytemuck::cast_slice(&normals));
        let colours = vertices("colours", bytemuck::cast_slice(&colours));
        let indices = make(
            "indices",
            bytemuck::cast_slice(&idx),
            wgpu::BufferUsages::INDEX,
        );
        self.mesh = Some(GpuMesh {
            positions,
            normals,
            colours,
            indices,
            index_count: idx.len() as u32,
            triangles: mesh.triangles.clone(),
            edges: mesh.edges(),
            current: pos,
        });
    }

    /// Replaces the vertex positions of the current mesh (same vertex count), recomputing
    /// the normals.
    pub fn set_positions(&mut self, positions: &[[f32; 3]]) -> Result<(), RenderError> {
        let Some(m) = self.mesh.as_mut() else {
            return Err(RenderError::Invalid("set_positions before set_mesh".into()));
        };
        crate::check_vertex_count(positions.len(), m.current.len())?;
        m.current.copy_from_slice(positions);
        let normals = crate::vertex_normals_f32(positions, &m.triangles);
        self.queue
            .write_buffer(&m.positions, 0, bytemuck::cast_slice(positions));
        self.queue
            .write_buffer(&m.normals, 0, bytemuck::cast_slice(&normals));
        Ok(())
    }

    /// The current vertex positions.
    pub fn positions(&self) -> Option<&[[f32; 3]]> {
        self.mesh.as_ref().map(|m| &m.current[..])
    }

    fn write_uniforms(&self, buf: &wgpu::Buffer, camera: &Camera, depth_offset: f32) {
        let vp = camera.view_projection_f32(self.width as f64 / self.height as f64);
        let u = Uniforms {
            view_proj: vp.to_cols_array_2d(),
            eye: camera.eye_f32().extend(1.0).to_array(),
            params: [depth_offset, 0.0, 0.0, 0.0],
        };
        self.queue.write_buffer(buf, 0, bytemuck::bytes_of(&u));
    }

    fn line_buffer(&self, verts: &[LineVertex]) -> Option<wgpu::Buffer> {
        if verts.is_empty() {
            return None;
        }
        let b = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("lines"),
            size: std::mem::size_of_val(verts) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        self.queue.write_buffer(&b, 0, bytemuck::cast_slice(verts));
        Some(b)
    }

    /// Renders one frame and reads it back as an RGBA image (sRGB). Only for offscreen
    /// renderers; a window renderer draws with [`Renderer::present`].
    pub fn render(
        &mut self,
        camera: &Camera,
        options: &RenderOptions,
        overlay: &Overlay,
    ) -> Result<image::RgbaImage, RenderError> {
        let Target::Offscreen(off) = &self.target else {
            return Err(RenderError::Invalid(
                "render() reads frames back from an offscreen renderer; this one draws to a window surface (use present())".into(),
            ));
        };
        let resolve_view = off.resolve.create_view(&Default::default());
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        self.encode_frame(&mut enc, &resolve_view, camera, options, overlay);
        self.finish_readback(enc)
    }

    /// Draws one frame into the window surface and presents it. Returns `Ok(false)` when
    /// no frame could be drawn this time (window hidden, or the surface was outdated and
    /// has been reconfigured): try again on the next redraw.
    pub fn present(
        &mut self,
        camera: &Camera,
        options: &RenderOptions,
        overlay: &Overlay,
    ) -> Result<bool, RenderError> {
        let Target::Surface { surface, config } = &self.target else {
            return Err(RenderError::Invalid(
                "present() needs a window renderer (Renderer::new_for_surface)".into(),
            ));
        };
        let frame = match surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t)
            | wgpu::CurrentSurfaceTexture::Suboptimal(t) => t,
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => {
                return Ok(false);
            }
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                surface.configure(&self.device, config);
                return Ok(false);
            }
            other => {
                return Err(RenderError::Surface(format!(
                    "cannot get the next frame: {other:?}"
                )));
            }
        };
        let view = frame.texture.create_view(&Default::default());
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        self.encode_frame(&mut enc, &view, camera, options, overlay);
        self.queue.submit([enc.finish()]);
        self.queue.present(frame);
        Ok(true)
    }

    /// Changes the frame size (the window's new inner size): re-creates the attachments
    /// and reconfigures the surface, or the read-back buffers of an offscreen renderer.
    pub fn resize(&mut self, width: u32, height: u32) -> Result<(), RenderError> {
        check_samples_and_size(self.samples, width, height)?;
        if (width, height) == (self.width, self.height) {
            return Ok(());
        }
        let (msaa, depth) = attachments(&self.device, self.format, self.samples, width, height);
        self.msaa = msaa;
        self.depth = depth;
        match &mut self.target {
            Target::Offscreen(off) => *off = OffscreenTarget::new(&self.device, width, height),
            Target::Surface { surface, config } => {
                config.width = width;
                config.height = height;
                surface.configure(&self.device, config);
            }
        }
        self.width = width;
        self.height = height;
        Ok(())
    }

    /// The colour format drawn in ([`COLOUR_FORMAT`] offscreen; the surface's for a window).
    pub fn format(&self) -> wgpu::TextureFormat {
        self.format
    }

    /// Records the frame's render pass (mesh, wireframe, overlay) into `enc`, drawing
    /// into `colour` (resolving the multisampled attachment into it). Shared by the
    /// offscreen and the window paths.
    fn encode_frame(
        &self,
        enc: &mut wgpu::CommandEncoder,
        colour: &wgpu::TextureView,
        camera: &Camera,
        options: &RenderOptions,
        overlay: &Overlay,
    ) {
        self.write_uniforms(&self.uniforms, camera, 0.0);
        self.write_uniforms(&self.wire_uniforms, camera, 2e-5);
        self.write_uniforms(&self.overlay_uniforms, camera, 0.0);
        let (wire, over) = line_lists(
            self.mesh.as_ref().map(|m| (&m.current[..], &m.edges[..])),
            camera,
            options,
            overlay,
        );
        let wire_buf = self.line_buffer(&wire);
        let over_buf = self.line_buffer(&over);

        let resolve_view = colour;
        {
            let bgc = options.background;
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("frame"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: if self.samples > 1 {
                        &self.msaa
                    } else {
                        resolve_view
                    },
                    depth_slice: None,
                    resolve_target: (self.samples > 1).then_some(resolve_view),
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color {
                            r: bgc[0] as f64,
                            g: bgc[1] as f64,
                            b: bgc[2] as f64,
                            a: bgc[3] as f64,
                        }),
                        store: if self.samples > 1 {
                            wgpu::StoreOp::Discard
                        } else {
                            wgpu::StoreOp::Store
                        },
                    },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &self.depth,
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
            if let Some(m) = &self.mesh {
                pass.set_pipeline(&self.mesh_pipeline);
                pass.set_bind_group(0, &self.bind, &[]);
                pass.set_vertex_buffer(0, m.positions.slice(..));
                pass.set_vertex_buffer(1, m.normals.slice(..));
                pass.set_vertex_buffer(2, m.colours.slice(..));
                pass.set_index_buffer(m.indices.slice(..), wgpu::IndexFormat::Uint32);
                pass.draw_indexed(0..m.index_count, 0, 0..1);
            }
            if let Some(b) = &wire_buf {
                pass.set_pipeline(&self.wire_pipeline);
                pass.set_bind_group(0, &self.wire_bind, &[]);
                pass.set_vertex_buffer(0, b.slice(..));
                pass.draw(0..wire.len() as u32, 0..1);
            }
            if let Some(b) = &over_buf {
                pass.set_pipeline(&self.overlay_pipeline);
                pass.set_bind_group(0, &self.overlay_bind, &[]);
                pass.set_vertex_buffer(0, b.slice(..));
                pass.draw(0..over.len() as u32, 0..1);
            }
        }
    }

    /// Copies the offscreen frame to the read-back buffer, submits and maps it.
    fn finish_readback(
        &self,
        mut enc: wgpu::CommandEncoder,
    ) -> Result<image::RgbaImage, RenderError> {
        let Target::Offscreen(off) = &self.target else {
            return Err(RenderError::Invalid("no offscreen target".into()));
        };
        enc.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &off.resolve,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &off.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(off.padded_row),
                    rows_per_image: Some(self.height),
                },
            },
            wgpu::Extent3d {
                width: self.width,
                height: self.height,
                depth_or_array_layers: 1,
            },
        );
        self.queue.submit([enc.finish()]);
        let slice = off.readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: None,
                timeout: None,
            })
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        rx.recv()
            .map_err(|e| RenderError::Readback(e.to_string()))?
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        let mut img = image::RgbaImage::new(self.width, self.height);
        {
            let data = slice
                .get_mapped_range()
                .map_err(|e| RenderError::Readback(e.to_string()))?;
            let row = (self.width * 4) as usize;
            for (y, out) in img.chunks_exact_mut(row).enumerate() {
                let start = y * off.padded_row as usize;
                out.copy_from_slice(&data[start..start + row]);
            }
        }
        off.readback.unmap();
        Ok(img)
    }
}
