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
use crate::shader::{
    Binding, Entry, FrameParams, Resource, compute_texels, material_wgsl, resources_of, wgsl,
};
use crate::{Frame, Material, Texture};

/// Rows per dispatch are chosen so that one read-back buffer stays below this many bytes.
const MAX_CHUNK_BYTES: u64 = 64 << 20;

/// Bytes per output pixel in the storage buffer (`vec4<f32>`).
const PIXEL_BYTES: u64 = 16;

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

/// The structure layer's detail texture, its mips as mip levels: a photo's as rgba16float, read
/// through the sampler (linear filtering between texels and levels, repeat addressing: the detail
/// wraps); a material's as an rgba32float 2D array, one layer per group, read texel by texel.
struct Detail {
    view: wgpu::TextureView,
    sampler: wgpu::Sampler,
}

impl Detail {
    /// The detail of `layers` (one for a photo's layer, one per group for a material's, each its
    /// mip levels finest first); a material's is a 2D array texture.
    fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        layers: &[Vec<crate::DetailLevel>],
        arrayed: bool,
    ) -> Self {
        let [w, h] = layers[0][0].size;
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("pistex detail"),
            size: wgpu::Extent3d {
                width: w,
                height: h,
                depth_or_array_layers: layers.len() as u32,
            },
            mip_level_count: layers[0].len() as u32,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: if arrayed {
                wgpu::TextureFormat::Rgba32Float
            } else {
                wgpu::TextureFormat::Rgba16Float
            },
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        for (z, levels) in layers.iter().enumerate() {
            for (l, level) in levels.iter().enumerate() {
                let [w, h] = level.size;
                let half: Vec<u16>;
                let data: &[u8] = if arrayed {
                    bytemuck::cast_slice(&level.texels)
                } else {
                    half = level
                        .texels
                        .iter()
                        .flatten()
                        .map(|&v| half::f16::from_f32(v).to_bits())
                        .collect();
                    bytemuck::cast_slice(&half)
                };
                let texel_bytes = if arrayed { 16 } else { 8 };
                queue.write_texture(
                    wgpu::TexelCopyTextureInfo {
                        texture: &texture,
                        mip_level: l as u32,
                        origin: wgpu::Origin3d {
                            x: 0,
                            y: 0,
                            z: z as u32,
                        },
                        aspect: wgpu::TextureAspect::All,
                    },
                    data,
                    wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(texel_bytes * w),
                        rows_per_image: Some(h),
                    },
                    wgpu::Extent3d {
                        width: w,
                        height: h,
                        depth_or_array_layers: 1,
                    },
                );
            }
        }
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("pistex detail"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            address_mode_w: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor {
            dimension: Some(if arrayed {
                wgpu::TextureViewDimension::D2Array
            } else {
                wgpu::TextureViewDimension::D2
            }),
            ..Default::default()
        });
        Self { view, sampler }
    }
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
        Resource::Sampler => wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
        Resource::Texture {
            dims,
            filterable,
            arrayed,
        } => wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable },
            view_dimension: match (dims, arrayed) {
                (3, _) => wgpu::TextureViewDimension::D3,
                (_, true) => wgpu::TextureViewDimension::D2Array,
                _ => wgpu::TextureViewDimension::D2,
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

/// What a GPU renderer holds: the device, the compiled shader's bind group layout and resources,
/// the model's uniform buffer and the tiles.
struct Core {
    device: wgpu::Device,
    queue: wgpu::Queue,
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    layout: wgpu::BindGroupLayout,
    /// The compute entry's resources: (binding, variable name, kind).
    resources: Vec<(u32, String, Resource)>,
    workgroup: [u32; 3],
    /// The uniform buffer of the model (`model`) or of a material's groups (`groups`).
    model: wgpu::Buffer,
    tile_2d: wgpu::TextureView,
    tile_3d: wgpu::TextureView,
    /// The structure layer's detail, for a shader that reads one.
    detail: Option<Detail>,
    adapter: String,
    software: bool,
}

impl Core {
    /// Opens the device, compiles `source` (whose compute resources are `resources`), creates a
    /// uniform buffer of `model_bytes` and uploads the 2D tiles (`n` wide, `rows` rows) and the
    /// 3D tile.
    fn new(
        source: String,
        (resources, workgroup): (Vec<(u32, String, Resource)>, [u32; 3]),
        model_bytes: u64,
        (n, rows, texels): (u32, u32, &[f32]),
        tile_3d: &Tile,
    ) -> Result<Self> {
        let (adapter, device, queue) = open_device()?;
        let info = adapter.get_info();
        check_limits(&device, (n, rows), model_bytes)?;
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("pistex"),
            source: wgpu::ShaderSource::Wgsl(source.into()),
        });
        let (layout, pipeline_layout) = layouts(&device, &resources);
        let model = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("pistex model"),
            size: model_bytes,
            usage: UNIFORM,
            mapped_at_creation: false,
        });
        let tile_2d = texels_texture(&device, &queue, n, rows, 1, texels);
        let tile_3d = tile_texture(&device, &queue, tile_3d);
        Ok(Self {
            device,
            queue,
            module,
            pipeline_layout,
            layout,
            resources,
            workgroup,
            model,
            tile_2d,
            tile_3d,
            detail: None,
            adapter: format!("{} ({:?})", info.name, info.backend),
            software: info.device_type == wgpu::DeviceType::Cpu,
        })
    }

    /// The compute pipeline of the entry point `entry`.
    fn pipeline(&self, entry: &str) -> wgpu::ComputePipeline {
        self.device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&self.pipeline_layout),
                module: &self.module,
                entry_point: Some(entry),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                cache: None,
            })
    }

    /// Writes the model's words into its uniform buffer.
    fn upload(&self, words: &[u32]) {
        self.queue
            .write_buffer(&self.model, 0, bytemuck::cast_slice(words));
    }

    /// Renders `rows` rows of `frame` from row `first` with `pipeline`, which writes `per_pixel`
    /// texels per pixel; returns the texels, row-major.
    fn dispatch(
        &self,
        pipeline: &wgpu::ComputePipeline,
        per_pixel: u64,
        frame: &Frame,
        first: u32,
        rows: u32,
    ) -> Result<Vec<[f32; 4]>> {
        // The model was uploaded with the frame's origin split per band (`frame_origin`), so the
        // shader's points are relative to it: full precision at any origin (docs/METHOD.md §20).
        let params = FrameParams {
            origin: [0.0, 0.0],
            scale: frame.scale as f32,
            depth: 0.0,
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
        self.read_back(&readback)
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
                    "model" | "groups" => self.model.as_entire_binding(),
                    "tile_2d" => wgpu::BindingResource::TextureView(&self.tile_2d),
                    "tile_3d" => wgpu::BindingResource::TextureView(&self.tile_3d),
                    "detail" | "detail_sampler" | "material_detail" => {
                        let d = self.detail.as_ref().ok_or_else(|| {
                            gpu_error("the shader reads a structure layer the model lacks")
                        })?;
                        if name != "detail_sampler" {
                            wgpu::BindingResource::TextureView(&d.view)
                        } else {
                            wgpu::BindingResource::Sampler(&d.sampler)
                        }
                    }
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

    /// Waits for the dispatch and returns the texels of `readback`.
    fn read_back(&self, readback: &wgpu::Buffer) -> Result<Vec<[f32; 4]>> {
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
        let texels = bytemuck::cast_slice::<u8, [f32; 4]>(&slice.get_mapped_range()).to_vec();
        readback.unmap();
        Ok(texels)
    }

    /// Rows per dispatch of a frame `width` wide at `per_pixel` texels per pixel.
    fn rows_per_chunk(width: u32, per_pixel: u64) -> usize {
        (MAX_CHUNK_BYTES / (u64::from(width) * PIXEL_BYTES * per_pixel)).max(1) as usize
    }

    /// Every row of `frame` with `pipeline`, in dispatches of at most [`MAX_CHUNK_BYTES`]: `pixel`
    /// gets each pixel's `per_pixel` texels, row-major.
    fn dispatch_frame(
        &self,
        pipeline: &wgpu::ComputePipeline,
        per_pixel: usize,
        frame: &Frame,
        mut pixel: impl FnMut(&[[f32; 4]]),
    ) -> Result<()> {
        let rows_per_chunk = Self::rows_per_chunk(frame.width, per_pixel as u64) as u32;
        let mut first = 0;
        while first < frame.height {
            let rows = rows_per_chunk.min(frame.height - first);
            let texels = self.dispatch(pipeline, per_pixel as u64, frame, first, rows)?;
            texels.chunks_exact(per_pixel).for_each(&mut pixel);
            first += rows;
        }
        Ok(())
    }
}

/// An error if the 2D tiles' texture (`n` wide, `rows` rows) or a uniform buffer of `model_bytes`
/// is beyond `device`'s limits.
fn check_limits(device: &wgpu::Device, (n, rows): (u32, u32), model_bytes: u64) -> Result<()> {
    let most = device.limits().max_texture_dimension_2d;
    if rows > most {
        return Err(Error::Gpu {
            what: format!(
                "the model's 2D tiles need a texture of {n}×{rows} texels, beyond this device's {most} (use a smaller --tile-size)"
            ),
            source: None,
        });
    }
    let most = device.limits().max_uniform_buffer_binding_size;
    if model_bytes > most {
        return Err(gpu_error(format!(
            "the model's uniform buffer is {model_bytes} bytes, beyond this device's {most}"
        )));
    }
    Ok(())
}

/// The bind group layout of the compute entry's `resources` and the pipeline layout of that one
/// group.
fn layouts(
    device: &wgpu::Device,
    resources: &[(u32, String, Resource)],
) -> (wgpu::BindGroupLayout, wgpu::PipelineLayout) {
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
    (layout, pipeline_layout)
}

/// A texture uploaded to a GPU, ready to render frames.
pub struct GpuRenderer {
    core: Core,
    pipeline: wgpu::ComputePipeline,
    /// The `render_gradient` entry: value and gradient per pixel.
    gradient: wgpu::ComputePipeline,
    texture: Texture,
}

impl std::fmt::Debug for GpuRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuRenderer")
            .field("adapter", &self.core.adapter)
            .finish_non_exhaustive()
    }
}

impl GpuRenderer {
    /// Finds a GPU adapter (high performance preferred), compiles the shader and uploads the
    /// texture's model and tiles.
    ///
    /// # Errors
    /// [`Error::Gpu`] when no adapter or device is available, [`Error::Shader`] if the shader is
    /// rejected.
    pub fn new(texture: &Texture) -> Result<Self> {
        let source = wgsl(texture, Binding::Bound, Entry::Compute)?;
        let (module, _) = crate::shader::validate(&source)?;
        let (rows, texels) = texture.shader_tile_2d();
        let mut core = Core::new(
            source,
            resources_of(&module)?,
            size_of::<crate::ShaderModel>() as u64,
            (texture.model().tile_size, rows, &texels),
            texture.tile_3d(),
        )?;
        if let Some(levels) = texture.shader_detail() {
            core.detail = Some(Detail::new(&core.device, &core.queue, &[levels], false));
        }
        Ok(Self {
            pipeline: core.pipeline("render"),
            gradient: core.pipeline("render_gradient"),
            core,
            texture: texture.clone(),
        })
    }

    /// The adapter's name and backend.
    #[must_use]
    pub fn adapter(&self) -> &str {
        &self.core.adapter
    }

    /// Whether the adapter is a software rasteriser (such as Mesa's llvmpipe).
    #[must_use]
    pub fn is_software(&self) -> bool {
        self.core.software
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

    /// The model's words as `frame` sees them (anti-aliasing when zooming out), as on the CPU.
    fn upload_for(&self, frame: &Frame) {
        let words = match self.texture.for_frame(frame) {
            Some(t) => t.shader_words_at(frame_origin(frame)),
            None => self.texture.shader_words_at(frame_origin(frame)),
        };
        self.core.upload(&words);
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
        self.upload_for(frame);
        let rows_per_chunk = Core::rows_per_chunk(frame.width, 1);
        for (k, chunk) in out.chunks_mut(w * rows_per_chunk).enumerate() {
            let first = first_row + (k * rows_per_chunk) as u32;
            let rows = (chunk.len() / w) as u32;
            let texels = self.core.dispatch(&self.pipeline, 1, frame, first, rows)?;
            for (o, px) in chunk.iter_mut().zip(texels) {
                *o = [px[0], px[1], px[2]];
            }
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
        frame.validate_planar_buffer()?;
        self.upload_for(frame);
        let mut out = Vec::new();
        self.core.dispatch_frame(&self.gradient, 3, frame, |t| {
            out.push(crate::Gradient {
                value: [t[0][0], t[0][1], t[0][2]],
                gradient: [0, 1, 2].map(|c| [t[1][c], t[2][c]]),
            });
        })?;
        Ok(out)
    }
}

/// Every map of a material at every pixel of a frame, from the GPU: what [`GpuMaterial::render`]
/// returns.
#[derive(Clone, Debug, PartialEq)]
pub struct MaterialFrame {
    /// [`Material::outputs`] values per pixel, row-major ([`Material::render`]'s layout).
    pub values: Vec<f32>,
    /// Per pixel and output, `[∂/∂x, ∂/∂y]` per exemplar pixel (the material's analytic gradient).
    pub gradients: Vec<[f32; 2]>,
    /// Per pixel, the unit tangent-space normal of the material's height
    /// ([`Material::height_weights`]) at its default strength and convention
    /// ([`Material::normal_defaults`]).
    pub normals: Vec<[f32; 3]>,
}

/// A material uploaded to a GPU (the compute entry of its shader,
/// [`crate::shader::material_wgsl`]).
pub struct GpuMaterial {
    core: Core,
    pipeline: wgpu::ComputePipeline,
    material: Material,
}

impl std::fmt::Debug for GpuMaterial {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuMaterial")
            .field("adapter", &self.core.adapter)
            .finish_non_exhaustive()
    }
}

impl GpuMaterial {
    /// Finds a GPU adapter, compiles the material's shader (groups bound as a uniform buffer) and
    /// uploads its groups and tiles.
    ///
    /// # Errors
    /// As [`GpuRenderer::new`]; [`Error::Gpu`] also when the groups' buffer exceeds the device's
    /// uniform buffer size.
    pub fn new(material: &Material) -> Result<Self> {
        let source = material_wgsl(material, Binding::Bound, Entry::Compute)?;
        let (module, _) = crate::shader::validate(&source)?;
        let (rows, texels) = material.shader_tile_2d();
        let mut core = Core::new(
            source,
            resources_of(&module)?,
            (material.shader_words().len() * 4) as u64,
            (material.model().tile_size, rows, &texels),
            material.shader_tile_3d(),
        )?;
        if let Some(layers) = material.shader_detail() {
            core.detail = Some(Detail::new(&core.device, &core.queue, &layers, true));
        }
        Ok(Self {
            pipeline: core.pipeline("render"),
            core,
            material: material.clone(),
        })
    }

    /// The adapter's name and backend.
    #[must_use]
    pub fn adapter(&self) -> &str {
        &self.core.adapter
    }

    /// Whether the adapter is a software rasteriser (such as Mesa's llvmpipe).
    #[must_use]
    pub fn is_software(&self) -> bool {
        self.core.software
    }

    /// Every output, its gradient and the height's normal at every pixel of a 2D `frame`.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] for an invalid frame, a solid one (`z`) or one beyond
    /// [`Frame::MAX_BUFFER_PIXELS`], [`Error::Gpu`] if the device fails.
    pub fn render(&self, frame: &Frame) -> Result<MaterialFrame> {
        let pixels = frame.validate_planar_buffer()?;
        let words = self
            .material
            .for_frame(frame)
            .shader_words_at(frame_origin(frame));
        self.core.upload(&words);
        let n = self.material.outputs();
        let quads = n.div_ceil(4);
        let per_pixel = compute_texels(&self.material);
        let mut out = MaterialFrame {
            values: Vec::with_capacity(pixels * n),
            gradients: Vec::with_capacity(pixels * n),
            normals: Vec::with_capacity(pixels),
        };
        self.core
            .dispatch_frame(&self.pipeline, per_pixel, frame, |px| {
                let flat = |q: usize, j: usize| px[q * quads + j / 4][j % 4];
                out.values.extend((0..n).map(|j| flat(0, j)));
                out.gradients
                    .extend((0..n).map(|j| [flat(1, j), flat(2, j)]));
                let v = px[3 * quads];
                out.normals.push([v[0], v[1], v[2]]);
            })?;
        Ok(out)
    }
}

/// The origin a frame's shader points are relative to: its corner, at its depth.
fn frame_origin(frame: &Frame) -> [f64; 3] {
    [frame.origin[0], frame.origin[1], frame.z.unwrap_or(0.0)]
}

const UNIFORM: wgpu::BufferUsages = wgpu::BufferUsages::UNIFORM.union(wgpu::BufferUsages::COPY_DST);
const STORAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE.union(wgpu::BufferUsages::COPY_SRC);
const READBACK: wgpu::BufferUsages =
    wgpu::BufferUsages::MAP_READ.union(wgpu::BufferUsages::COPY_DST);
