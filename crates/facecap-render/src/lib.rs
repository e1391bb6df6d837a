//! The renderer of facecap puppets, with two back ends behind one [`Renderer`]: wgpu on a
//! graphics adapter (a GPU, or Mesa's lavapipe with no GPU and no display; `gpu.rs`) and
//! the deterministic CPU rasterizer of `facecap-raster` (`cpu.rs`), which needs no
//! graphics driver at all. [`Renderer::offscreen`] with [`BackendChoice::Auto`] (what
//! [`Renderer::new_offscreen`] does) takes the adapter when one exists and otherwise the
//! CPU, and [`Renderer::fallback_reason`] says why it fell back. The CPU back end follows
//! the wgpu pipeline step by step (the same f32 matrices, the standard 4x multisample
//! pattern, the same fragment shader, sRGB output), so the two give the same frames to a
//! fraction of a level (`tests/backends.rs` holds them to under 2/255 mean difference and
//! under 1% of the pixels over 16/255; measured 0.03-0.04/255 and 0.01-0.03%).
//!
//! It draws a [`TriMesh`] smooth-shaded (two-sided Lambert and Blinn lighting from two
//! lights), each part in its material's diffuse colour, optionally with its wireframe,
//! plus an overlay of landmark markers (small crosses facing the camera) and polylines
//! (the eyebrow lines the thesis drew). Cameras: the presets [`Camera::frontal`] and
//! [`Camera::near_profile`] (the views of the thesis's Figures 12.5 and 12.6) and a free
//! orbit ([`Camera::orbit`]).
//!
//! Vertex positions can be replaced every frame ([`Renderer::set_positions`]); normals are
//! recomputed on the CPU (area-weighted) from the new positions.
//!
//! Two targets share the same pipelines and draw code: offscreen frames read back as
//! images ([`Renderer::new_offscreen`], [`Renderer::render`]; both back ends) and a
//! window surface (wgpu only: [`Renderer::new_for_surface`] with a surface made by
//! [`vulkan_instance`];
//! [`Renderer::present`] draws and shows a frame, [`Renderer::resize`] follows the
//! window). The [`playback`] module holds the viewer's state machine (pause, step, loop,
//! camera presets and orbit), free of any window library.
//!
//! ```no_run
//! use facecap_mesh::TriMesh;
//! use facecap_render::{Camera, Overlay, Renderer, RenderOptions};
//!
//! let mesh = TriMesh::load_obj("head.obj").unwrap();
//! let mut r = Renderer::new_offscreen(640, 480).unwrap();
//! r.set_mesh(&mesh);
//! let bb = mesh.bounding_box().unwrap();
//! let cam = Camera::frontal(bb.center(), 0.5 * bb.diagonal());
//! let img = r.render(&cam, &RenderOptions::default(), &Overlay::default()).unwrap();
//! img.save("frame.png").unwrap();
//! ```

mod cpu;
mod gpu;
pub mod playback;

use facecap_mesh::TriMesh;
use nalgebra::{Matrix4, Point3, Vector3};

/// What can go wrong rendering.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No usable adapter for the wgpu back end (on a machine without GPU: install Mesa's
    /// lavapipe, e.g. `apt-get install mesa-vulkan-drivers libvulkan1`, or use the CPU back
    /// end).
    #[error(
        "no graphics adapter: {0} (without a GPU, install Mesa's lavapipe: mesa-vulkan-drivers libvulkan1)"
    )]
    NoAdapter(String),
    /// Device creation failed.
    #[error("cannot create a graphics device: {0}")]
    Device(String),
    /// Reading the frame back failed.
    #[error("frame read-back failed: {0}")]
    Readback(String),
    /// Invalid input.
    #[error("{0}")]
    Invalid(String),
    /// The window surface cannot be drawn to.
    #[error("window surface: {0}")]
    Surface(String),
}

/// The colour format of frames (sRGB-encoded 8-bit RGBA).
pub const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// Multisampling of the offscreen frames.
pub const SAMPLES: u32 = 4;

pub use gpu::{hardware_adapter, vulkan_instance};

pub(crate) fn check_samples_and_size(
    samples: u32,
    width: u32,
    height: u32,
) -> Result<(), RenderError> {
    if samples != 1 && samples != 4 {
        return Err(RenderError::Invalid(format!(
            "multisample count {samples}: use 1 or 4"
        )));
    }
    if width == 0 || height == 0 || width > 8192 || height > 8192 {
        return Err(RenderError::Invalid(format!(
            "frame size {width}x{height} is not in 1..=8192"
        )));
    }
    Ok(())
}

/// The two back ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backend {
    /// wgpu on a graphics adapter (a GPU, or Mesa's lavapipe).
    Gpu,
    /// `facecap-raster` on the processor.
    Cpu,
}

/// Which back end to use: `auto` (the default) takes a graphics adapter when one exists
/// and otherwise the CPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendChoice {
    #[default]
    Auto,
    Gpu,
    Cpu,
}

/// What draws an egui window (`--renderer` of the GUIs): egui's wgpu renderer, its OpenGL
/// one, or `Auto`: wgpu on a hardware adapter, OpenGL without one (egui's wgpu pipeline
/// fills about 7 million pixels a second on lavapipe, a tenth of a second for a
/// 1400x800 window, where its OpenGL one on Mesa's llvmpipe takes 10 ms; BENCHMARKS.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WindowRenderer {
    Auto,
    Wgpu,
    Gl,
}

impl WindowRenderer {
    /// `Auto` decided (the Vulkan adapter is looked at); the others as they are.
    pub fn resolve(self) -> WindowRenderer {
        match self {
            WindowRenderer::Auto if hardware_adapter().is_some() => WindowRenderer::Wgpu,
            WindowRenderer::Auto => WindowRenderer::Gl,
            other => other,
        }
    }
}

impl std::str::FromStr for WindowRenderer {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(WindowRenderer::Auto),
            "wgpu" => Ok(WindowRenderer::Wgpu),
            "gl" => Ok(WindowRenderer::Gl),
            _ => Err(format!("'{s}': expected auto, wgpu or gl")),
        }
    }
}

impl std::str::FromStr for BackendChoice {
    type Err = RenderError;
    fn from_str(s: &str) -> Result<Self, RenderError> {
        match s {
            "auto" => Ok(BackendChoice::Auto),
            "gpu" => Ok(BackendChoice::Gpu),
            "cpu" => Ok(BackendChoice::Cpu),
            _ => Err(RenderError::Invalid(format!(
                "renderer '{s}': use auto, gpu or cpu"
            ))),
        }
    }
}

enum Inner {
    Gpu(Box<gpu::GpuRenderer>),
    Cpu(cpu::CpuRenderer),
}

/// The renderer: one of the two back ends behind one interface, holding the current
/// mesh and the frame size.
pub struct Renderer {
    inner: Inner,
    fallback: Option<String>,
}

impl Renderer {
    /// A headless renderer drawing `width` x `height` frames with [`SAMPLES`]-fold
    /// multisampling, on a graphics adapter when one exists and otherwise on the CPU.
    pub fn new_offscreen(width: u32, height: u32) -> Result<Renderer, RenderError> {
        Self::offscreen(width, height, SAMPLES, BackendChoice::Auto)
    }

    /// [`Renderer::new_offscreen`] with a chosen multisample count (1 or 4; 1 is several
    /// times faster on a CPU).
    pub fn new_offscreen_with_samples(
        width: u32,
        height: u32,
        samples: u32,
    ) -> Result<Renderer, RenderError> {
        Self::offscreen(width, height, samples, BackendChoice::Auto)
    }

    /// A headless renderer on the chosen back end. With [`BackendChoice::Auto`], a
    /// machine without a usable adapter gets the CPU back end and
    /// [`Renderer::fallback_reason`] says why.
    pub fn offscreen(
        width: u32,
        height: u32,
        samples: u32,
        choice: BackendChoice,
    ) -> Result<Renderer, RenderError> {
        check_samples_and_size(samples, width, height)?;
        let cpu = || Inner::Cpu(cpu::CpuRenderer::new(width, height, samples));
        let (inner, fallback) = match choice {
            BackendChoice::Cpu => (cpu(), None),
            BackendChoice::Gpu => (
                Inner::Gpu(Box::new(gpu::GpuRenderer::new_offscreen_with_samples(
                    width, height, samples,
                )?)),
                None,
            ),
            BackendChoice::Auto => {
                match gpu::GpuRenderer::new_offscreen_with_samples(width, height, samples) {
                    Ok(g) => (Inner::Gpu(Box::new(g)), None),
                    Err(e @ (RenderError::NoAdapter(_) | RenderError::Device(_))) => {
                        (cpu(), Some(e.to_string()))
                    }
                    Err(e) => return Err(e),
                }
            }
        };
        Ok(Renderer { inner, fallback })
    }

    /// A renderer drawing into a window surface of `width` x `height` (the window's inner
    /// size in pixels) with `samples`-fold multisampling (1 or 4), on the wgpu back end,
    /// sharing the pipelines and draw code of the offscreen path. `instance` must be the
    /// one that created `surface` (e.g. [`vulkan_instance`] and
    /// `instance.create_surface(window)`). Draw frames with [`Renderer::present`]; call
    /// [`Renderer::resize`] when the window does.
    pub fn new_for_surface(
        instance: &wgpu::Instance,
        surface: wgpu::Surface<'static>,
        width: u32,
        height: u32,
        samples: u32,
    ) -> Result<Renderer, RenderError> {
        let g = gpu::GpuRenderer::new_for_surface(instance, surface, width, height, samples)?;
        Ok(Renderer {
            inner: Inner::Gpu(Box::new(g)),
            fallback: None,
        })
    }

    /// The back end drawing the frames.
    pub fn backend(&self) -> Backend {
        match self.inner {
            Inner::Gpu(_) => Backend::Gpu,
            Inner::Cpu(_) => Backend::Cpu,
        }
    }

    /// Why [`BackendChoice::Auto`] took the CPU back end (the adapter error), if it did.
    pub fn fallback_reason(&self) -> Option<&str> {
        self.fallback.as_deref()
    }

    /// What draws the frames, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) (Cpu, Vulkan)` or
    /// `facecap CPU rasterizer (2 threads)`.
    pub fn adapter_info(&self) -> String {
        match &self.inner {
            Inner::Gpu(g) => g.adapter_info().to_string(),
            Inner::Cpu(_) => format!(
                "facecap CPU rasterizer ({} threads)",
                rayon::current_num_threads()
            ),
        }
    }

    /// Frame size.
    pub fn size(&self) -> (u32, u32) {
        match &self.inner {
            Inner::Gpu(g) => g.size(),
            Inner::Cpu(c) => c.size(),
        }
    }

    /// Uploads a mesh (topology, per-part colours, positions and normals).
    pub fn set_mesh(&mut self, mesh: &TriMesh) {
        match &mut self.inner {
            Inner::Gpu(g) => g.set_mesh(mesh),
            Inner::Cpu(c) => c.set_mesh(mesh),
        }
    }

    /// Replaces the vertex positions of the current mesh (same vertex count), recomputing
    /// the normals.
    pub fn set_positions(&mut self, positions: &[[f32; 3]]) -> Result<(), RenderError> {
        match &mut self.inner {
            Inner::Gpu(g) => g.set_positions(positions),
            Inner::Cpu(c) => c.set_positions(positions),
        }
    }

    /// The current vertex positions.
    pub fn positions(&self) -> Option<&[[f32; 3]]> {
        match &self.inner {
            Inner::Gpu(g) => g.positions(),
            Inner::Cpu(c) => c.positions(),
        }
    }

    /// Renders one frame as an RGBA image (sRGB). Only for offscreen renderers; a window
    /// renderer draws with [`Renderer::present`].
    pub fn render(
        &mut self,
        camera: &Camera,
        options: &RenderOptions,
        overlay: &Overlay,
    ) -> Result<image::RgbaImage, RenderError> {
        match &mut self.inner {
            Inner::Gpu(g) => g.render(camera, options, overlay),
            Inner::Cpu(c) => Ok(c.render(camera, options, overlay)),
        }
    }

    /// Draws one frame into the window surface and presents it (wgpu back end). Returns
    /// `Ok(false)` when no frame could be drawn this time (window hidden, or the surface
    /// was outdated and has been reconfigured): try again on the next redraw.
    pub fn present(
        &mut self,
        camera: &Camera,
        options: &RenderOptions,
        overlay: &Overlay,
    ) -> Result<bool, RenderError> {
        match &mut self.inner {
            Inner::Gpu(g) => g.present(camera, options, overlay),
            Inner::Cpu(_) => Err(RenderError::Invalid(
                "present() needs a window renderer (Renderer::new_for_surface)".into(),
            )),
        }
    }

    /// Changes the frame size (the window's new inner size).
    pub fn resize(&mut self, width: u32, height: u32) -> Result<(), RenderError> {
        match &mut self.inner {
            Inner::Gpu(g) => g.resize(width, height),
            Inner::Cpu(c) => c.resize(width, height),
        }
    }

    /// The colour format drawn in ([`COLOUR_FORMAT`] offscreen; the surface's for a window).
    pub fn format(&self) -> wgpu::TextureFormat {
        match &self.inner {
            Inner::Gpu(g) => g.format(),
            Inner::Cpu(_) => COLOUR_FORMAT,
        }
    }
}

/// A perspective camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: Vector3<f64>,
    /// Point looked at.
    pub target: Vector3<f64>,
    /// Up direction.
    pub up: Vector3<f64>,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f64,
}

impl Camera {
    /// Field of view of the presets, degrees.
    pub const DEFAULT_FOV: f64 = 30.0;
    /// Yaw of the near-profile preset, degrees (to the subject's left, i.e. seen from +x).
    pub const NEAR_PROFILE_YAW: f64 = 60.0;
    /// Pitch of the near-profile preset, degrees (slightly from above).
    pub const NEAR_PROFILE_PITCH: f64 = 5.0;

    /// A camera orbiting `center` at a distance that fits a sphere of `radius` in view,
    /// rotated by `yaw_deg` about the vertical (y) axis and `pitch_deg` up. Yaw 0, pitch 0
    /// looks at the face from the front (+z towards the camera, y up).
    pub fn orbit(center: Vector3<f64>, radius: f64, yaw_deg: f64, pitch_deg: f64) -> Camera {
        let fov = Self::DEFAULT_FOV;
        let dist = radius / (0.5 * fov.to_radians()).sin();
        let (y, p) = (yaw_deg.to_radians(), pitch_deg.to_radians());
        let dir = Vector3::new(y.sin() * p.cos(), p.sin(), y.cos() * p.cos());
        Camera {
            eye: center + dir * dist,
            target: center,
            up: Vector3::y(),
            fov_y_deg: fov,
        }
    }

    /// The frontal view (thesis Figure 12.5).
    pub fn frontal(center: Vector3<f64>, radius: f64) -> Camera {
        Self::orbit(center, radius, 0.0, 0.0)
    }

    /// The near-profile view (thesis Figure 12.6): 60 degrees to the side, slightly above.
    pub fn near_profile(center: Vector3<f64>, radius: f64) -> Camera {
        Self::orbit(
            center,
            radius,
            Self::NEAR_PROFILE_YAW,
            Self::NEAR_PROFILE_PITCH,
        )
    }

    /// The view matrix (right-handed, camera looking down -z).
    pub fn view(&self) -> Matrix4<f64> {
        Matrix4::look_at_rh(
            &Point3::from(self.eye),
            &Point3::from(self.target),
            &self.up,
        )
    }

    /// The projection matrix for an aspect ratio (width / height), depth range [0, 1]
    /// (wgpu), near and far planes fitted around the target.
    pub fn projection(&self, aspect: f64) -> Matrix4<f64> {
        let dist = (self.eye - self.target).norm().max(1e-9);
        let (near, far) = (dist * 0.05, dist * 4.0);
        let f = 1.0 / (0.5 * self.fov_y_deg.to_radians()).tan();
        Matrix4::new(
            f / aspect,
            0.0,
            0.0,
            0.0,
            0.0,
            f,
            0.0,
            0.0,
            0.0,
            0.0,
            far / (near - far),
            near * far / (near - far),
            0.0,
            0.0,
            -1.0,
            0.0,
        )
    }

    /// Projection times view; its inverse turns clicks into rays
    /// (`facecap_puppet::strings::click_ray`).
    pub fn view_projection(&self, aspect: f64) -> Matrix4<f64> {
        self.projection(aspect) * self.view()
    }

    /// [`Camera::view_projection`] in f32, as both back ends transform vertices with it
    /// (the wgpu uniform and the CPU rasterizer's vertex stage).
    pub fn view_projection_f32(&self, aspect: f64) -> glam::Mat4 {
        let m: Matrix4<f32> = self.view_projection(aspect).cast();
        glam::Mat4::from_cols_slice(m.as_slice())
    }

    /// The eye position in f32.
    pub fn eye_f32(&self) -> glam::Vec3 {
        glam::DVec3::new(self.eye.x, self.eye.y, self.eye.z).as_vec3()
    }
}

/// Per-frame drawing options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Draw the mesh edges over the shaded surface.
    pub wireframe: bool,
    /// Background colour (linear RGBA).
    pub background: [f32; 4],
    /// Wireframe colour (linear RGB).
    pub wire_colour: [f32; 3],
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            wireframe: false,
            background: [0.02, 0.02, 0.03, 1.0],
            wire_colour: [0.05, 0.05, 0.05],
        }
    }
}

/// Markers and lines drawn over the mesh (always visible).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overlay {
    /// Marker positions (landmarks).
    pub markers: Vec<Vector3<f64>>,
    /// Marker colour (linear RGB).
    pub marker_colour: [f32; 3],
    /// Marker half-size in world units (0: 1% of the camera distance).
    pub marker_size: f64,
    /// Polylines (e.g. the eyebrows), each drawn through its points in order.
    pub polylines: Vec<Vec<Vector3<f64>>>,
    /// Polyline colour (linear RGB).
    pub line_colour: [f32; 3],
}

/// A vertex of the line lists (wireframe, overlay).
#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct LineVertex {
    pub(crate) pos: [f32; 3],
    pub(crate) colour: [f32; 3],
}

/// The current vertex positions and the edges of a mesh.
pub(crate) type MeshLines<'a> = (&'a [[f32; 3]], &'a [(u32, u32)]);

/// The frame's line lists, as pairs of vertices: the wireframe (the mesh edges at the
/// current positions, when asked for) and the overlay (polylines, then a cross per
/// marker facing the camera). Shared by both back ends.
pub(crate) fn line_lists(
    mesh: Option<MeshLines>,
    camera: &Camera,
    options: &RenderOptions,
    overlay: &Overlay,
) -> (Vec<LineVertex>, Vec<LineVertex>) {
    // Wireframe and overlay geometry, rebuilt per frame from the current positions.
    let mut wire = Vec::new();
    if let (true, Some((current, edges))) = (options.wireframe, mesh) {
        wire.reserve(edges.len() * 2);
        for &(a, b) in edges {
            for v in [a, b] {
                wire.push(LineVertex {
                    pos: current[v as usize],
                    colour: options.wire_colour,
                });
            }
        }
    }
    let mut over = Vec::new();
    let to32 = |p: &Vector3<f64>| [p.x as f32, p.y as f32, p.z as f32];
    for line in &overlay.polylines {
        for w in line.windows(2) {
            over.push(LineVertex {
                pos: to32(&w[0]),
                colour: overlay.line_colour,
            });
            over.push(LineVertex {
                pos: to32(&w[1]),
                colour: overlay.line_colour,
            });
        }
    }
    let view = camera.view();
    let right = Vector3::new(view[(0, 0)], view[(0, 1)], view[(0, 2)]);
    let up = Vector3::new(view[(1, 0)], view[(1, 1)], view[(1, 2)]);
    let size = if overlay.marker_size > 0.0 {
        overlay.marker_size
    } else {
        0.01 * (camera.eye - camera.target).norm()
    };
    for p in &overlay.markers {
        for d in [right + up, right - up] {
            over.push(LineVertex {
                pos: to32(&(p - d * size)),
                colour: overlay.marker_colour,
            });
            over.push(LineVertex {
                pos: to32(&(p + d * size)),
                colour: overlay.marker_colour,
            });
        }
    }
    (wire, over)
}

/// Area-weighted vertex normals of f32 positions: `facecap_mesh::compute_vertex_normals`
/// (the one normal rule of the workspace) on the positions widened to f64.
pub fn vertex_normals_f32(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let p: Vec<Vector3<f64>> = positions
        .iter()
        .map(|q| Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64))
        .collect();
    facecap_mesh::compute_vertex_normals(&p, triangles)
        .iter()
        .map(|n| [n.x as f32, n.y as f32, n.z as f32])
        .collect()
}

/// Per-vertex colours: the diffuse colour of the first part using the vertex, light grey
/// for vertices of no part.
pub(crate) fn vertex_colours(mesh: &TriMesh) -> Vec<[f32; 3]> {
    let nv = mesh.vertex_count();
    let mut colours = vec![[0.7f32, 0.7, 0.7]; nv];
    let mut seen = vec![false; nv];
    for part in &mesh.parts {
        let c = mesh.part_colour(part);
        for t in part.triangles.clone() {
            for &v in &mesh.triangles[t] {
                if !seen[v as usize] {
                    seen[v as usize] = true;
                    colours[v as usize] = c;
                }
            }
        }
    }
    colours
}

pub(crate) fn check_vertex_count(given: usize, mesh: usize) -> Result<(), RenderError> {
    if given != mesh {
        return Err(RenderError::Invalid(format!(
            "{given} positions for a mesh of {mesh} vertices"
        )));
    }
    Ok(())
}
