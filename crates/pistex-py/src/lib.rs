//! `pistex._pistex`, the native part of the Python package `pistex`: analysis, models, editing,
//! morphing and comparison through the `pistex` crate. The pure-Python part (`python/pistex/`)
//! adds the exceptions and the dask scale-out. Long calls release the GIL.

mod errors;
mod material;
mod photo;
mod texture;

use std::path::PathBuf;

use pistex::edit::Edit;
use pistex::{AnalysisParams, Material, Model, Texture};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use material::PyMaterial;
use texture::PyTexture;

/// Largest model file `load` reads, in bytes, as the command-line tool: real models are a few
/// kilobytes.
const MAX_MODEL_BYTES: u64 = 16 << 20;

/// Converts a Python value to JSON text with the standard library's `json.dumps`.
fn to_json_text(py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<String> {
    py.import("json")?
        .call_method1("dumps", (value,))
        .and_then(|s| s.extract())
        .map_err(|e| errors::input(format!("analysis parameters are not JSON values: {e}")))
}

/// Parses JSON text with `json.loads`.
fn from_json_text<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// The analysis parameters: the library's defaults (or the paper's preset), overridden by the
/// keyword arguments, checked by the model's own deserializer (unknown names and wrong types are
/// errors) and later by `AnalysisParams::validate` (ranges).
fn params(
    py: Python<'_>,
    paper: bool,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<AnalysisParams> {
    let base = if paper {
        AnalysisParams::paper()
    } else {
        AnalysisParams::default()
    };
    let Some(overrides) = overrides.filter(|d| !d.is_empty()) else {
        return Ok(base);
    };
    let bad = |e: String| errors::input(format!("invalid analysis parameters: {e}"));
    let mut value = serde_json_value(&base).map_err(bad)?;
    let given: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(&to_json_text(py, overrides.as_any())?)
            .map_err(|e| bad(e.to_string()))?;
    if let serde_json::Value::Object(map) = &mut value {
        map.extend(given);
    }
    serde_json::from_value(value).map_err(|e| bad(e.to_string()))
}

fn serde_json_value(params: &AnalysisParams) -> Result<serde_json::Value, String> {
    serde_json::to_value(params).map_err(|e| e.to_string())
}

/// Analyses a photo into a procedural texture (Lagae et al. 2010, with pistex's corrections).
///
/// photo: a path (str or os.PathLike) to an image file (PNG, JPEG, TIFF, WebP, BMP, TGA, ...;
/// grey or colour, 8 or 16 bit or float; alpha ignored), or a numpy array of shape (H, W) or
/// (H, W, C), C = 1 (grey), 2 (grey, alpha), 3 (RGB) or 4 (RGBA), dtype uint8 (value / 255),
/// uint16 (value / 65535), float32 or float64 (values as given, usually 0..1). An array gives
/// the same texture as an image file of the same values. At least 16 x 16 px.
///
/// paper=True starts from the paper's preset (`pistex analyze --paper`) instead of the defaults.
/// Other keyword arguments set analysis parameters (`pistex.default_params()` lists them with
/// their defaults): bands (None: all the photo supports), quantiles (2..64), histogram (bool),
/// seed (int), tile_size (even, 8..2048), tiling ("blend" or "periodic"), noise ("isotropic"
/// or "cook-derose"), estimator ("leakage" or "paper"), window ("hann", "none" or "auto"),
/// histogram_iterations (0..8), tile_size_3d (even, 8..256), harmonics (0..16; 0 isotropic),
/// structure ("auto", "on" or "off": the photo's own detail over the coarse octaves, for photos
/// of objects; docs/METHOD.md §21) and structure_size (16..4096 px, the largest edge it keeps).
///
/// Raises FileError (an OSError) for a file that cannot be read, InputError (a ValueError) for
/// an image that does not decode, an unknown or out-of-range parameter, or a photo too small.
/// Releases the GIL while it works.
#[pyfunction]
#[pyo3(signature = (photo, /, *, paper = false, **params))]
fn analyze(
    py: Python<'_>,
    photo: &Bound<'_, PyAny>,
    paper: bool,
    params: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyTexture> {
    let params = self::params(py, paper, params)?;
    let photo = photo::read(py, photo, "photo")?;
    let texture = py
        .detach(|| pistex::analyze_with(&photo.example, &params))
        .map_err(|e| errors::library(&e, &format!("failed to analyse {}", photo.name), None))?;
    Ok(PyTexture::new(texture))
}

/// The analysis parameters' defaults as a dict (with paper=True, the paper's preset): the keyword
/// arguments `analyze` takes.
#[pyfunction]
#[pyo3(signature = (*, paper = false))]
fn default_params(py: Python<'_>, paper: bool) -> PyResult<Bound<'_, PyAny>> {
    let p = self::params(py, paper, None)?;
    let text = serde_json_value(&p).map_err(errors::input)?.to_string();
    from_json_text(py, &text)
}

/// A model read by `load`: a photo's texture, or a material.
enum Loaded {
    Texture(Texture),
    Material(Material),
}

impl Loaded {
    /// The object of a model: a Texture for a single photo's model, a Material for a model with
    /// maps (or for every model, with `material`).
    fn of(model: Model, material: bool) -> pistex::Result<Self> {
        if material || model.maps.is_some() {
            Material::from_model(model).map(Self::Material)
        } else {
            Texture::from_model(model).map(Self::Texture)
        }
    }

    fn into_py(self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        Ok(match self {
            Self::Texture(t) => Py::new(py, PyTexture::new(t))?.into_any(),
            Self::Material(m) => Py::new(py, PyMaterial::new(m))?.into_any(),
        })
    }
}

/// Loads a model file (docs/FORMAT.md): `source` is a path (str or os.PathLike) or the JSON text
/// itself (a str starting with "{"), as to_json() gives it.
///
/// Returns a Texture for a photo's model (`pistex analyze PHOTO`) and a Material for a model with
/// maps (`pistex analyze --map NAME=FILE ...`, or pistex.analyze_maps). material=True returns a
/// Material for a photo's model too (one map, "albedo"), so that code handles both alike.
///
/// Raises FileError (an OSError) for a file that cannot be read, InputError (a ValueError) for
/// a model that is not valid.
#[pyfunction]
#[pyo3(signature = (source, *, material = false))]
fn load(py: Python<'_>, source: &Bound<'_, PyAny>, material: bool) -> PyResult<Py<PyAny>> {
    if let Ok(s) = source.cast::<PyString>() {
        let text: String = s.extract()?;
        if text.trim_start().starts_with('{') {
            let loaded = py
                .detach(|| Model::from_json(&text).and_then(|m| Loaded::of(m, material)))
                .map_err(|e| errors::library(&e, "failed to read model (JSON text)", None))?;
            return loaded.into_py(py);
        }
    }
    let path: PathBuf = source.extract().map_err(|_| {
        errors::input(format!(
            "the model must be a path or JSON text, not {}",
            photo::type_name(source)
        ))
    })?;
    let shown = path.display().to_string();
    let context = format!("failed to read model {shown}");
    let fail = |e: pistex::Error| errors::library(&e, &context, Some(&shown));
    let loaded = py.detach(|| {
        let meta = std::fs::metadata(&path)?;
        if meta.len() > MAX_MODEL_BYTES {
            return Ok(Err(format!(
                "{context}: file is {} bytes; model files are at most {MAX_MODEL_BYTES} bytes",
                meta.len()
            )));
        }
        let text = std::fs::read_to_string(&path)?;
        Model::from_json(&text)
            .and_then(|m| Loaded::of(m, material))
            .map(Ok)
    });
    match loaded.map_err(fail)? {
        Ok(t) => t.into_py(py),
        Err(message) => Err(errors::input(message)),
    }
}

/// Analyses the co-registered maps of one surface into a Material (docs/METHOD.md §18 of the
/// repository), as `pistex analyze --map NAME=FILE ...`: all the maps' channels are analysed
/// together, so that renders keep their correlations (dark crevices that are low stay low).
///
/// maps: {name: photo} (or [(name, photo), ...]), each photo a path or a numpy array as
/// `analyze` takes them, all of the same size; names are letters, digits, '_' and '-' (albedo,
/// height, roughness, ao, metalness, ...). A map named "normal" is not analysed: the strength
/// and convention of normals from the height are fitted to it (Material.normal_defaults).
/// paper and the other keyword arguments as for `analyze`. One map gives that photo's model,
/// as a Material of one map "albedo".
///
/// Raises FileError (an OSError) for a file that cannot be read, InputError (a ValueError) for
/// an image that does not decode, maps of different sizes, a bad or repeated name, or an
/// unknown or out-of-range parameter. Releases the GIL while it works.
#[pyfunction]
#[pyo3(signature = (maps, /, *, paper = false, **params))]
fn analyze_maps(
    py: Python<'_>,
    maps: &Bound<'_, PyAny>,
    paper: bool,
    params: Option<&Bound<'_, PyDict>>,
) -> PyResult<PyMaterial> {
    let params = self::params(py, paper, params)?;
    let given: Vec<(String, Bound<'_, PyAny>)> = match maps.cast::<PyDict>() {
        Ok(d) => d.items().extract(),
        Err(_) => maps.extract(),
    }
    .map_err(|_| {
        errors::input(format!(
            "maps must be {{name: photo}} or [(name, photo), ...] with str names, not {}",
            photo::type_name(maps)
        ))
    })?;
    if given.is_empty() {
        return Err(errors::input(
            "maps is empty; give at least one map, e.g. {\"albedo\": \"albedo.png\"}",
        ));
    }
    let mut examples: Vec<pistex::MapExample> = Vec::with_capacity(given.len());
    let mut shown: Vec<String> = Vec::with_capacity(given.len());
    for (name, value) in &given {
        if examples.iter().any(|e| &e.name == name) {
            return Err(errors::input(format!("map {name:?} is given twice")));
        }
        let p = photo::read(py, value, &format!("map {name:?}"))?;
        if let Some(first) = examples.first() {
            let (w, h) = (p.example.width(), p.example.height());
            let (fw, fh) = (first.example.width(), first.example.height());
            if (w, h) != (fw, fh) {
                return Err(errors::input(format!(
                    "{} is {w}x{h} px but {} is {fw}x{fh}: the maps of a material must be the same size",
                    p.name, shown[0]
                )));
            }
        }
        shown.push(p.name);
        examples.push(pistex::MapExample::new(name.clone(), p.example));
    }
    let names: Vec<&str> = given.iter().map(|(n, _)| n.as_str()).collect();
    // Rebuilt from its model file's model (weights_3d filled in, docs/FORMAT.md §7), so that the
    // material is the one `load` gives for its to_json(), the solid texture included, and dask
    // chunks (which travel as that file) equal its renders bit for bit.
    let material = py
        .detach(|| {
            pistex::analyze_maps(&examples, &params)
                .and_then(|m| Material::from_model(m.with_weights_3d()))
        })
        .map_err(|e| {
            errors::library(
                &e,
                &format!("failed to analyse the maps {}", names.join(", ")),
                None,
            )
        })?;
    Ok(PyMaterial::new(material))
}

/// A texture's bands, contrast or orientation edited (the paper's frequency editing, fig. 10c);
/// returns a new texture. Operations apply in the order: band gains, lowpass, highpass,
/// contrast, anisotropy, rotate, as `pistex edit`.
///
/// band_gains: {band: gain} or [(band, gain), ...], gain >= 0 scales the band's amplitude (band 0
/// the finest). lowpass=B keeps band B and coarser ones, highpass=B band B and finer ones.
/// contrast=C > 0 scales the histogram's spread around its median. anisotropy=S >= 0 scales a
/// directional model's direction contrast (0 isotropic); rotate=DEG turns its orientation (from
/// +x towards +y, y down).
///
/// A Material is edited as a whole (its maps' decorrelated channels) and gives a Material, where
/// the library supports it; otherwise InputError says what it does not take.
///
/// Raises InputError (a ValueError) for a band beyond the model's or a value out of range.
#[pyfunction]
#[pyo3(signature = (texture, *, band_gains = None, lowpass = None, highpass = None, contrast = None, anisotropy = None, rotate = None))]
#[expect(clippy::too_many_arguments, reason = "Python keyword arguments")]
fn edit(
    py: Python<'_>,
    texture: &Bound<'_, PyAny>,
    band_gains: Option<&Bound<'_, PyAny>>,
    lowpass: Option<usize>,
    highpass: Option<usize>,
    contrast: Option<f32>,
    anisotropy: Option<f32>,
    rotate: Option<f64>,
) -> PyResult<Py<PyAny>> {
    let (source, is_material) = model_of(texture, "texture")?;
    let band_gains: Vec<(usize, f32)> = match band_gains {
        None => Vec::new(),
        Some(g) => match g.cast::<PyDict>() {
            Ok(d) => d.items().extract(),
            Err(_) => g.extract(),
        }
        .map_err(|_| errors::input("band_gains must be {band: gain} or [(band, gain), ...]"))?,
    };
    let edit = Edit {
        band_gains,
        lowpass,
        highpass,
        contrast,
        anisotropy,
        rotate,
    };
    let what = if is_material { "material" } else { "texture" };
    let edited = py
        .detach(|| pistex::edit::apply(source, &edit).and_then(|m| Loaded::of(m, is_material)))
        .map_err(|e| errors::library(&e, &format!("cannot edit the {what}"), None))?;
    edited.into_py(py)
}

/// The model of a Texture or Material argument, and whether it is a Material.
fn model_of<'a>(value: &'a Bound<'_, PyAny>, what: &str) -> PyResult<(&'a Model, bool)> {
    if let Ok(t) = value.cast::<PyTexture>() {
        return Ok((t.get().texture.model(), false));
    }
    if let Ok(m) = value.cast::<PyMaterial>() {
        return Ok((m.get().material.model(), true));
    }
    Err(errors::input(format!(
        "the {what} must be a pistex.Texture or pistex.Material, not {}",
        photo::type_name(value)
    )))
}

/// The texture between a (t = 0) and b (t = 1), morphed as in the paper's fig. 12 (band weights,
/// histograms and colour rotation interpolated); t = 0 and t = 1 give a and b exactly. As
/// `pistex morph A B -t T`.
///
/// Two Materials (with the same maps) give a Material, where the library supports it; otherwise
/// InputError says what it does not take.
///
/// Raises InputError (a ValueError) for t outside 0..1 or a grey and a colour model.
#[pyfunction]
fn morph(
    py: Python<'_>,
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    t: f32,
) -> PyResult<Py<PyAny>> {
    let (a, a_material) = model_of(a, "first model (a)")?;
    let (b, b_material) = model_of(b, "second model (b)")?;
    if a_material != b_material {
        return Err(errors::input(
            "cannot morph a Texture with a Material; load both as materials (pistex.load(..., material=True)) or both as textures",
        ));
    }
    let what = if a_material { "materials" } else { "textures" };
    let morphed = py
        .detach(|| pistex::edit::morph(a, b, t).and_then(|m| Loaded::of(m, a_material)))
        .map_err(|e| errors::library(&e, &format!("cannot morph the {what}"), None))?;
    morphed.into_py(py)
}

/// The quality report of a candidate image (for example a render) against a photo, as a dict:
/// band energy errors in dB, histogram distances, colour covariance error, periodicity,
/// anisotropy and direction statistics, every error 0 for a perfect match (docs/QUALITY.md).
/// Both are paths or arrays as `analyze` takes them; the same keys and values as
/// `pistex compare --json`. Releases the GIL while it works.
#[pyfunction]
fn compare<'py>(
    py: Python<'py>,
    photo: &Bound<'py, PyAny>,
    candidate: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyAny>> {
    let a = photo::read(py, photo, "photo")?;
    let b = photo::read(py, candidate, "candidate")?;
    let (pa, pb) = (&a.example, &b.example);
    let report = py
        .detach(|| {
            pistex::measure::compare(
                pa.pixels(),
                [pa.width(), pa.height()],
                pb.pixels(),
                [pb.width(), pb.height()],
            )
        })
        .map_err(|e| {
            errors::library(
                &e,
                &format!("cannot compare {} with {}", a.name, b.name),
                None,
            )
        })?;
    let text = serde_json::to_string(&report).map_err(|e| errors::input(e.to_string()))?;
    from_json_text(py, &text)
}

/// The model a pickle's model file `json` gives with `from_json`, without the GIL.
fn unpickle<T: Send>(
    py: Python<'_>,
    json: &str,
    from_json: impl FnOnce(&str) -> pistex::Result<T> + Send,
) -> PyResult<T> {
    py.detach(|| from_json(json))
        .map_err(|e| errors::library(&e, "failed to read model (pickle)", None))
}

/// Rebuilds a pickled texture.
#[pyfunction]
fn _restore(py: Python<'_>, json: &str, period: Option<u32>) -> PyResult<PyTexture> {
    let t = PyTexture::new(unpickle(py, json, Texture::from_json)?);
    match period {
        Some(p) => t.tileable_of(py, p),
        None => Ok(t),
    }
}

/// Rebuilds a pickled material.
#[pyfunction]
fn _restore_material(py: Python<'_>, json: &str, period: Option<u32>) -> PyResult<PyMaterial> {
    let m = PyMaterial::new(unpickle(py, json, Material::from_json)?);
    match period {
        Some(p) => m.tileable_of(py, p),
        None => Ok(m),
    }
}

#[pymodule]
fn _pistex(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTexture>()?;
    m.add_class::<PyMaterial>()?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(analyze_maps, m)?)?;
    m.add_function(wrap_pyfunction!(_restore_material, m)?)?;
    m.add_function(wrap_pyfunction!(edit, m)?)?;
    m.add_function(wrap_pyfunction!(morph, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(_restore, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
