//! The GPU renderer: the compute entry of the WGSL shader ([`crate::shader`]) through wgpu.
//!
//! The model goes into a uniform buffer ([`Texture::shader_words`]), the tiles into r32float
//! textures; each call renders a band of rows into a storage buffer that is read back. The result is
//! the same image as [`Texture::render`] up to `f32` rounding on the GPU (the test on Mesa's
//! llvmpipe Vulkan driver allows 2e-3; docs/SHADERS.md has the measured figures).

use crate::error::{Error, Result};
use crate::shader::{Binding, Entry, wgsl};
use crate::{Frame, Texture};

/// Rows per dispatch are chosen so that one read-back buffer stays below this many bytes.
const MAX_CHUNK_BYTES: u64 = 64 << 20;

/// A texture uploaded to a GPU, ready to render frames.
pub struct GpuRenderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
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

fn gpu_error(what: impl std::fmt::Display) -> Error {
    Error::Gpu(what.to_string())
}

/// Uploads `data` as an r32float texture of `size` (depth 1 for 2D).
fn tile_texture(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    data: &[f32],
    n: u32,
    dims: u32,
) -> wgpu::TextureView {
    let depth = if dims == 3 { n } else { 1 };
    let size = wgpu::Extent3d {
        width: n,
        height: n,
        depth_or_array_layers: depth,
    };
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("pistex tile"),
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: if dims == 3 {
            wgpu::TextureDimension::D3
        } else {
            wgpu::TextureDimension::D2
        },
        format: wgpu::TextureFormat::R32Float,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture: &texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        &bytes,
        wgpu::TexelCopyBufferLayout {
            offset: 0,
            bytes_per_row: Some(4 * n),
            rows_per_image: Some(n),
        },
        size,
    );
    texture.create_view(&wgpu::TextureViewDescriptor::default())
}

impl GpuRenderer {
    /// Finds a GPU adapter (high performance preferred), compiles the shader and uploads the
    /// texture's model and tiles.
    ///
    /// # Errors
    /// [`Error::Gpu`] when no adapter or device is available, [`Error::Shader`] if the shader is
    /// rejected.
    pub fn new(texture: &Texture) -> Result<Self> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            force_fallback_adapter: false,
            compatible_surface: None,
        }))
        .map_err(|e| gpu_error(format!("no GPU adapter found ({e})")))?;
        let info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("pistex"),
            ..Default::default()
        }))
        .map_err(|e| gpu_error(format!("cannot open {}: {e}", info.name)))?;
        let source = wgsl(texture, Binding::Bound, Entry::Compute);
        crate::shader::validate(&source)?;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("pistex"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let entry = |binding, ty| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty,
            count: None,
        };
        let uniform = wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        };
        let tile = |view_dimension| wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: false },
            view_dimension,
            multisampled: false,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("pistex"),
            entries: &[
                entry(0, uniform),
                entry(1, tile(wgpu::TextureViewDimension::D2)),
                entry(2, tile(wgpu::TextureViewDimension::D3)),
                entry(3, uniform),
                entry(
                    4,
                    wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Storage { read_only: false },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                ),
            ],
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
        let words = texture.shader_words();
        let model = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("pistex model"),
            size: (words.len() * 4) as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
        queue.write_buffer(&model, 0, &bytes);
        let t2 = texture.tile();
        let tile_2d = tile_texture(&device, &queue, t2.data(), t2.size(), 2);
        let t3 = texture.tile_3d();
        let tile_3d = tile_texture(&device, &queue, t3.data(), t3.size(), 3);
        Ok(Self {
            device,
            queue,
            pipeline,
            layout,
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
    /// [`Error::InvalidParam`] for an invalid frame, [`Error::Gpu`] if the device fails.
    pub fn render(&self, frame: &Frame) -> Result<Vec<[f32; 3]>> {
        frame.validate()?;
        let mut out = vec![[0.0f32; 3]; frame.width as usize * frame.height as usize];
        self.render_rows(frame, 0, &mut out)?;
        Ok(out)
    }

    /// Renders the rows `first_row..` of `frame` that fit in `out` (a whole number of rows), as
    /// [`Texture::render_rows`]: the building block of streaming renders.
    ///
    /// # Errors
    /// [`Error::Gpu`] if the device fails.
    ///
    /// # Panics
    /// If `out.len()` is not a multiple of the frame's width.
    pub fn render_rows(&self, frame: &Frame, first_row: u32, out: &mut [[f32; 3]]) -> Result<()> {
        let w = frame.width as usize;
        assert_eq!(out.len() % w, 0, "out must hold whole rows");
        let rows_per_chunk = (MAX_CHUNK_BYTES / (w as u64 * 16)).max(1) as usize;
        for (k, chunk) in out.chunks_mut(w * rows_per_chunk).enumerate() {
            let first = first_row + (k * rows_per_chunk) as u32;
            self.dispatch(frame, first, chunk)?;
        }
        Ok(())
    }

    /// One dispatch: the rows of `out` from frame row `first` on.
    fn dispatch(&self, frame: &Frame, first: u32, out: &mut [[f32; 3]]) -> Result<()> {
        let (w, z) = (frame.width, frame.z);
        let rows = (out.len() / w as usize) as u32;
        // The model as this frame sees it (anti-aliasing when zooming out), as on the CPU.
        let words = match self.texture.for_frame(frame) {
            Some(t) => t.shader_words(),
            None => self.texture.shader_words(),
        };
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
        self.queue.write_buffer(&self.model, 0, &bytes);
        let mut params = Vec::with_capacity(32);
        for v in [
            frame.origin[0] as f32,
            frame.origin[1] as f32,
            frame.scale as f32,
            z.unwrap_or(0.0) as f32,
        ] {
            params.extend(v.to_le_bytes());
        }
        for v in [w, rows, u32::from(z.is_some()), first] {
            params.extend(v.to_le_bytes());
        }
        let frame_buf = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("pistex frame"),
            size: params.len() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        self.queue.write_buffer(&frame_buf, 0, &params);
        let size = u64::from(w) * u64::from(rows) * 16;
        let pixels = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("pistex pixels"),
            size,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let readback = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("pistex readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("pistex"),
            layout: &self.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: self.model.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&self.tile_2d),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(&self.tile_3d),
                },
                wgpu::BindGroupEntry {
                    binding: 3,
                    resource: frame_buf.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 4,
                    resource: pixels.as_entire_binding(),
                },
            ],
        });
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor::default());
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(w.div_ceil(8), rows.div_ceil(8), 1);
        }
        encoder.copy_buffer_to_buffer(&pixels, 0, &readback, 0, size);
        self.queue.submit([encoder.finish()]);
        let slice = readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(gpu_error)?;
        rx.recv()
            .map_err(gpu_error)?
            .map_err(|e| gpu_error(format!("read-back failed: {e}")))?;
        {
            let data = slice.get_mapped_range();
            for (o, px) in out.iter_mut().zip(data.chunks_exact(16)) {
                let f = |i: usize| {
                    f32::from_le_bytes([px[4 * i], px[4 * i + 1], px[4 * i + 2], px[4 * i + 3]])
                };
                *o = [f(0), f(1), f(2)];
            }
        }
        readback.unmap();
        Ok(())
    }
}
