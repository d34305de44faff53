//! `pistex.Texture`: evaluation, rendering, the model file and shader export.

use numpy::{PyArray1, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pistex::shader::{Binding, Entry, Lang};
use pistex::{Frame, Texture};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use rayon::prelude::*;

use crate::errors;

/// A procedural texture: a model with its noise tiles built, ready to evaluate.
///
/// Made by `pistex.analyze` (from a photo), `pistex.load` (from a model file), `pistex.edit`,
/// `pistex.morph` or `Texture.tileable`. Coordinates are in exemplar pixels: x right, y down,
/// pixel (i, j) of the photo covers [i, i+1) x [j, j+1). Values are in the photo's own units
/// (0..1 for 8- and 16-bit photos: the stored value / 255 or / 65535; no colour conversion).
/// Every output has 3 channels, RGB; a grey model gives R = G = B.
///
/// Immutable, thread-safe, and picklable (as its model file, a few kilobytes).
#[pyclass(module = "pistex", name = "Texture", frozen)]
pub(crate) struct PyTexture {
    pub(crate) texture: Texture,
    /// The period of a `tileable` texture; its model file is the source's.
    pub(crate) period: Option<u32>,
}

impl PyTexture {
    pub(crate) fn new(texture: Texture) -> Self {
        Self {
            texture,
            period: None,
        }
    }

    /// [`Self::tileable`], for `_restore` too.
    pub(crate) fn tileable_of(&self, py: Python<'_>, period: u32) -> PyResult<Self> {
        let texture = &self.texture;
        let tiled = tileable_once(py, "texture", self.period, || texture.tileable(period))?;
        Ok(Self {
            texture: tiled,
            period: Some(period),
        })
    }
}

/// What a texture or a material pickles as: its model file and its tileable period.
pub(crate) type Pickled = (String, Option<u32>);

/// `__reduce__` of a model that `restore` (a function of `pistex._pistex`) rebuilds from its
/// model file `json` and tileable `period`.
pub(crate) fn reduce<'py>(
    py: Python<'py>,
    restore: &str,
    json: String,
    period: Option<u32>,
) -> PyResult<(Bound<'py, PyAny>, Pickled)> {
    let restore = py.import("pistex._pistex")?.getattr(restore)?;
    Ok((restore, (json, period)))
}

/// The end of a `__repr__`: the tileable period, if any.
pub(crate) fn period_suffix(period: Option<u32>) -> String {
    period.map_or_else(String::new, |p| format!(", tileable_period={p}"))
}

/// The tileable version `make` gives of a `what` ("texture", "material") whose tileable period
/// is `period`, made without the GIL: an `InputError` where it is tileable already.
pub(crate) fn tileable_once<T: Send>(
    py: Python<'_>,
    what: &str,
    period: Option<u32>,
    make: impl FnOnce() -> pistex::Result<T> + Send,
) -> PyResult<T> {
    if period.is_some() {
        return Err(errors::input(format!("the {what} is tileable already")));
    }
    tiled(py, what, make)
}

/// `make()` without the GIL, an error saying the `what` cannot be made tileable on failure.
pub(crate) fn tiled<T: Send>(
    py: Python<'_>,
    what: &str,
    make: impl FnOnce() -> pistex::Result<T> + Send,
) -> PyResult<T> {
    py.detach(make)
        .map_err(|e| errors::library(&e, &format!("cannot make the {what} tileable"), None))
}

/// The frame of a render: `width` x `height` pixels (checked) at `origin` and `scale`, the plane
/// at depth `z` of the solid texture, anti-aliased with `aa`; with its size.
pub(crate) fn render_frame(
    width: i64,
    height: i64,
    origin: (f64, f64),
    scale: f64,
    z: Option<f64>,
    aa: bool,
) -> PyResult<(Frame, (u32, u32))> {
    let (width, height) = (count("width", width)?, count("height", height)?);
    let frame = Frame::new(width, height)
        .with_origin([origin.0, origin.1])
        .with_scale(scale)
        .with_z(z)
        .with_antialias(aa);
    Ok((frame, (width, height)))
}

/// The checks of `tileable=True` on a render of a `what` ("texture", "material") of tileable
/// period `period`: 2D (no `z`), not tileable already, and a `width` x `height` in multiples
/// of 64.
pub(crate) fn check_tileable(
    what: &str,
    (width, height): (u32, u32),
    z: Option<f64>,
    period: Option<u32>,
) -> PyResult<()> {
    if z.is_some() {
        return Err(errors::input("tileable=True renders 2D; drop z"));
    }
    if period.is_some() {
        return Err(errors::input(format!(
            "tileable=True on a {what} that is tileable already; render it as it is"
        )));
    }
    if !(width.is_multiple_of(64) && height.is_multiple_of(64)) {
        return Err(errors::input(format!(
            "tileable=True needs a width and height that are multiples of 64, not {width}x{height}"
        )));
    }
    Ok(())
}

/// A size argument as `u32`: an `InputError` naming the argument where it is negative or too large
/// (PyO3 would raise `OverflowError`, which is not a `pistex.Error`).
pub(crate) fn count(name: &str, v: i64) -> PyResult<u32> {
    u32::try_from(v).map_err(|_| {
        errors::input(format!(
            "{name} {v} is out of range: it must be between 0 and {}",
            u32::MAX
        ))
    })
}

pub(crate) fn gcd(a: u32, b: u32) -> u32 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// RGB rows as a `(height, width, 3)` `float32` array, without a copy.
fn image_array<'py>(
    py: Python<'py>,
    pixels: Vec<[f32; 3]>,
    shape: [usize; 3],
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, pixels.into_flattened())
        .reshape(shape)?
        .into_any())
}

/// `(N, 3)` `float32` values, or `(3,)` for a single point.
fn points_array<'py>(
    py: Python<'py>,
    values: Vec<[f32; 3]>,
    single: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let n = values.len();
    let flat = PyArray1::from_vec(py, values.into_flattened());
    Ok(if single {
        flat.into_any()
    } else {
        flat.reshape([n, 3])?.into_any()
    })
}

/// `points` as float64 coordinates of `dims` each, `dims` one of `allowed`: `(N, dims)`, or
/// `(dims,)` for a single point (`single`). Every coordinate must be finite.
pub(crate) fn points_of<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    allowed: &[usize],
) -> PyResult<(Vec<f64>, bool, usize)> {
    let numpy = py.import("numpy")?;
    // In f64: a coordinate far from the origin (1e9) keeps its fraction (docs/METHOD.md §20).
    let array = numpy
        .call_method1("ascontiguousarray", (points, "float64"))
        .map_err(|e| errors::input(format!("points are not a numeric array: {e}")))?;
    let a: PyReadonlyArrayDyn<'py, f64> = array.extract()?;
    let shape = a.shape().to_vec();
    let shapes = allowed
        .iter()
        .map(|d| format!("(N, {d}) or ({d},)"))
        .collect::<Vec<_>>()
        .join(", ");
    let (single, dims) = match shape[..] {
        [d] if allowed.contains(&d) => (true, d),
        [_, d] if allowed.contains(&d) => (false, d),
        _ => {
            return Err(errors::input(format!(
                "points of shape {shape:?} are not {shapes}"
            )));
        }
    };
    let flat = a.as_slice().map_err(|e| errors::input(e.to_string()))?;
    if let Some(k) = flat.iter().position(|v| !v.is_finite()) {
        return Err(errors::input(format!(
            "point {} has a coordinate that is not a finite number",
            k / dims
        )));
    }
    Ok((flat.to_vec(), single, dims))
}

/// Writes a model file's `json` to `path`, a FileError (an OSError) naming it on failure.
pub(crate) fn write_model(path: &std::path::Path, json: &str) -> PyResult<()> {
    std::fs::write(path, json).map_err(|e| {
        let shown = path.display().to_string();
        errors::library(
            &pistex::Error::Io(e),
            &format!("failed to write model {shown}"),
            Some(&shown),
        )
    })
}

#[pymethods]
impl PyTexture {
    /// Renders a width x height frame as a (height, width, 3) float32 array.
    ///
    /// Output pixel (i, j) shows the texture at origin + ((i + 0.5) / scale, (j + 0.5) / scale)
    /// exemplar pixels: origin (0, 0) and scale 1 line up pixel for pixel with the photo; scale
    /// below 1 zooms out. z renders the plane at depth z of the solid (3D) texture. aa=True
    /// anti-aliases zoomed-out frames by frequency clamping (False: point samples). tileable=True
    /// makes the image repeat without a seam (width and height multiples of 64, 2D only; the
    /// period is their greatest common divisor). The same pixels as `pistex render` with the same
    /// --size, --origin, --scale, --z, --no-aa and --tileable. Runs in parallel, without the GIL.
    ///
    /// Raises InputError (a ValueError) for an invalid frame or one above 2^28 pixels (use
    /// to_dask for larger images).
    #[pyo3(
        signature = (width, height, origin = (0.0, 0.0), scale = 1.0, z = None, aa = true, tileable = false),
        text_signature = "(self, width, height, origin=(0.0, 0.0), scale=1.0, z=None, aa=True, tileable=False)"
    )]
    #[expect(clippy::too_many_arguments, reason = "Python keyword arguments")]
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: i64,
        height: i64,
        origin: (f64, f64),
        scale: f64,
        z: Option<f64>,
        aa: bool,
        tileable: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (frame, (width, height)) = render_frame(width, height, origin, scale, z, aa)?;
        let fail = |e: pistex::Error| errors::library(&e, "invalid render options", None);
        frame.validate_buffer().map_err(fail)?;
        if tileable {
            check_tileable("texture", (width, height), z, self.period)?;
        }
        let texture = &self.texture;
        let pixels = py
            .detach(|| {
                if tileable {
                    texture.tileable(gcd(width, height))?.render(&frame)
                } else {
                    texture.render(&frame)
                }
            })
            .map_err(fail)?;
        image_array(py, pixels, [height as usize, width as usize, 3])
    }

    /// The texture at points: an (N, 2) array of (x, y) or an (N, 3) array of (x, y, z) (the
    /// solid texture) in exemplar pixels, any float or integer dtype (evaluated as float64, so
    /// that far coordinates keep their fraction), gives an (N, 3) float32 array; a single point
    /// (2,) or (3,) gives (3,). Vectorised and parallel,
    /// without the GIL. For points on a grid, render is much faster.
    ///
    /// Raises InputError for another shape or a coordinate that is not finite.
    fn eval<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (flat, single, dims) = points_of(py, points, &[2, 3])?;
        let texture = &self.texture;
        let values = py.detach(|| {
            if dims == 2 {
                let p: Vec<[f64; 2]> = flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
                texture.eval_many(&p)
            } else {
                flat.par_chunks(3 * pistex::EVAL_BATCH)
                    .flat_map_iter(|batch| {
                        batch
                            .chunks_exact(3)
                            .map(|c| texture.eval_3d([c[0], c[1], c[2]]))
                    })
                    .collect()
            }
        });
        points_array(py, values, single)
    }

    /// The texture and its analytic gradient at 2D points (docs/METHOD.md §17 of the
    /// repository): an (N, 2) array of (x, y) gives (values, gradients), values (N, 3) float32
    /// equal to eval, gradients (N, 3, 2) float32 with [d/dx, d/dy] of each RGB channel per
    /// exemplar pixel (a single point (2,) gives (3,) and (3, 2)). Exact, not finite differences:
    /// on a blending triangle's edge the triangle eval uses decides, and a channel that its range
    /// clamps has gradient 0. Parallel, without the GIL.
    ///
    /// Raises InputError for another shape or a coordinate that is not finite.
    fn eval_with_gradient<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let (flat, single, _) = points_of(py, points, &[2])?;
        let texture = &self.texture;
        let out: Vec<pistex::Gradient> = py.detach(|| {
            flat.par_chunks(2 * pistex::EVAL_BATCH)
                .flat_map_iter(|batch| {
                    batch
                        .chunks_exact(2)
                        .map(|c| texture.eval_with_gradient([c[0], c[1]]))
                })
                .collect()
        });
        let n = out.len();
        let values: Vec<[f32; 3]> = out.iter().map(|g| g.value).collect();
        let grads: Vec<f32> = out
            .iter()
            .flat_map(|g| g.gradient.into_iter().flatten())
            .collect();
        let grads = PyArray1::from_vec(py, grads);
        let grads = if single {
            grads.reshape([3, 2])?.into_any()
        } else {
            grads.reshape([n, 3, 2])?.into_any()
        };
        Ok((points_array(py, values, single)?, grads))
    }

    /// A version of this texture whose 2D renders repeat every `period` pixels in x and y without
    /// a seam (`period` a positive multiple of 64). Solid (z) evaluation is unchanged. Its
    /// to_json() is the source's model; the period travels with pickling and to_dask.
    fn tileable(&self, py: Python<'_>, period: i64) -> PyResult<Self> {
        self.tileable_of(py, count("period", period)?)
    }

    /// The model file (JSON, docs/FORMAT.md) with the solid texture's weights_3d filled in, as
    /// `pistex analyze` writes it: the same text for the same photo and parameters. The first
    /// call on a model without weights_3d refits them (up to a few seconds).
    fn to_json(&self, py: Python<'_>) -> String {
        let texture = &self.texture;
        py.detach(|| texture.with_weights_3d().to_json())
    }

    /// Writes to_json() to `path` (str or os.PathLike), a model file `pistex.load` and
    /// `pistex render` read. Raises FileError (an OSError) if the file cannot be written.
    fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        write_model(&path, &self.to_json(py))
    }

    /// The shader source of this texture: `lang` one of "wgsl", "glsl", "glsl-es", "hlsl",
    /// "msl" (text, a str) or "spv" (SPIR-V, bytes); `entry` one of "fragment", "solid",
    /// "compute", "function"; bind=True reads the model from a uniform buffer instead of baking
    /// its numbers in. As `pistex shader`; the noise tiles it samples are shader_tiles().
    ///
    /// Raises InputError for an unknown name or an entry the language cannot have.
    #[pyo3(signature = (lang = "wgsl", entry = "fragment", bind = false))]
    fn shader<'py>(
        &self,
        py: Python<'py>,
        lang: &str,
        entry: &str,
        bind: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let fail = |e: pistex::Error| errors::library(&e, "cannot export the texture", None);
        let lang: Lang = lang.parse().map_err(fail)?;
        let entry: Entry = entry.parse().map_err(fail)?;
        let binding = if bind { Binding::Bound } else { Binding::Baked };
        let texture = &self.texture;
        let code = py
            .detach(|| pistex::shader::export(texture, lang, entry, binding))
            .map_err(fail)?;
        if lang == Lang::Spv {
            return Ok(PyBytes::new(py, &code).into_any());
        }
        let text = String::from_utf8(code).map_err(|e| errors::input(e.to_string()))?;
        Ok(text.into_pyobject(py)?.into_any())
    }

    /// The noise tiles the shader samples, as float32 arrays: the 2D tile texture (rows, n) (a
    /// directional model stacks one n x n tile per band) and the 3D tile (n3, n3, n3). What
    /// `pistex shader` writes beside the shader as OUT.tile2d.f32 and OUT.tile3d.f32.
    fn shader_tiles<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let texture = &self.texture;
        let (rows, tile_2d, tile_3d, n3) = py.detach(|| {
            let (rows, t2) = texture.shader_tile_2d();
            let t3 = texture.tile_3d();
            (
                rows,
                t2.into_owned(),
                t3.data().to_vec(),
                t3.size() as usize,
            )
        });
        let n = self.texture.model().tile_size as usize;
        let a2 = PyArray1::from_vec(py, tile_2d).reshape([rows as usize, n])?;
        let a3 = PyArray1::from_vec(py, tile_3d).reshape([n3, n3, n3])?;
        Ok((a2.into_any(), a3.into_any()))
    }

    /// The photo's size in pixels, (width, height).
    #[getter]
    fn example_size(&self) -> (u32, u32) {
        let [w, h] = self.texture.model().example_size;
        (w, h)
    }

    /// Number of decorrelated channels: 1 for a grey photo, 3 for colour.
    #[getter]
    fn channels(&self) -> usize {
        self.texture.model().channels.len()
    }

    /// Number of octave bands, band 0 the finest.
    #[getter]
    fn bands(&self) -> usize {
        self.texture.model().bands()
    }

    /// The seed of the noise.
    #[getter]
    fn seed(&self) -> u64 {
        self.texture.model().seed
    }

    /// Whether the model has angular profiles (a directional texture).
    #[getter]
    fn is_anisotropic(&self) -> bool {
        self.texture.is_anisotropic()
    }

    /// Whether the model has a structure layer (the photo's own detail over the coarse octaves;
    /// docs/METHOD.md §21 of the repository): analyze(..., structure="on"), or "auto" where the
    /// photo's detail is not Gaussian.
    #[getter]
    fn has_structure(&self) -> bool {
        self.texture.has_structure()
    }

    /// This texture without its structure layer: the Gaussian model it was fitted over, every
    /// band at its full gain (what structure="off" analyses, and what edit and morph take). The
    /// same texture when it has no layer. The tileable period, if any, is kept.
    fn without_structure(&self, py: Python<'_>) -> PyResult<Self> {
        let t = Self::new(self.texture.without_structure());
        match self.period {
            Some(p) => t.tileable_of(py, p),
            None => Ok(t),
        }
    }

    /// The period of a texture made by tileable(), else None.
    #[getter]
    fn tileable_period(&self) -> Option<u32> {
        self.period
    }

    /// A lazy dask array of shape (height, width, 3) float32: the frame `render` would give for
    /// this size, origin, scale, z and aa, rendered chunk by chunk by the workers (the model
    /// travels as its JSON). `shape` is (height, width); `chunks` as dask takes it (an int is a
    /// square chunk edge; None: 4096). Each chunk equals the same region of a direct render. Needs dask.
    #[pyo3(
        signature = (shape, chunks = None, origin = (0.0, 0.0), scale = 1.0, z = None, aa = true),
        text_signature = "(self, shape, chunks=None, origin=(0.0, 0.0), scale=1.0, z=None, aa=True)"
    )]
    fn to_dask<'py>(
        slf: &Bound<'py, Self>,
        shape: &Bound<'py, PyAny>,
        chunks: Option<&Bound<'py, PyAny>>,
        origin: (f64, f64),
        scale: f64,
        z: Option<f64>,
        aa: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        py.import("pistex._dask")?
            .getattr("to_dask")?
            .call1((slf, shape, chunks, origin, scale, z, aa))
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Pickled)> {
        reduce(py, "_restore", self.to_json(py), self.period)
    }

    fn __repr__(&self) -> String {
        let m = self.texture.model();
        let [w, h] = m.example_size;
        let period = period_suffix(self.period);
        format!(
            "<pistex.Texture channels={} bands={} example_size=({w}, {h}) seed={} tiling={} noise={}{period}>",
            m.channels.len(),
            m.bands(),
            m.seed,
            format!("{:?}", m.tiling).to_lowercase(),
            m.noise,
        )
    }
}
