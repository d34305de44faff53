//! The held-out-half protocol (docs/QUALITY.md, "Held-out halves"):
//!
//! ```text
//! cargo run --release -p pistex-bench --example heldout -- [OPTIONS] [PHOTOS...]
//! ```
//!
//! Each photo is split into its top half, the only input of every candidate, and its bottom half,
//! the unseen reference. Candidates of twice the half's width and height are compared with the
//! bottom half by [`pistex::measure::compare`]:
//!
//! - `floor`: the top half itself, the photo's own variation from one half to the other;
//! - `pistex`: the default analysis of the top half without the structure layer (the Gaussian
//!   model), rendered at an origin the analysis never renders, at scale 1;
//! - `pistex+structure` (`--structure`): the same with the structure layer on, and `pistex auto`
//!   with `--structure auto`, the default (the layer where the half's detail has edges);
//! - `texture-synthesis`: Embark's texture-synthesis with the top half as its example, its default
//!   settings and a fixed seed.
//!
//! Renders are stored as 8-bit values, as a PNG written by `pistex render` stores them. The output
//! is a markdown table per photo and candidate, then the means per class of photo with the
//! ratios to the floor that the quality goals use.
//!
//! Options: `--structure` adds the structured row; `--large` also measures the periodicity of
//! 4096² pistex renders; `--no-peer` skips texture-synthesis (it takes minutes per large photo);
//! `--save DIR` writes every candidate as a PNG. With no photos, every PNG of `testdata/`.

use pistex::measure::{Comparison, compare, periodicity};
use pistex::{AnalysisParams, Example, Frame, StructureMode, Texture};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Where the renders start: far from the frame at the origin that the analysis renders.
const ORIGIN: [f64; 2] = [20000.0, -30000.0];
/// Seed of texture-synthesis (with more than one thread, its output still varies a little from run
/// to run).
const PEER_SEED: u64 = 1;
/// Side of the large renders of `--large`.
const LARGE: u32 = 4096;

/// First words of photo names whose photos are of objects (stones, bricks, leaves, burls, blades,
/// clods): the structure goals apply to them.
const OBJECTS: [&str; 9] = [
    "gravel",
    "pebbles",
    "rock",
    "brick",
    "flagstone",
    "walnut",
    "bark",
    "grass",
    "soil",
];
/// First words of photo names whose photos have no objects (grains finer than a few pixels,
/// ripples, grain lines).
const WITHOUT: [&str; 3] = ["sand", "asphalt", "wood"];

/// The goals of docs/QUALITY.md "Held-out halves", against the floor.
const GOAL_BAND_DB: f64 = 0.2;
const GOAL_W1: f64 = 1.15;
const GOAL_COV: f64 = 1.15;
const GOAL_KURTOSIS: f64 = 1.3;
const GOAL_PERIODICITY: f64 = 0.05;

struct Options {
    structure: bool,
    large: bool,
    peer: bool,
    save: Option<PathBuf>,
    photos: Vec<PathBuf>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Class {
    Objects,
    Without,
    Unclassed,
}

impl Class {
    fn of(name: &str) -> Self {
        let first = name.split(['_', '-', '.']).next().unwrap_or(name);
        if OBJECTS.contains(&first) {
            Self::Objects
        } else if WITHOUT.contains(&first) {
            Self::Without
        } else {
            Self::Unclassed
        }
    }

    fn label(self) -> &'static str {
        match self {
            Self::Objects => "objects",
            Self::Without => "without",
            Self::Unclassed => "-",
        }
    }
}

/// An RGB image in memory.
struct Image {
    width: u32,
    height: u32,
    pixels: Vec<[f32; 3]>,
}

impl Image {
    fn rows(&self, from: u32, count: u32) -> Self {
        let w = self.width as usize;
        let (a, b) = (from as usize * w, (from + count) as usize * w);
        Self {
            width: self.width,
            height: count,
            pixels: self.pixels[a..b].to_vec(),
        }
    }

    /// The image as an 8-bit PNG written by `pistex render` stores it (clamped, rounded).
    fn quantised(mut self) -> Self {
        for p in &mut self.pixels {
            *p = p.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() / 255.0);
        }
        self
    }

    fn rgb8(&self) -> Vec<u8> {
        self.pixels
            .iter()
            .flat_map(|p| p.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
            .collect()
    }

    fn png(&self) -> Result<Vec<u8>, String> {
        use pistex::image::ImageEncoder;
        let mut png = Vec::new();
        pistex::image::codecs::png::PngEncoder::new(&mut png)
            .write_image(
                &self.rgb8(),
                self.width,
                self.height,
                pistex::image::ExtendedColorType::Rgb8,
            )
            .map_err(|e| e.to_string())?;
        Ok(png)
    }
}

/// One candidate of one photo, measured.
struct Row {
    photo: String,
    class: Class,
    candidate: &'static str,
    comparison: Comparison,
    /// Periodicity of a [`LARGE`]² render minus the bottom half's (`--large`, pistex only).
    periodicity_large: Option<f64>,
    seconds: f64,
}

impl Row {
    fn periodicity_gap(&self) -> f64 {
        self.comparison.periodicity_candidate - self.comparison.periodicity_photo
    }
}

/// The subband kurtosis gaps of a comparison, of the luminance and per RGB channel (docs/QUALITY.md,
/// "The statistics"); `None` where the images are too small for the pyramid.
fn kurtosis_gap(c: &Comparison) -> [Option<f64>; 2] {
    [c.kurtosis_gap, c.kurtosis_gap_channels].map(|k| k.is_finite().then_some(k))
}

fn fmt_kurtosis(k: [Option<f64>; 2]) -> String {
    match k {
        [None, None] => "-".into(),
        [a, b] => format!("{} / {}", fmt_opt(a, 3), fmt_opt(b, 3)),
    }
}

/// The analysis of a pistex candidate: the default one, with the structure layer `structure`.
fn params(structure: StructureMode) -> AnalysisParams {
    AnalysisParams {
        structure,
        ..AnalysisParams::default()
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("heldout: {e}");
            ExitCode::FAILURE
        }
    }
}

fn parse_args() -> Result<Options, String> {
    let mut options = Options {
        structure: false,
        large: false,
        peer: true,
        save: None,
        photos: Vec::new(),
    };
    let mut args = std::env::args_os().skip(1);
    while let Some(arg) = args.next() {
        match arg.to_str() {
            Some("--structure") => options.structure = true,
            Some("--large") => options.large = true,
            Some("--no-peer") => options.peer = false,
            Some("--save") => {
                let dir = args.next().ok_or("--save needs a directory")?;
                options.save = Some(PathBuf::from(dir));
            }
            Some(flag) if flag.starts_with("--") => {
                return Err(format!(
                    "unknown option {flag} (options: --structure, --large, --no-peer, --save DIR)"
                ));
            }
            _ => options.photos.push(PathBuf::from(arg)),
        }
    }
    if options.photos.is_empty() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata");
        let entries = std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let mut photos: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "png"))
            .collect();
        photos.sort();
        options.photos = photos;
    }
    Ok(options)
}

/// Every photo decoded and checked before anything is measured, so that a bad file stops the run
/// before any output.
fn load(paths: &[PathBuf]) -> Result<Vec<(String, Image)>, String> {
    let min = pistex::MIN_EXAMPLE_SIZE;
    paths
        .iter()
        .map(|path| {
            let example = Example::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
            let (width, height) = (example.width(), example.height());
            if width < min || height / 2 < min {
                return Err(format!(
                    "{}: {width}×{height} is too small: each half must be at least {min}×{min}",
                    path.display()
                ));
            }
            let name = path.file_stem().map_or_else(
                || path.display().to_string(),
                |s| s.to_string_lossy().into(),
            );
            let image = Image {
                width,
                height,
                pixels: example.pixels().to_vec(),
            };
            Ok((name, image))
        })
        .collect()
}

fn render(texture: &Texture, width: u32, height: u32) -> Result<Image, String> {
    let frame = Frame::new(width, height).with_origin(ORIGIN);
    let pixels = texture.render(&frame).map_err(|e| e.to_string())?;
    Ok(Image {
        width,
        height,
        pixels,
    }
    .quantised())
}

/// texture-synthesis with `top` as its example, at `width × height`.
fn peer(top: &Image, width: u32, height: u32) -> Result<Image, String> {
    let png = top.png()?;
    let session = texture_synthesis::Session::builder()
        .add_example(texture_synthesis::Example::new(
            texture_synthesis::ImageSource::Memory(&png),
        ))
        .output_size(texture_synthesis::Dims::new(width, height))
        .seed(PEER_SEED)
        .build()
        .map_err(|e| format!("texture-synthesis: {e}"))?;
    let out = session.run(None).into_image().to_rgb8();
    let pixels = out
        .pixels()
        .map(|p| p.0.map(|v| f32::from(v) / 255.0))
        .collect();
    Ok(Image {
        width: out.width(),
        height: out.height(),
        pixels,
    })
}

fn run() -> Result<(), String> {
    let options = parse_args()?;
    let photos = load(&options.photos)?;
    if let Some(dir) = &options.save {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let mut rows = Vec::new();
    for (name, photo) in &photos {
        let half = photo.height / 2;
        let top = photo.rows(0, half);
        let bottom = photo.rows(half, half);
        let (w2, h2) = (2 * top.width, 2 * half);
        let class = Class::of(name);
        let top_example =
            Example::from_rgb(top.width, half, top.pixels.clone()).map_err(|e| e.to_string())?;
        let own_periodicity =
            periodicity(&bottom.pixels, bottom.width, half).map_err(|e| e.to_string())?;

        let mut candidates: Vec<(&'static str, Option<AnalysisParams>)> = vec![
            ("floor", None),
            ("pistex", Some(params(StructureMode::Off))),
        ];
        if options.structure {
            candidates.push(("pistex+structure", Some(params(StructureMode::On))));
            candidates.push(("pistex auto", Some(params(StructureMode::Auto))));
        }
        if options.peer {
            candidates.push(("texture-synthesis", None));
        }
        for (candidate, params) in candidates {
            let start = Instant::now();
            let (image, texture) = match (candidate, params) {
                ("floor", _) => (top.rows(0, half), None),
                (_, Some(params)) => {
                    let texture = pistex::analyze_with(&top_example, &params)
                        .map_err(|e| format!("{name}: {e}"))?;
                    (render(&texture, w2, h2)?, Some(texture))
                }
                _ => (
                    peer(&top, w2, h2).map_err(|e| format!("{name}: {e}"))?,
                    None,
                ),
            };
            let seconds = start.elapsed().as_secs_f64();
            let periodicity_large = match texture {
                Some(texture) if options.large => {
                    let large = render(&texture, LARGE, LARGE)?;
                    let p = periodicity(&large.pixels, LARGE, LARGE).map_err(|e| e.to_string())?;
                    Some(p - own_periodicity)
                }
                _ => None,
            };
            eprintln!("{name} {candidate}: {seconds:.1} s");
            if let Some(dir) = &options.save {
                let path = dir.join(format!("{name}-{candidate}.png"));
                std::fs::write(&path, image.png()?)
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
            let comparison = compare(
                &bottom.pixels,
                [bottom.width, half],
                &image.pixels,
                [image.width, image.height],
            )
            .map_err(|e| format!("{name}: {e}"))?;
            rows.push(Row {
                photo: name.clone(),
                class,
                candidate,
                comparison,
                periodicity_large,
                seconds,
            });
        }
    }
    print_rows(&rows, options.large);
    print_summary(&rows, options.large);
    Ok(())
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.digits$}"))
}

fn fmt_signed(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:+.3}"))
}

fn print_rows(rows: &[Row], large: bool) {
    println!("Held-out halves: analyse the top half, render 2x at origin {ORIGIN:?}, compare with");
    println!("the bottom half (band error dB, W1, covariance error, periodicity − the bottom's,");
    println!("subband kurtosis gap).");
    println!();
    println!(
        "Photos with objects: names starting with {}.",
        OBJECTS.join(", ")
    );
    println!(
        "Photos without objects: names starting with {}.",
        WITHOUT.join(", ")
    );
    println!();
    let large_head = if large {
        " | periodicity 4096² |"
    } else {
        " |"
    };
    println!(
        "| photo | class | candidate | band dB | W1 | cov | periodicity | kurtosis gap (Y / RGB) | s{large_head}"
    );
    let large_rule = if large { "---|" } else { "" };
    println!("|---|---|---|---|---|---|---|---|---|{large_rule}");
    for r in rows {
        let c = &r.comparison;
        let large_cell = if large {
            format!(" {} |", fmt_signed(r.periodicity_large))
        } else {
            String::new()
        };
        println!(
            "| {} | {} | {} | {:.2} | {:.2} | {:.3} | {:+.3} | {} | {} |{large_cell}",
            r.photo,
            r.class.label(),
            r.candidate,
            c.mean_band_error_db,
            c.mean_wasserstein,
            c.covariance_error,
            r.periodicity_gap(),
            fmt_kurtosis(kurtosis_gap(c)),
            if r.candidate == "floor" {
                "-".to_string()
            } else {
                format!("{:.1}", r.seconds)
            },
        );
    }
    let mut candidates: Vec<&'static str> = Vec::new();
    for r in rows.iter().filter(|r| r.candidate != "floor") {
        if !candidates.contains(&r.candidate) {
            candidates.push(r.candidate);
        }
    }
    let totals: Vec<String> = candidates
        .into_iter()
        .map(|candidate| {
            let total: f64 = rows
                .iter()
                .filter(|r| r.candidate == candidate)
                .map(|r| r.seconds)
                .sum();
            format!("{candidate} {total:.1}")
        })
        .collect();
    println!();
    println!(
        "Seconds in all (analysis and 2x render, or synthesis; {} threads): {}.",
        rayon::current_num_threads(),
        totals.join(", ")
    );
}

/// Means of one candidate over a set of photos.
struct Means {
    count: usize,
    band: f64,
    w1: f64,
    cov: f64,
    periodicity_max: f64,
    /// The largest [`Row::periodicity_large`], where every row has one.
    periodicity_large_max: Option<f64>,
    /// Means of [`kurtosis_gap`] over the photos that have it.
    kurtosis: [Option<f64>; 2],
}

impl Means {
    fn of<'a>(rows: impl Iterator<Item = &'a Row>) -> Option<Self> {
        let rows: Vec<&Row> = rows.collect();
        if rows.is_empty() {
            return None;
        }
        let n = rows.len() as f64;
        let mean = |f: &dyn Fn(&Row) -> f64| rows.iter().map(|r| f(r)).sum::<f64>() / n;
        let kurtosis = [0, 1].map(|i| {
            let k: Vec<f64> = rows
                .iter()
                .filter_map(|r| kurtosis_gap(&r.comparison)[i])
                .collect();
            (!k.is_empty()).then(|| k.iter().sum::<f64>() / k.len() as f64)
        });
        Some(Self {
            count: rows.len(),
            band: mean(&|r| r.comparison.mean_band_error_db),
            w1: mean(&|r| r.comparison.mean_wasserstein),
            cov: mean(&|r| r.comparison.covariance_error),
            periodicity_max: rows
                .iter()
                .map(|r| r.periodicity_gap())
                .fold(f64::NEG_INFINITY, f64::max),
            periodicity_large_max: rows
                .iter()
                .map(|r| r.periodicity_large)
                .collect::<Option<Vec<f64>>>()
                .map(|p| p.into_iter().fold(f64::NEG_INFINITY, f64::max)),
            kurtosis,
        })
    }
}

fn print_summary(rows: &[Row], large: bool) {
    let mut candidates: Vec<&'static str> = Vec::new();
    for r in rows {
        if !candidates.contains(&r.candidate) {
            candidates.push(r.candidate);
        }
    }
    println!();
    println!(
        "Means per class (periodicity: the largest over the photos). In brackets, against the \
         floor: band dB − floor's (goal ≤ +{GOAL_BAND_DB}), W1, covariance and kurtosis ÷ floor's \
         (goals ≤ {GOAL_W1}, {GOAL_COV}, {GOAL_KURTOSIS}); periodicity goal ≤ +{GOAL_PERIODICITY}."
    );
    println!();
    let periodicity_head = if large {
        "periodicity 2x / 4096²"
    } else {
        "periodicity"
    };
    println!(
        "| photos | candidate | n | band dB | W1 | cov | {periodicity_head} | kurtosis gap (Y / RGB) | goals missed |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    // `None`: every photo.
    let classes = [
        ("with objects", Some(Class::Objects)),
        ("without objects", Some(Class::Without)),
        ("all", None),
    ];
    for (label, class) in classes {
        let in_class = |r: &&Row| class.is_none_or(|c| c == r.class);
        let Some(floor) = Means::of(
            rows.iter()
                .filter(in_class)
                .filter(|r| r.candidate == "floor"),
        ) else {
            continue;
        };
        for &candidate in &candidates {
            let Some(m) = Means::of(
                rows.iter()
                    .filter(in_class)
                    .filter(|r| r.candidate == candidate),
            ) else {
                continue;
            };
            let is_floor = candidate == "floor";
            let band_gap = m.band - floor.band;
            let w1_ratio = m.w1 / floor.w1;
            let cov_ratio = m.cov / floor.cov;
            let kurtosis_ratio =
                [0, 1].map(|i| m.kurtosis[i].zip(floor.kurtosis[i]).map(|(k, f)| k / f));
            let mut missed = Vec::new();
            if !is_floor {
                if band_gap > GOAL_BAND_DB {
                    missed.push("band");
                }
                if w1_ratio > GOAL_W1 {
                    missed.push("W1");
                }
                if cov_ratio > GOAL_COV {
                    missed.push("cov");
                }
                if m.periodicity_max > GOAL_PERIODICITY {
                    missed.push("periodicity");
                }
                if m.periodicity_large_max
                    .is_some_and(|p| p > GOAL_PERIODICITY)
                {
                    missed.push("periodicity 4096²");
                }
                if kurtosis_ratio[0].is_some_and(|k| k > GOAL_KURTOSIS) {
                    missed.push("kurtosis");
                }
            }
            let against = |v: String, rel: String| {
                if is_floor { v } else { format!("{v} ({rel})") }
            };
            println!(
                "| {label} | {candidate} | {} | {} | {} | {} | {}{} | {} | {} |",
                m.count,
                against(format!("{:.2}", m.band), format!("{band_gap:+.2}")),
                against(format!("{:.2}", m.w1), format!("×{w1_ratio:.2}")),
                against(format!("{:.3}", m.cov), format!("×{cov_ratio:.2}")),
                fmt_signed(Some(m.periodicity_max)),
                if large {
                    format!(" / {}", fmt_signed(m.periodicity_large_max))
                } else {
                    String::new()
                },
                [0, 1]
                    .map(|i| match (m.kurtosis[i], kurtosis_ratio[i]) {
                        (Some(k), Some(r)) => against(format!("{k:.3}"), format!("×{r:.2}")),
                        (k, _) => fmt_opt(k, 3),
                    })
                    .join(" / "),
                if is_floor {
                    "-".to_string()
                } else if missed.is_empty() {
                    "none".to_string()
                } else {
                    missed.join(", ")
                },
            );
        }
    }
}
