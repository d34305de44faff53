//! The GPU renderer: the compute entry of the WGSL shader ([`crate::shader`]) through wgpu.
//!
//! The model goes into a uniform buffer ([`Texture::shader_words`]), the tiles into r32float
//! textures; each call renders a band of rows into a storage buffer that is read back. The result is
//! the same image as [`Texture::render`] up to `f32` rounding on the GPU (the test on Mesa's
//! llvmpipe Vulkan driver allows 2e-3; docs/SHADERS.md has the measured figures).
//!
//! The bind group layout and the workgroup size are read from the shader (naga reflection of the
//! compute entry), and the frame's uniform is the Rust twin of the shader's `FrameParams`, checked
//! against it by a test: nothing here repeats the shader's layout by hand.

use crate::error::{Error, Result};
use crate::noise::Tile;
use crate::shader::{Binding, Entry, FrameParams, Resource, compute_resources, wgsl};
use crate::{Frame, Texture};

/// Rows per dispatch are chosen so that one read-back buffer stays below this many bytes.
const MAX_CHUNK_BYTES: u64 = 64 << 20;

/// Bytes per output pixel in the storage buffer (`vec4<f32>`).
const PIXEL_BYTES: u64 = 16;

/// A texture uploaded to a GPU, ready to render frames.
pub struct GpuRenderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::ComputePipeline,
    /// The `render_gradient` entry: value and gradient per pixel.
    gradient: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    /// The compute entry's resources: (binding, variable name, kind).
    resources: Vec<(u32, String, Resource)>,
    workgroup: [u32; 3],
    model: wgpu::Buffer,
    tile_2d: wgpu::TextureView,
    tile_3d: wgpu::TextureView,
    adapter: String,
    software: bool,
    texture: Texture,
}

impl std::fmt::Debug for GpuRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuRenderer")
            .field("adapter", &self.adapter)
            .finish_non_exhaustive()
    }
}

fn gpu_error(what: impl Into<String>) -> Error {
    Error::Gpu {
        what: what.into(),
        source: None,
    }
}

fn gpu_source(what: impl Into<String>, e: impl std::error::Error + Send + Sync + 'static) -> Error {
    Error::Gpu {
        what: what.into(),
        source: Some(Box::new(e)),
    }
}

/// Uploads a tile as an r32float texture (`n × n`, or `n × n × n` for a 3D tile).
fn tile_texture(device: &wgpu::Device, queue: &wgpu::Queue, tile: &Tile) -> wgpu::TextureView {
    let n = tile.size();
    let solid = tile.dims() == crate::noise::Dims::Three;
    texels_texture(device, queue, n, n, if solid { n } else { 1 }, tile.data())
}

/// Uploads `data` as an r32float texture `width × height` (× `depth` when `depth > 1`: 3D).
fn texels_texture(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    width: u32,
    height: u32,
    depth: u32,
    data: &[f32],
) -> wgpu::TextureView {
    let (n, solid) = (width, depth > 1);
    let size = wgpu::Extent3d {
        width,
        height,
        depth_or_array_layers: depth,
    };
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("pistex tile"),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: if solid {
            wgpu::TextureDimension::D3
        } else {
            wgpu::TextureDimension::D2
        },
        format: wgpu::TextureFormat::R32Float,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture: &texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        bytemuck::cast_slice(data),
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(4 * n),
            rows_per_image: Some(height),
        },
        size,
    );
    texture.create_view(&wgpu::TextureViewDescriptor::default())
}

/// The bind group layout entry of a resource the shader declares.
fn layout_entry(binding: u32, resource: Resource) -> wgpu::BindGroupLayoutEntry {
    let ty = match resource {
        Resource::Uniform => wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        Resource::Storage { read_only } => wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        Resource::Texture { dims } => wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: false },
            view_dimension: if dims == 3 {
                wgpu::TextureViewDimension::D3
            } else {
                wgpu::TextureViewDimension::D2
            },
            multisampled: false,
        },
    };
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty,
        count: None,
    }
}

/// The high-performance adapter and its device.
fn open_device() -> Result<(wgpu::Adapter, wgpu::Device, wgpu::Queue)> {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        force_fallback_adapter: false,
        compatible_surface: None,
    }))
    .map_err(|e| gpu_source("no GPU adapter found", e))?;
    let name = adapter.get_info().name;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("pistex"),
        ..Default::default()
    }))
    .map_err(|e| gpu_source(format!("cannot open {name}"), e))?;
    Ok((adapter, device, queue))
}

impl GpuRenderer {
    /// Finds a GPU adapter (high performance preferred), compiles the shader and uploads the
    /// texture's model and tiles.
    ///
    /// # Errors
    /// [`Error::Gpu`] when no adapter or device is available, [`Error::Shader`] if the shader is
    /// rejected.
    pub fn new(texture: &Texture) -> Result<Self> {
        let (adapter, device, queue) = open_device()?;
        let info = adapter.get_info();
        let source = wgsl(texture, Binding::Bound, Entry::Compute)?;
        crate::shader::validate(&source)?;
        let (resources, workgroup) = compute_resources()?;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("pistex"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let entries: Vec<_> = resources
            .iter()
            .map(|&(b, _, r)| layout_entry(b, r))
            .collect();
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("pistex"),
            entries: &entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("pistex"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("pistex render"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("render"),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            cache: None,
        });
        let gradient = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("pistex render_gradient"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("render_gradient"),
            compilation_options: wgpu::PipelineCompilationOptions::default(),
            cache: None,
        });
        let model = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("pistex model"),
            size: size_of::<crate::ShaderModel>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let (rows, texels) = texture.shader_tile_2d();
        let n = texture.model().tile_size;
        let most = device.limits().max_texture_dimension_2d;
        if rows > most {
            return Err(Error::Gpu {
                what: format!(
                    "the model's 2D tiles need a texture of {n}×{rows} texels, beyond this device's {most} (use a smaller --tile-size)"
                ),
                source: None,
            });
        }
        let tile_2d = texels_texture(&device, &queue, n, rows, 1, &texels);
        let tile_3d = tile_texture(&device, &queue, texture.tile_3d());
        Ok(Self {
            device,
            queue,
            pipeline,
            gradient,
            layout,
            resources,
            workgroup,
            model,
            tile_2d,
            tile_3d,
            adapter: format!("{} ({:?})", info.name, info.backend),
            software: info.device_type == wgpu::DeviceType::Cpu,
            texture: texture.clone(),
        })
    }

    /// The adapter's name and backend.
    #[must_use]
    pub fn adapter(&self) -> &str {
        &self.adapter
    }

    /// Whether the adapter is a software rasteriser (such as Mesa's llvmpipe).
    #[must_use]
    pub fn is_software(&self) -> bool {
        self.software
    }

    /// Renders `frame` into a new buffer of RGB values, row-major, as [`Texture::render`].
    ///
    /// # Errors
    /// [`Error::InvalidParam`] for an invalid frame or one beyond [`Frame::MAX_BUFFER_PIXELS`],
    /// [`Error::Gpu`] if the device fails.
    pub fn render(&self, frame: &Frame) -> Result<Vec<[f32; 3]>> {
        let pixels = frame.validate_buffer()?;
        let mut out = vec![[0.0f32; 3]; pixels];
        self.render_rows(frame, 0, &mut out)?;
        Ok(out)
    }

    /// Renders the rows `first_row..` of `frame` that fit in `out` (a whole number of rows), as
    /// [`Texture::render_rows`]: the building block of streaming renders.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] for an invalid frame or an `out` that is not whole rows,
    /// [`Error::Gpu`] if the device fails.
    pub fn render_rows(&self, frame: &Frame, first_row: u32, out: &mut [[f32; 3]]) -> Result<()> {
        frame.validate_rows(out)?;
        let w = frame.width as usize;
        if out.is_empty() {
            return Ok(());
        }
        // The model as this frame sees it (anti-aliasing when zooming out), as on the CPU.
        let words = match self.texture.for_frame(frame) {
            Some(t) => t.shader_words(),
            None => self.texture.shader_words(),
        };
        self.queue
            .write_buffer(&self.model, 0, bytemuck::cast_slice(&words));
        let rows_per_chunk = (MAX_CHUNK_BYTES / (w as u64 * PIXEL_BYTES)).max(1) as usize;
        for (k, chunk) in out.chunks_mut(w * rows_per_chunk).enumerate() {
            let first = first_row + (k * rows_per_chunk) as u32;
            self.dispatch(frame, first, chunk)?;
        }
        Ok(())
    }

    /// The colour and its analytic gradient at every pixel of a 2D `frame`, row-major, as
    /// [`Texture::render_gradient`] computes them (the shader's `eval_with_gradient`).
    ///
    /// # Errors
    /// [`Error::InvalidParam`] for an invalid frame, a solid one (`z`) or one beyond
    /// [`Frame::MAX_BUFFER_PIXELS`], [`Error::Gpu`] if the device fails.
    pub fn render_gradient(&self, frame: &Frame) -> Result<Vec<crate::Gradient>> {
        let pixels = frame.validate_planar_buffer()?;
        let words = match self.texture.for_frame(frame) {
            Some(t) => t.shader_words(),
            None => self.texture.shader_words(),
        };
        self.queue
            .write_buffer(&self.model, 0, bytemuck::cast_slice(&words));
        let w = frame.width as usize;
        let mut texels = vec![[0.0f32; 3]; 3 * pixels];
        let rows_per_chunk = (MAX_CHUNK_BYTES / (3 * w as u64 * PIXEL_BYTES)).max(1) as usize;
        for (k, chunk) in texels.chunks_mut(3 * w * rows_per_chunk).enumerate() {
            let first = (k * rows_per_chunk) as u32;
            self.dispatch_with(&self.gradient, 3, frame, first, chunk)?;
        }
        Ok(texels
            .chunks_exact(3)
            .map(|t| crate::Gradient {
                value: t[0],
                gradient: [0, 1, 2].map(|c| [t[1][c], t[2][c]]),
            })
            .collect())
    }

    /// One dispatch: the rows of `out` from frame row `first` on.
    fn dispatch(&self, frame: &Frame, first: u32, out: &mut [[f32; 3]]) -> Result<()> {
        self.dispatch_with(&self.pipeline, 1, frame, first, out)
    }

    /// One dispatch of `pipeline`, which writes `per_pixel` texels per pixel.
    fn dispatch_with(
        &self,
        pipeline: &wgpu::ComputePipeline,
        per_pixel: u64,
        frame: &Frame,
        first: u32,
        out: &mut [[f32; 3]],
    ) -> Result<()> {
        let rows = (out.len() / (frame.width as usize * per_pixel as usize)) as u32;
        let params = FrameParams {
            origin: [frame.origin[0] as f32, frame.origin[1] as f32],
            scale: frame.scale as f32,
            depth: frame.z.unwrap_or(0.0) as f32,
            size: [frame.width, rows],
            solid: u32::from(frame.z.is_some()),
            first_row: first,
        };
        let frame_buf = self.buffer("pistex frame", size_of::<FrameParams>() as u64, UNIFORM);
        self.queue
            .write_buffer(&frame_buf, 0, bytemuck::bytes_of(&params));
        let size = u64::from(frame.width) * u64::from(rows) * PIXEL_BYTES * per_pixel;
        let pixels = self.buffer("pistex pixels", size, STORAGE);
        let readback = self.buffer("pistex readback", size, READBACK);
        let bind = self.bind_group(&frame_buf, &pixels)?;
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(
                frame.width.div_ceil(self.workgroup[0]),
                rows.div_ceil(self.workgroup[1]),
                1,
            );
        }
        encoder.copy_buffer_to_buffer(&pixels, 0, &readback, 0, size);
        self.queue.submit([encoder.finish()]);
        self.read_back(&readback, out)
    }

    fn buffer(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        })
    }

    /// The bind group of one dispatch: each resource the shader declares, found by its name.
    fn bind_group(&self, frame: &wgpu::Buffer, pixels: &wgpu::Buffer) -> Result<wgpu::BindGroup> {
        let entries = self
            .resources
            .iter()
            .map(|(binding, name, _)| {
                let resource = match name.as_str() {
                    "model" => self.model.as_entire_binding(),
                    "tile_2d" => wgpu::BindingResource::TextureView(&self.tile_2d),
                    "tile_3d" => wgpu::BindingResource::TextureView(&self.tile_3d),
                    "frame" => frame.as_entire_binding(),
                    "pixels" => pixels.as_entire_binding(),
                    other => return Err(gpu_error(format!("the shader binds an unknown {other}"))),
                };
                Ok(wgpu::BindGroupEntry {
                    binding: *binding,
                    resource,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("pistex"),
            layout: &self.layout,
            entries: &entries,
        }))
    }

    /// Waits for the dispatch and copies the RGB of every pixel of `readback` into `out`.
    fn read_back(&self, readback: &wgpu::Buffer, out: &mut [[f32; 3]]) -> Result<()> {
        let slice = readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| gpu_source("the device failed", e))?;
        rx.recv()
            .map_err(|e| gpu_source("read-back never completed", e))?
            .map_err(|e| gpu_source("read-back failed", e))?;
        {
            let data = slice.get_mapped_range();
            let texels: &[[f32; 4]] = bytemuck::cast_slice(&data);
            for (o, px) in out.iter_mut().zip(texels) {
                *o = [px[0], px[1], px[2]];
            }
        }
        readback.unmap();
        Ok(())
    }
}

const UNIFORM: wgpu::BufferUsages = wgpu::BufferUsages::UNIFORM.union(wgpu::BufferUsages::COPY_DST);
const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE.union(wgpu::BufferUsages::COPY_SRC);
const READBACK: wgpu::BufferUsages =
    wgpu::BufferUsages::MAP_READ.union(wgpu::BufferUsages::COPY_DST);
