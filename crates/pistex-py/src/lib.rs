//! `pistex._pistex`, the native part of the Python package `pistex`: analysis, models, editing,
//! morphing and comparison through the `pistex` crate. The pure-Python part (`python/pistex/`)
//! adds the exceptions and the dask scale-out. Long calls release the GIL.

mod errors;
mod photo;
mod texture;

use std::path::PathBuf;

use pistex::edit::Edit;
use pistex::{AnalysisParams, Texture};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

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
/// histogram_iterations (0..8), tile_size_3d (even, 8..256), harmonics (0..16; 0 isotropic).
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

/// Loads a texture from a model file (docs/FORMAT.md): `source` is a path (str or os.PathLike)
/// or the JSON text itself (a str starting with "{"), as Texture.to_json() gives it.
///
/// Raises FileError (an OSError) for a file that cannot be read, InputError (a ValueError) for
/// a model that is not valid.
#[pyfunction]
fn load(py: Python<'_>, source: &Bound<'_, PyAny>) -> PyResult<PyTexture> {
    if let Ok(s) = source.cast::<PyString>() {
        let text: String = s.extract()?;
        if text.trim_start().starts_with('{') {
            let texture = py
                .detach(|| Texture::from_json(&text))
                .map_err(|e| errors::library(&e, "failed to read model (JSON text)", None))?;
            return Ok(PyTexture::new(texture));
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
    let texture = py.detach(|| {
        let meta = std::fs::metadata(&path)?;
        if meta.len() > MAX_MODEL_BYTES {
            return Ok(Err(format!(
                "{context}: file is {} bytes; model files are at most {MAX_MODEL_BYTES} bytes",
                meta.len()
            )));
        }
        let text = std::fs::read_to_string(&path)?;
        Texture::from_json(&text).map(Ok)
    });
    match texture.map_err(fail)? {
        Ok(t) => Ok(PyTexture::new(t)),
        Err(message) => Err(errors::input(message)),
    }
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
/// Raises InputError (a ValueError) for a band beyond the model's or a value out of range.
#[pyfunction]
#[pyo3(signature = (texture, *, band_gains = None, lowpass = None, highpass = None, contrast = None, anisotropy = None, rotate = None))]
#[expect(clippy::too_many_arguments, reason = "Python keyword arguments")]
fn edit(
    py: Python<'_>,
    texture: &PyTexture,
    band_gains: Option<&Bound<'_, PyAny>>,
    lowpass: Option<usize>,
    highpass: Option<usize>,
    contrast: Option<f32>,
    anisotropy: Option<f32>,
    rotate: Option<f64>,
) -> PyResult<PyTexture> {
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
    let source = &texture.texture;
    let edited = py
        .detach(|| pistex::edit::apply(source.model(), &edit).and_then(Texture::from_model))
        .map_err(|e| errors::library(&e, "cannot edit the texture", None))?;
    Ok(PyTexture::new(edited))
}

/// The texture between a (t = 0) and b (t = 1), morphed as in the paper's fig. 12 (band weights,
/// histograms and colour rotation interpolated); t = 0 and t = 1 give a and b exactly. As
/// `pistex morph A B -t T`.
///
/// Raises InputError (a ValueError) for t outside 0..1 or a grey and a colour model.
#[pyfunction]
fn morph(py: Python<'_>, a: &PyTexture, b: &PyTexture, t: f32) -> PyResult<PyTexture> {
    let (a, b) = (&a.texture, &b.texture);
    let morphed = py
        .detach(|| pistex::edit::morph(a.model(), b.model(), t).and_then(Texture::from_model))
        .map_err(|e| errors::library(&e, "cannot morph the textures", None))?;
    Ok(PyTexture::new(morphed))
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

/// Rebuilds a pickled texture.
#[pyfunction]
fn _restore(py: Python<'_>, json: &str, period: Option<u32>) -> PyResult<PyTexture> {
    let texture = py
        .detach(|| Texture::from_json(json))
        .map_err(|e| errors::library(&e, "failed to read model (pickle)", None))?;
    let t = PyTexture::new(texture);
    match period {
        Some(p) => t.tileable_of(py, p),
        None => Ok(t),
    }
}

#[pymodule]
fn _pistex(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTexture>()?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(edit, m)?)?;
    m.add_function(wrap_pyfunction!(morph, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(_restore, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
