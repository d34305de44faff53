//! `pistex.Material`: the co-registered maps of one surface (albedo, height, roughness, …) as one
//! procedural texture, with normal maps from the height's analytic gradient (docs/METHOD.md §18).

use numpy::{PyArray1, PyArrayMethods};
use pistex::{Frame, Material, NormalConvention};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};
use rayon::prelude::*;

use crate::errors;
use crate::texture::{
    Pickled, check_tileable, count, gcd, period_suffix, points_of, reduce, render_frame,
    tileable_once, tiled,
};

/// The derived map: tangent-space unit normals from the height's analytic gradient, as
/// `pistex render --maps normal` makes it.
const NORMAL: &str = "normal";

/// A material: the co-registered maps of one surface (albedo, height, roughness, ...) as one
/// procedural texture that keeps the maps' correlations (docs/METHOD.md §18 of the repository).
///
/// Made by `pistex.analyze_maps` (from map images) or `pistex.load` (from a model file with
/// maps). Coordinates are exemplar pixels as for a Texture (x right, y down); values are the
/// maps' own units (0..1 for 8- and 16-bit images). `maps` names the maps in order; each map has
/// 1 channel (grey: height, roughness, ...) or 3 (RGB: albedo, ...). The map name "normal" is
/// always available besides them: the tangent-space unit normal (components in -1..1) of the
/// height map (or, without one, of the first colour map's luminance) raised by normal_strength
/// exemplar pixels per unit of height, from its analytic gradient.
///
/// Immutable, thread-safe, and picklable (as its model file).
#[pyclass(module = "pistex", name = "Material", frozen)]
pub(crate) struct PyMaterial {
    pub(crate) material: Material,
    /// The period of a `tileable` material; its model file is the source's.
    pub(crate) period: Option<u32>,
}

/// One array a render or an eval returns: a map's outputs, or the normals.
#[derive(Clone, Copy)]
enum Part {
    /// Outputs `start..start + channels` of every point.
    Map { start: usize, channels: usize },
    /// The three normal components.
    Normal,
}

/// What a `maps` argument asks for: the names and parts in order, and whether it was a single
/// name (one array, not a dict).
struct Selection {
    parts: Vec<(String, Part)>,
    single: bool,
}

impl Selection {
    fn normal(&self) -> bool {
        self.parts.iter().any(|(_, p)| matches!(p, Part::Normal))
    }
}

/// The name `normal_convention` takes for `c`.
fn convention_name(c: NormalConvention) -> &'static str {
    match c {
        NormalConvention::OpenGl => "opengl",
        NormalConvention::DirectX => "directx",
    }
}

impl PyMaterial {
    pub(crate) fn new(material: Material) -> Self {
        Self {
            material,
            period: None,
        }
    }

    fn names(&self) -> Vec<String> {
        self.material
            .maps()
            .iter()
            .map(|m| m.name.clone())
            .collect()
    }

    /// The part of map `name`, or an error listing the names there are.
    fn part(&self, name: &str, solid: bool) -> PyResult<Part> {
        if let Some(m) = self.material.map_index(name) {
            let r = self.material.map_outputs(m);
            return Ok(Part::Map {
                start: r.start,
                channels: r.len(),
            });
        }
        if name == NORMAL {
            if solid {
                return Err(errors::input(
                    "the normal map is 2D: drop z, or leave \"normal\" out of maps",
                ));
            }
            return Ok(Part::Normal);
        }
        Err(errors::input(format!(
            "the material has no map {name:?}; its maps are {}, and \"normal\"",
            self.names()
                .iter()
                .map(|n| format!("{n:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        )))
    }

    /// Reads a `maps` argument: None (every map, and "normal" for 2D), a name, or a list of
    /// names.
    fn selection(&self, maps: Option<&Bound<'_, PyAny>>, solid: bool) -> PyResult<Selection> {
        let Some(maps) = maps else {
            let mut parts: Vec<(String, Part)> = self
                .names()
                .into_iter()
                .map(|n| {
                    let p = self.part(&n, solid);
                    p.map(|p| (n, p))
                })
                .collect::<PyResult<_>>()?;
            if !solid {
                parts.push((NORMAL.into(), Part::Normal));
            }
            return Ok(Selection {
                parts,
                single: false,
            });
        };
        if let Ok(s) = maps.cast::<PyString>() {
            let name: String = s.extract()?;
            let part = self.part(&name, solid)?;
            return Ok(Selection {
                parts: vec![(name, part)],
                single: true,
            });
        }
        let names: Vec<String> = maps.extract().map_err(|_| {
            errors::input(format!(
                "maps must be a map name, a list of map names or None, not {}",
                crate::photo::type_name(maps)
            ))
        })?;
        if names.is_empty() {
            return Err(errors::input(
                "maps is an empty list; give at least one map name",
            ));
        }
        let parts = names
            .into_iter()
            .map(|n| self.part(&n, solid).map(|p| (n, p)))
            .collect::<PyResult<_>>()?;
        Ok(Selection {
            parts,
            single: false,
        })
    }

    /// The normal options: the given strength and convention, else the material's defaults.
    fn normal_options(
        &self,
        strength: Option<f32>,
        convention: Option<&str>,
    ) -> PyResult<(Vec<f32>, f32, NormalConvention)> {
        let (s0, c0) = self.material.normal_defaults();
        let strength = strength.unwrap_or(s0);
        if !(strength.is_finite() && strength >= 0.0) {
            return Err(errors::input(format!(
                "normal_strength {strength} must be a finite number >= 0"
            )));
        }
        let convention = match convention {
            None => c0,
            Some(c) => NormalConvention::parse(c).ok_or_else(|| {
                errors::input(format!(
                    "normal_convention {c:?} is not \"opengl\" or \"directx\""
                ))
            })?,
        };
        Ok((self.material.height_weights(), strength, convention))
    }

    /// The material to render a `width` x `height` frame with, tileable when asked.
    fn for_render(
        &self,
        py: Python<'_>,
        (width, height): (u32, u32),
        z: Option<f64>,
        tileable: bool,
    ) -> PyResult<Material> {
        if !tileable {
            return Ok(self.material.clone());
        }
        check_tileable("material", (width, height), z, self.period)?;
        let m = &self.material;
        tiled(py, "material", || m.tileable(gcd(width, height)))
    }

    /// [`Self::tileable`], for `_restore_material` too.
    pub(crate) fn tileable_of(&self, py: Python<'_>, period: u32) -> PyResult<Self> {
        let m = &self.material;
        let tiled = tileable_once(py, "material", self.period, || m.tileable(period))?;
        Ok(Self {
            material: tiled,
            period: Some(period),
        })
    }

    /// Every output of the frame and, with `normal`, its normals.
    fn render_raw(
        py: Python<'_>,
        material: &Material,
        frame: &Frame,
        normal: Option<&(Vec<f32>, f32, NormalConvention)>,
    ) -> PyResult<(Vec<f32>, Vec<[f32; 3]>)> {
        let fail = |e: pistex::Error| errors::library(&e, "invalid render options", None);
        let pixels = frame.validate_buffer().map_err(fail)?;
        py.detach(|| {
            let mut values = vec![0.0f32; pixels * material.outputs()];
            match normal {
                None => {
                    material.render_rows(frame, 0, &mut values)?;
                    Ok((values, Vec::new()))
                }
                Some((w, s, c)) => {
                    // The values from the raster path whatever else is asked, so that a map is
                    // the same with or without the normals (the combined pass of
                    // `render_rows_with_normals` differs from it by f32 rounding).
                    material.render_rows(frame, 0, &mut values)?;
                    let mut normals = vec![[0.0f32; 3]; pixels];
                    material.render_normal_rows(frame, 0, (w, *s, *c), &mut normals)?;
                    Ok((values, normals))
                }
            }
        })
        .map_err(fail)
    }

    /// The arrays of `sel` from `n` outputs per point in `values` and the `normals`, each of
    /// `shape` plus its channel count.
    fn arrays<'py>(
        py: Python<'py>,
        sel: &Selection,
        (values, n): (&[f32], usize),
        normals: &[[f32; 3]],
        shape: &[usize],
    ) -> PyResult<Bound<'py, PyAny>> {
        let array = |part: Part| -> PyResult<Bound<'py, PyAny>> {
            let (data, c): (Vec<f32>, usize) = match part {
                Part::Map { start, channels } => (
                    values
                        .chunks_exact(n)
                        .flat_map(|v| v[start..start + channels].iter().copied())
                        .collect(),
                    channels,
                ),
                Part::Normal => (normals.iter().flatten().copied().collect(), 3),
            };
            let mut dims = shape.to_vec();
            dims.push(c);
            Ok(PyArray1::from_vec(py, data).reshape(dims)?.into_any())
        };
        if sel.single {
            return array(sel.parts[0].1);
        }
        let dict = PyDict::new(py);
        for (name, part) in &sel.parts {
            dict.set_item(name, array(*part)?)?;
        }
        Ok(dict.into_any())
    }
}

#[pymethods]
impl PyMaterial {
    /// The map names, in order (without "normal", which is derived).
    #[getter]
    fn maps(&self) -> Vec<String> {
        self.names()
    }

    /// {map name: channel count}, 1 for a grey map, 3 for a colour one.
    #[getter]
    fn map_channels<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for m in self.material.maps() {
            d.set_item(&m.name, m.channels)?;
        }
        Ok(d)
    }

    /// The maps' size in pixels, (width, height).
    #[getter]
    fn example_size(&self) -> (u32, u32) {
        let [w, h] = self.material.model().example_size;
        (w, h)
    }

    /// Number of octave bands, band 0 the finest.
    #[getter]
    fn bands(&self) -> usize {
        self.material.model().bands()
    }

    /// The seed of the noise.
    #[getter]
    fn seed(&self) -> u64 {
        self.material.model().seed
    }

    /// The default normal_strength and normal_convention of render and eval: the ones fitted to
    /// the normal map the material was analysed with, else 8.0 and "opengl".
    #[getter]
    fn normal_defaults(&self) -> (f32, &'static str) {
        let (s, c) = self.material.normal_defaults();
        (s, convention_name(c))
    }

    /// The period of a material made by tileable(), else None.
    #[getter]
    fn tileable_period(&self) -> Option<u32> {
        self.period
    }

    /// Renders a width x height frame of the maps as numpy float32 arrays.
    ///
    /// maps: None (default) gives a dict {name: array} of every map and "normal" ("normal" left
    /// out with z), as `pistex render --maps all`; a name gives that map's array alone; a list of
    /// names a dict of those. A map's array is (height, width, C), C its channel count (1 grey,
    /// 3 RGB); "normal" is (height, width, 3) unit normals, components in -1..1 (a PNG normal map
    /// stores (n + 1) / 2). normal_strength (exemplar pixels a full-range height step rises) and
    /// normal_convention ("opengl": green up, or "directx") default to normal_defaults.
    ///
    /// origin, scale, z, aa and tileable frame the render as Texture.render does: the same pixels
    /// as `pistex render --maps` with the same --size, --origin, --scale, --z, --no-aa and
    /// --tileable. Runs in parallel, without the GIL.
    ///
    /// Raises InputError (a ValueError) for an unknown map name, an invalid frame or one above
    /// 2^28 pixels (use to_dask for larger images).
    #[pyo3(
        signature = (width, height, maps = None, *, origin = (0.0, 0.0), scale = 1.0, z = None, aa = true, tileable = false, normal_strength = None, normal_convention = None),
        text_signature = "(self, width, height, maps=None, *, origin=(0.0, 0.0), scale=1.0, z=None, aa=True, tileable=False, normal_strength=None, normal_convention=None)"
    )]
    #[expect(clippy::too_many_arguments, reason = "Python keyword arguments")]
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: i64,
        height: i64,
        maps: Option<&Bound<'py, PyAny>>,
        origin: (f64, f64),
        scale: f64,
        z: Option<f64>,
        aa: bool,
        tileable: bool,
        normal_strength: Option<f32>,
        normal_convention: Option<&str>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (frame, (width, height)) = render_frame(width, height, origin, scale, z, aa)?;
        let sel = self.selection(maps, z.is_some())?;
        let normal = if sel.normal() {
            Some(self.normal_options(normal_strength, normal_convention)?)
        } else {
            None
        };
        frame
            .validate_buffer()
            .map_err(|e| errors::library(&e, "invalid render options", None))?;
        let material = self.for_render(py, (width, height), z, tileable)?;
        let (values, normals) = Self::render_raw(py, &material, &frame, normal.as_ref())?;
        let shape = [height as usize, width as usize];
        Self::arrays(py, &sel, (&values, material.outputs()), &normals, &shape)
    }

    /// The maps at points: an (N, 2) array of (x, y) or an (N, 3) array of (x, y, z) (the solid
    /// texture) in exemplar pixels, any float or integer dtype (evaluated as float32).
    ///
    /// maps as in render (None: every map, and "normal" for 2D points): a map gives an (N, C)
    /// float32 array, a single point (2,) or (3,) gives (C,). Vectorised and parallel, without
    /// the GIL. For points on a grid, render is much faster.
    ///
    /// Raises InputError for an unknown map name, another shape or a coordinate that is not
    /// finite.
    #[pyo3(signature = (points, maps = None, *, normal_strength = None, normal_convention = None))]
    fn eval<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        maps: Option<&Bound<'py, PyAny>>,
        normal_strength: Option<f32>,
        normal_convention: Option<&str>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (flat, single, dims) = points_of(py, points, &[2, 3])?;
        let sel = self.selection(maps, dims == 3)?;
        let normal = if sel.normal() {
            Some(self.normal_options(normal_strength, normal_convention)?)
        } else {
            None
        };
        let m = &self.material;
        let n = m.outputs();
        let (values, normals) = py.detach(|| {
            let values: Vec<f32> = flat
                .par_chunks(dims * pistex::EVAL_BATCH)
                .flat_map_iter(|batch| {
                    batch.chunks_exact(dims).flat_map(|c| {
                        if dims == 2 {
                            m.eval([c[0], c[1]])
                        } else {
                            m.eval_3d([c[0], c[1], c[2]])
                        }
                    })
                })
                .collect();
            let normals: Vec<[f32; 3]> = match &normal {
                None => Vec::new(),
                Some((w, s, c)) => flat
                    .par_chunks(2 * pistex::EVAL_BATCH)
                    .flat_map_iter(|batch| {
                        batch.chunks_exact(2).map(|p| {
                            let g = m.eval_with_gradient([p[0], p[1]]);
                            let (mut hx, mut hy) = (0.0f32, 0.0f32);
                            for (wk, gk) in w.iter().zip(&g.gradient) {
                                hx += wk * gk[0];
                                hy += wk * gk[1];
                            }
                            pistex::normal_from_gradient([hx, hy], *s, *c)
                        })
                    })
                    .collect(),
            };
            (values, normals)
        });
        let count = flat.len() / dims;
        let shape: Vec<usize> = if single { Vec::new() } else { vec![count] };
        Self::arrays(py, &sel, (&values, n), &normals, &shape)
    }

    /// A version of this material whose 2D renders repeat every `period` pixels in x and y
    /// without a seam (`period` a positive multiple of 64). Its to_json() is the source's model;
    /// the period travels with pickling and to_dask.
    fn tileable(&self, py: Python<'_>, period: i64) -> PyResult<Self> {
        self.tileable_of(py, count("period", period)?)
    }

    /// The model file (JSON, docs/FORMAT.md) with the solid texture's weights_3d filled in, as
    /// `pistex analyze --map ...` writes it.
    fn to_json(&self, py: Python<'_>) -> String {
        let m = &self.material;
        py.detach(|| m.with_weights_3d().to_json())
    }

    /// Writes to_json() to `path` (str or os.PathLike), a model file `pistex.load` and
    /// `pistex render --maps` read. Raises FileError (an OSError) if the file cannot be written.
    fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        crate::texture::write_model(&path, &self.to_json(py))
    }

    /// Lazy dask arrays of the frame `render` would give for this size, origin, scale, z and aa,
    /// rendered chunk by chunk by the workers (the model travels as its JSON). `shape` is
    /// (height, width); `maps` as in render (one name: one dask array; None or a list: a dict of
    /// them, which share their chunks' renders when computed together, e.g. with dask.compute);
    /// `chunks` as dask takes it for (height, width) (an int is a square chunk edge; None: 2048).
    /// Each chunk equals the same region of a direct render. Needs dask.
    #[pyo3(
        signature = (shape, maps = None, *, chunks = None, origin = (0.0, 0.0), scale = 1.0, z = None, aa = true, normal_strength = None, normal_convention = None),
        text_signature = "(self, shape, maps=None, *, chunks=None, origin=(0.0, 0.0), scale=1.0, z=None, aa=True, normal_strength=None, normal_convention=None)"
    )]
    #[expect(clippy::too_many_arguments, reason = "Python keyword arguments")]
    fn to_dask<'py>(
        slf: &Bound<'py, Self>,
        shape: &Bound<'py, PyAny>,
        maps: Option<&Bound<'py, PyAny>>,
        chunks: Option<&Bound<'py, PyAny>>,
        origin: (f64, f64),
        scale: f64,
        z: Option<f64>,
        aa: bool,
        normal_strength: Option<f32>,
        normal_convention: Option<&str>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let this = slf.get();
        let sel = this.selection(maps, z.is_some())?;
        let normal = if sel.normal() {
            let (_, s, c) = this.normal_options(normal_strength, normal_convention)?;
            Some((s, convention_name(c)).into_pyobject(py)?.into_any())
        } else {
            None
        };
        let n = this.material.outputs();
        let parts = PyList::empty(py);
        for (name, part) in &sel.parts {
            let (start, len) = match *part {
                Part::Map { start, channels } => (start, channels),
                Part::Normal => (n, 3),
            };
            parts.append(PyTuple::new(
                py,
                [
                    name.into_pyobject(py)?.into_any(),
                    start.into_pyobject(py)?.into_any(),
                    len.into_pyobject(py)?.into_any(),
                ],
            )?)?;
        }
        py.import("pistex._dask")?
            .getattr("material_to_dask")?
            .call1((
                slf, shape, parts, sel.single, n, chunks, origin, scale, z, aa, normal,
            ))
    }

    /// Renders every output of the frame, and the normals after them with `normal` = (strength,
    /// convention), as one (height, width, K) array (what a dask chunk computes).
    #[pyo3(signature = (width, height, origin, scale, z, aa, normal))]
    #[expect(clippy::too_many_arguments, reason = "Python arguments")]
    fn _render_outputs<'py>(
        &self,
        py: Python<'py>,
        width: i64,
        height: i64,
        origin: (f64, f64),
        scale: f64,
        z: Option<f64>,
        aa: bool,
        normal: Option<(f32, String)>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (frame, (width, height)) = render_frame(width, height, origin, scale, z, aa)?;
        let normal = match normal {
            None => None,
            Some((s, c)) => Some(self.normal_options(Some(s), Some(&c))?),
        };
        let (values, normals) = Self::render_raw(py, &self.material, &frame, normal.as_ref())?;
        let n = self.material.outputs();
        let k = n + if normal.is_some() { 3 } else { 0 };
        let data: Vec<f32> = if normal.is_some() {
            values
                .chunks_exact(n)
                .zip(&normals)
                .flat_map(|(v, nv)| v.iter().chain(nv).copied())
                .collect()
        } else {
            values
        };
        Ok(PyArray1::from_vec(py, data)
            .reshape([height as usize, width as usize, k])?
            .into_any())
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Pickled)> {
        reduce(py, "_restore_material", self.to_json(py), self.period)
    }

    fn __repr__(&self) -> String {
        let m = self.material.model();
        let [w, h] = m.example_size;
        let period = period_suffix(self.period);
        format!(
            "<pistex.Material maps={:?} bands={} example_size=({w}, {h}) seed={}{period}>",
            self.names(),
            m.bands(),
            m.seed,
        )
    }
}
