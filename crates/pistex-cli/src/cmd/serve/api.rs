//! The editor's API handlers (docs/EDITOR.md). Errors are `{"error": "..."}` with the message the
//! command line gives for the same problem.

use std::sync::Arc;

use anyhow::{Context, bail};
use axum::Json;
use axum::body::Bytes;
use axum::extract::{FromRequest, Multipart, Query, Request, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use pistex::edit::{Edit, apply};
use pistex::measure::compare as quality;
use pistex::noise::{Dims, NoiseKind, Tile};
use pistex::shader::{Binding, Entry, Lang, export, export_material};
use pistex::{AnalysisParams, Example, Frame, Material, Model, StructureMode, Texture};
use serde::Deserialize;
use serde_json::value::RawValue;

use super::Shared;
use crate::input::read_photo_bytes;
use crate::output::{PngOptions, write_png};
use crate::progress::Bar;

/// An error answer: a status and one line.
pub(crate) struct ApiError {
    status: StatusCode,
    message: String,
}

impl ApiError {
    fn bad(err: &anyhow::Error) -> Self {
        Self {
            status: StatusCode::BAD_REQUEST,
            message: crate::one_line(err),
        }
    }

    fn with(status: StatusCode, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
        }
    }

    pub(crate) fn not_found() -> Self {
        Self::with(StatusCode::NOT_FOUND, "no such page or API route")
    }

    /// A body that could not be read: over the size limit (413), cut off, or malformed.
    fn body(status: StatusCode, what: &str, detail: &str, limit: usize) -> Self {
        if status == StatusCode::PAYLOAD_TOO_LARGE {
            Self::with(
                status,
                format!(
                    "{what} is larger than the limit of {} MiB; `pistex serve --max-upload-mb N` raises it",
                    limit >> 20
                ),
            )
        } else {
            Self::with(status, format!("cannot read {what}: {detail}"))
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (
            self.status,
            Json(serde_json::json!({ "error": self.message })),
        )
            .into_response()
    }
}

type ApiResult<T> = Result<T, ApiError>;

/// Runs CPU work on the blocking pool, one job per core at a time.
async fn work<T: Send + 'static>(
    shared: &Shared,
    job: impl FnOnce() -> anyhow::Result<T> + Send + 'static,
) -> ApiResult<T> {
    let _permit = shared
        .work
        .acquire()
        .await
        .map_err(|_| ApiError::with(StatusCode::SERVICE_UNAVAILABLE, "server is stopping"))?;
    match tokio::task::spawn_blocking(job).await {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(ApiError::bad(&e)),
        Err(_) => Err(ApiError::with(
            StatusCode::INTERNAL_SERVER_ERROR,
            "internal error while working on the request",
        )),
    }
}

/// A file name fit for error messages: the last path part, printable, at most 80 characters.
fn clean_name(name: Option<&str>, fallback: &str) -> String {
    let base = name
        .and_then(|n| n.rsplit(['/', '\\']).next())
        .unwrap_or_default();
    let s: String = base.chars().filter(|c| !c.is_control()).take(80).collect();
    if s.trim().is_empty() {
        fallback.to_owned()
    } else {
        s
    }
}

fn too_slow(shared: &Shared) -> ApiError {
    ApiError::with(
        StatusCode::REQUEST_TIMEOUT,
        format!(
            "the request body took longer than {} s to arrive; `pistex serve --request-timeout S` allows more",
            shared.request_timeout.as_secs_f64()
        ),
    )
}

/// [`read_files`] within the request timeout.
async fn files(
    shared: &Shared,
    req: Request,
    default: &str,
) -> ApiResult<Vec<(String, String, Bytes)>> {
    tokio::time::timeout(shared.request_timeout, read_files(shared, req, default))
        .await
        .map_err(|_| too_slow(shared))?
}

/// Uploaded files by form field: a `multipart/form-data` body, or a raw body as the field
/// `default` named by the `X-Filename` header.
async fn read_files(
    shared: &Shared,
    req: Request,
    default: &str,
) -> ApiResult<Vec<(String, String, Bytes)>> {
    let limit = shared.max_upload;
    // Refuse an announced oversized body before reading any of it (a client that sent
    // `Expect: 100-continue` then sends nothing); a body without a length is cut off at the limit.
    let announced = req
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if announced.is_some_and(|n| n > limit as u64) {
        return Err(ApiError::body(
            StatusCode::PAYLOAD_TOO_LARGE,
            "the upload",
            "",
            limit,
        ));
    }
    let is_multipart = req
        .headers()
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.starts_with("multipart/form-data"));
    if !is_multipart {
        let name = clean_name(
            req.headers()
                .get("x-filename")
                .and_then(|v| v.to_str().ok()),
            "upload",
        );
        let bytes = Bytes::from_request(req, &())
            .await
            .map_err(|e| ApiError::body(e.status(), "the upload", &e.body_text(), limit))?;
        return Ok(vec![(default.to_owned(), name, bytes)]);
    }
    let mut form = Multipart::from_request(req, &())
        .await
        .map_err(|e| ApiError::body(e.status(), "the upload", &e.body_text(), limit))?;
    let mut out = Vec::new();
    loop {
        let field = form
            .next_field()
            .await
            .map_err(|e| ApiError::body(e.status(), "the upload", &e.body_text(), limit))?;
        let Some(field) = field else { break };
        let key = field.name().unwrap_or_default().to_owned();
        let name = clean_name(field.file_name(), &key);
        let bytes = field
            .bytes()
            .await
            .map_err(|e| ApiError::body(e.status(), "the upload", &e.body_text(), limit))?;
        out.push((key, name, bytes));
    }
    Ok(out)
}

/// The field `key` of an upload.
fn field(files: &mut Vec<(String, String, Bytes)>, key: &str) -> ApiResult<(String, Bytes)> {
    let i = files.iter().position(|f| f.0 == key).ok_or_else(|| {
        ApiError::with(
            StatusCode::BAD_REQUEST,
            format!("the upload has no file field `{key}`"),
        )
    })?;
    let (_, name, bytes) = files.swap_remove(i);
    Ok((name, bytes))
}

/// The query of `/api/analyze`: `pistex analyze --structure` and `--structure-size`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct AnalyzeQuery {
    #[serde(default)]
    structure: StructureMode,
    #[serde(default)]
    structure_size: Option<u32>,
}

/// `POST /api/analyze[?structure=auto|on|off][&structure_size=N]`: a photo (raw body or the
/// multipart field `photo`) → its model JSON, with a structure layer where `structure` asks for
/// one (`auto`, the default, as `pistex analyze`: where the photo's detail is not Gaussian).
pub(crate) async fn analyze(
    State(shared): State<Arc<Shared>>,
    req: Request,
) -> ApiResult<Response> {
    let query = Query::<AnalyzeQuery>::try_from_uri(req.uri()).map_err(|e| {
        ApiError::with(
            StatusCode::BAD_REQUEST,
            format!("bad analyze query: {}", e.body_text()),
        )
    })?;
    let mut up = files(&shared, req, "photo").await?;
    let (name, bytes) = field(&mut up, "photo")?;
    let json = work(&shared, move || {
        let example = read_photo_bytes(&bytes, &name)?;
        let mut params = AnalysisParams::default().with_structure(query.structure);
        if let Some(n) = query.structure_size {
            params.structure_size = n;
        }
        let texture = pistex::analyze_with(&example, &params)
            .with_context(|| format!("cannot analyse {name}"))?;
        // As the CLI writes it: with the solid's weights (the leakage they are fitted from is
        // measured once per server and configuration, then cached).
        Ok(texture.with_weights_3d().to_json())
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/json")], json).into_response())
}

/// A model with the editor's changes: a morph towards a second model, band gains, contrast.
/// Models travel as JSON objects (their 64-bit seeds kept exact).
#[derive(Deserialize)]
pub(crate) struct Edited {
    model: Box<RawValue>,
    #[serde(default)]
    morph: Option<MorphTo>,
    /// Gain per band, from band 0 (finest); 1 leaves a band as it is.
    #[serde(default)]
    band_gains: Vec<f32>,
    #[serde(default)]
    contrast: Option<f32>,
    /// Turn of the texture's orientation in degrees (directional models).
    #[serde(default)]
    rotate: Option<f64>,
    /// Direction contrast factor (directional models): 1 leaves it.
    #[serde(default)]
    anisotropy: Option<f32>,
    /// Whether the structure layer is kept (docs/METHOD.md §21); false gives the Gaussian model
    /// beneath it (`Texture::without_structure`), which takes the edits above.
    #[serde(default = "yes")]
    structure: bool,
}

fn yes() -> bool {
    true
}

#[derive(Deserialize)]
struct MorphTo {
    model: Box<RawValue>,
    t: f32,
}

/// The edit of a page's band gains (one per band, 1 leaves it) and contrast factor (1 leaves it):
/// only what changes the model.
fn gain_edit(band_gains: &[f32], contrast: Option<f32>) -> Edit {
    Edit {
        band_gains: band_gains
            .iter()
            .enumerate()
            .filter(|&(_, &g)| g != 1.0)
            .map(|(i, &g)| (i, g))
            .collect(),
        contrast: contrast.filter(|&c| c != 1.0),
        ..Edit::default()
    }
}

impl Edited {
    /// The edited texture, and whether the request's model has a structure layer (shown or not).
    fn texture_and_layer(&self) -> anyhow::Result<(Texture, bool)> {
        let mut model = Model::from_json(self.model.get()).context("failed to read model")?;
        let layer = model.structure.is_some();
        if layer && !self.structure {
            // The Gaussian model the layer was fitted over (`Texture::without_structure`): the
            // same model without the layer, every band at its full gain, format 2.
            model.structure = None;
            model.format = pistex::FORMAT;
        }
        if let Some(m) = &self.morph {
            let mut b =
                Model::from_json(m.model.get()).context("failed to read the second model")?;
            if !self.structure && b.structure.is_some() {
                b.structure = None;
                b.format = pistex::FORMAT;
            }
            model = pistex::edit::morph(&model, &b, m.t).context("cannot morph")?;
        }
        let edit = Edit {
            rotate: self.rotate.filter(|&r| r != 0.0),
            anisotropy: self.anisotropy.filter(|&a| a != 1.0),
            ..gain_edit(&self.band_gains, self.contrast)
        };
        if edit != Edit::default() {
            model = apply(&model, &edit).context("cannot edit")?;
        }
        Ok((Texture::from_model(model)?, layer))
    }

    /// The edited texture.
    fn texture(&self) -> anyhow::Result<Texture> {
        Ok(self.texture_and_layer()?.0)
    }
}

/// Reads a JSON body, with the parser's message on failure.
async fn json_body<T: serde::de::DeserializeOwned>(shared: &Shared, req: Request) -> ApiResult<T> {
    let limit = shared.max_upload;
    let bytes = tokio::time::timeout(shared.request_timeout, Bytes::from_request(req, &()))
        .await
        .map_err(|_| too_slow(shared))?
        .map_err(|e| ApiError::body(e.status(), "the request", &e.body_text(), limit))?;
    serde_json::from_slice(&bytes).map_err(|e| {
        ApiError::with(
            StatusCode::BAD_REQUEST,
            format!("malformed request JSON: {e}"),
        )
    })
}

#[derive(Deserialize)]
struct ViewRequest {
    texture: Edited,
    /// Screen pixels per exemplar pixel of the 2D view.
    #[serde(default = "one")]
    scale: f64,
}

fn one() -> f64 {
    1.0
}

/// `POST /api/view`: what the live WebGL2 view uploads for an edited model — the uniform words
/// (histogram curves filtered for the view's scale; the fragment shader fades the bands per pixel),
/// the tiles to fetch, and the edited model itself.
pub(crate) async fn view(State(shared): State<Arc<Shared>>, req: Request) -> ApiResult<Response> {
    let r: ViewRequest = json_body(&shared, req).await?;
    if !(r.scale.is_finite() && r.scale > 0.0) {
        return Err(ApiError::with(
            StatusCode::BAD_REQUEST,
            format!("scale = {} must be a finite number > 0", r.scale),
        ));
    }
    let body = work(&shared, move || {
        let (t, layer) = r.texture.texture_and_layer()?;
        let footprint = (1.0 / r.scale) as f32;
        let words_2d = if footprint > 1.0 {
            t.filtered_curves(footprint).shader_words()
        } else {
            t.shader_words()
        };
        let m = t.model();
        let (tile_rows, _) = t.shader_tile_2d();
        let direction = m.direction();
        let out = serde_json::json!({
            "model": t.to_json(),
            // The 2D tile texture: `tile_size` wide, `tile_rows` high (a tile per band for a
            // directional model: fetch it from /api/tile2d), and what identifies its content.
            "tile_rows": tile_rows,
            "tile_key": format!(
                "{}/{}/{}/{}",
                m.seed,
                m.tile_size,
                m.noise.name(),
                m.anisotropy.as_ref().map_or(String::new(), |a| serde_json::to_string(a).unwrap_or_default())
            ),
            "direction_deg": direction.map(|d| d.0),
            "direction_db": direction.map(|d| d.1),
            "words_2d": words_2d,
            "words_3d": t.shader_words(),
            "seed": m.seed.to_string(),
            "tile_size": m.tile_size,
            "tile_size_3d": m.tile_size_3d,
            "noise": m.noise.name(),
            "bands": m.bands(),
            "channels": m.channels.len(),
            // The structure layer: whether the request's model has one, whether this texture
            // shows it, and its detail texture's mip levels (fetch them from /api/detail).
            "layer": layer,
            "structure": t.has_structure(),
            "detail_sizes": t.structure().map(|(layer, _)| {
                let [w, h] = layer.size();
                (0..layer.placement().levels)
                    .map(|l| [w >> l, h >> l])
                    .collect::<Vec<_>>()
            }),
        });
        Ok(out.to_string())
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/json")], body).into_response())
}

#[derive(Deserialize)]
struct RenderRequest {
    texture: Edited,
    width: u32,
    height: u32,
    #[serde(default = "one")]
    scale: f64,
    #[serde(default)]
    origin: [f64; 2],
    /// Depth of a slice of the solid texture.
    #[serde(default)]
    z: Option<f64>,
}

/// `POST /api/render`: an edited model → an 8-bit PNG, rendered on the CPU as `pistex render` does.
pub(crate) async fn render(State(shared): State<Arc<Shared>>, req: Request) -> ApiResult<Response> {
    let r: RenderRequest = json_body(&shared, req).await?;
    let max = shared.max_render_pixels;
    let png = work(&shared, move || {
        let px = u64::from(r.width) * u64::from(r.height);
        if px == 0 || px > max {
            bail!(
                "render of {}x{} px is outside 1..={max} pixels; `pistex serve --max-megapixels N` raises the limit",
                r.width,
                r.height
            );
        }
        let t = r.texture.texture()?;
        let frame = Frame::new(r.width, r.height)
            .with_origin(r.origin)
            .with_scale(r.scale)
            .with_z(r.z);
        frame.validate()?;
        let mut out = Vec::new();
        write_png(
            &crate::output::Rows::Cpu(&t),
            &frame,
            &mut out,
            PngOptions::default(),
            &Bar::new(true, "render", 0),
        )?;
        Ok(out)
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "image/png")], png).into_response())
}

#[derive(Deserialize)]
struct ShaderRequest {
    texture: Edited,
    lang: String,
    #[serde(default = "fragment")]
    entry: String,
    #[serde(default)]
    bind: bool,
}

fn fragment() -> String {
    "fragment".to_owned()
}

/// `POST /api/shader`: `pistex shader` for an edited model (the live view takes the bound GLSL ES
/// fragment and solid entries).
pub(crate) async fn shader(State(shared): State<Arc<Shared>>, req: Request) -> ApiResult<Response> {
    let r: ShaderRequest = json_body(&shared, req).await?;
    let code = work(&shared, move || {
        let lang: Lang = r.lang.parse()?;
        let entry: Entry = r.entry.parse()?;
        let binding = if r.bind {
            Binding::Bound
        } else {
            Binding::Baked
        };
        let t = r.texture.texture()?;
        Ok((export(&t, lang, entry, binding)?, lang == Lang::Spv))
    })
    .await?;
    let kind = if code.1 {
        "application/octet-stream"
    } else {
        "text/plain; charset=utf-8"
    };
    Ok(([(header::CONTENT_TYPE, kind)], code.0).into_response())
}

#[derive(Deserialize)]
pub(crate) struct TileQuery {
    seed: u64,
    size: u32,
    #[serde(default = "two")]
    dims: u32,
    #[serde(default)]
    noise: NoiseKind,
}

fn two() -> u32 {
    2
}

/// `GET /api/tile?seed=S&size=N[&dims=3][&noise=isotropic]`: the noise tile as little-endian `f32`, texel (x, y, z)
/// at `x + n·(y + n·z)` (the files `pistex shader` writes beside a shader).
pub(crate) async fn tile(
    State(shared): State<Arc<Shared>>,
    query: Result<Query<TileQuery>, axum::extract::rejection::QueryRejection>,
) -> ApiResult<Response> {
    let Query(q) = query.map_err(|e| {
        ApiError::with(
            StatusCode::BAD_REQUEST,
            format!("bad tile query: {}", e.body_text()),
        )
    })?;
    let dims = match q.dims {
        2 => Dims::Two,
        3 => Dims::Three,
        _ => Dims::Two,
    };
    if !matches!(q.dims, 2 | 3) || !dims.is_valid_tile_size(q.size) {
        return Err(ApiError::with(
            StatusCode::BAD_REQUEST,
            format!(
                "tile dims = {} size = {}: dims must be 2 or 3 and size one of the {}",
                q.dims,
                q.size,
                dims.tile_sizes()
            ),
        ));
    }
    let bytes = work(&shared, move || {
        let t = Tile::shared(q.seed, q.size, dims, q.noise)?;
        Ok(t.data()
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>())
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response())
}

#[derive(Deserialize)]
struct Tile2dRequest {
    texture: Edited,
}

/// `POST /api/tile2d`: an edited model → its 2D tile texture as little-endian `f32`
/// (`tile_size` wide, `tile_rows` of `/api/view` high: one tile per band, stacked, for a
/// directional model), as `pistex shader` writes it beside a shader.
pub(crate) async fn tile2d(State(shared): State<Arc<Shared>>, req: Request) -> ApiResult<Response> {
    let r: Tile2dRequest = json_body(&shared, req).await?;
    let bytes = work(&shared, move || {
        let t = r.texture.texture()?;
        let (_, data) = t.shader_tile_2d();
        Ok(data
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>())
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response())
}

/// `POST /api/detail` `{"texture": T}`: the structure layer's detail texture of the edited model
/// (binding 5 of the shader, docs/SHADERS.md), every mip level's RGBA texels as little-endian
/// `f32`, level 0 (finest) first, rows top first (the sizes are `detail_sizes` of `/api/view`), as
/// `pistex shader` writes `OUT.detail.f32`. A 400 for a texture without the layer.
pub(crate) async fn detail(State(shared): State<Arc<Shared>>, req: Request) -> ApiResult<Response> {
    let r: Tile2dRequest = json_body(&shared, req).await?;
    let bytes = work(&shared, move || {
        let t = r.texture.texture()?;
        let Some(levels) = t.shader_detail() else {
            bail!("the texture has no structure layer, so no detail texture");
        };
        Ok(levels
            .iter()
            .flat_map(|l| l.texels.iter().flatten())
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>())
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response())
}

/// `POST /api/compare`: multipart `photo` and `candidate` images → the `pistex compare --json`
/// report.
pub(crate) async fn compare(
    State(shared): State<Arc<Shared>>,
    req: Request,
) -> ApiResult<Response> {
    let mut up = files(&shared, req, "photo").await?;
    let (photo_name, photo) = field(&mut up, "photo")?;
    let (cand_name, cand) = field(&mut up, "candidate")?;
    let body = work(&shared, move || {
        let p: Example = read_photo_bytes(&photo, &photo_name)?;
        let c: Example = read_photo_bytes(&cand, &cand_name)?;
        let r = quality(
            p.pixels(),
            [p.width(), p.height()],
            c.pixels(),
            [c.width(), c.height()],
        )?;
        Ok(serde_json::to_string(&r)?)
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/json")], body).into_response())
}

#[derive(Deserialize)]
struct MaterialRequest {
    /// A material's model (`pistex analyze --map …`) or a photo's.
    model: Box<RawValue>,
    /// Gain per band, from band 0 (finest); 1 leaves a band as it is. Only where the library
    /// edits materials (`edits` of the answer).
    #[serde(default)]
    band_gains: Vec<f32>,
    /// Contrast factor: 1 leaves it. Only where the library edits materials.
    #[serde(default)]
    contrast: Option<f32>,
}

impl MaterialRequest {
    /// The model, with the band gains and contrast applied.
    fn model(&self) -> anyhow::Result<Model> {
        let model = Model::from_json(self.model.get()).context("failed to read model")?;
        let edit = gain_edit(&self.band_gains, self.contrast);
        if edit == Edit::default() {
            return Ok(model);
        }
        apply(&model, &edit).context("cannot edit the material")
    }
}

/// The material of a request, with the CLI's message on failure.
fn material_of(r: &MaterialRequest) -> anyhow::Result<Material> {
    Material::from_model(r.model()?).context("failed to read model")
}

/// Whether the library applies `edit` to `model` (materials are edited where `pistex edit`
/// takes them).
fn edits(model: &Model, edit: &Edit) -> bool {
    apply(model, edit).is_ok()
}

/// `POST /api/material` `{"model": …, "band_gains": […], "contrast": C}`: what the editor's material view needs
/// to draw the maps — the GLSL ES fragment shader of the (edited) material (numbers baked in; one
/// colour target per map, then the normal), the maps' names and channel counts, the normal's
/// green sign (1 OpenGL, −1 DirectX), the tiles' sizes (the texels come from
/// `/api/material-tiles`), the band count and which edits the material takes (`edits`:
/// `band_gains`, `contrast`, true where `pistex edit` takes them for this model).
pub(crate) async fn material(
    State(shared): State<Arc<Shared>>,
    req: Request,
) -> ApiResult<Response> {
    let r: MaterialRequest = json_body(&shared, req).await?;
    let body = work(&shared, move || {
        let m = material_of(&r)?;
        let shader = export_material(&m, Lang::GlslEs, Entry::Fragment, Binding::Baked)
            .context("cannot export the material's shader")?;
        let (rows, _) = m.shader_tile_2d();
        let (_, convention) = m.normal_defaults();
        let model = m.model();
        let gains = Edit {
            band_gains: vec![(0, 1.0)],
            ..Edit::default()
        };
        let contrast = Edit {
            contrast: Some(1.0),
            ..Edit::default()
        };
        Ok(serde_json::json!({
            "shader": String::from_utf8_lossy(&shader),
            "maps": m.maps().iter().map(|i| serde_json::json!({"name": i.name, "channels": i.channels})).collect::<Vec<_>>(),
            "normal_green": if convention == pistex::NormalConvention::DirectX { -1 } else { 1 },
            "tile_size": model.tile_size,
            "tile_rows": rows,
            "tile_size_3d": m.shader_tile_3d().size(),
            "bands": model.bands(),
            "edits": {"band_gains": edits(model, &gains), "contrast": edits(model, &contrast)},
        })
        .to_string())
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/json")], body).into_response())
}

/// `POST /api/material-tiles` `{"model": …}`: the material shader's 2D tile texels then its 3D
/// tile's, little-endian `f32` (the sizes `/api/material` gives).
pub(crate) async fn material_tiles(
    State(shared): State<Arc<Shared>>,
    req: Request,
) -> ApiResult<Response> {
    let r: MaterialRequest = json_body(&shared, req).await?;
    let bytes = work(&shared, move || {
        let m = material_of(&r)?;
        let (_, t2) = m.shader_tile_2d();
        Ok(t2
            .iter()
            .chain(m.shader_tile_3d().data())
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>())
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response())
}
