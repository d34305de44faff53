//! Crash-safe output: every file is written to a temporary file beside its destination and renamed
//! into place only when complete, so a failure leaves no partial file.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, PoisonError};

use anyhow::{Context, Result, bail};
use pistex::{Frame, Texture};

use crate::progress::Bar;

/// Bits per channel of PNG output.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub(crate) enum Depth {
    /// 8-bit PNG.
    #[default]
    Eight,
    /// 16-bit PNG.
    Sixteen,
}

/// How hard the PNG encoder compresses (docs/PERFORMANCE.md, "PNG encoding"). A
/// rendered texture is noise, which deflate shrinks little: `Fast` (zlib level 1) is the default
/// because it encodes about five times faster than `Balanced` for files about 1% larger. (The `png`
/// crate's own fast mode, fdeflate, left these renders uncompressed or larger.) The variants' docs
/// are `--compression`'s help (`CompressionArg` in args.rs repeats them).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub(crate) enum Compression {
    /// Stored blocks: no compression.
    None,
    /// zlib level 1.
    #[default]
    Fast,
    /// zlib level 6 (the `png` crate's default).
    Balanced,
    /// zlib level 9.
    High,
}

/// File format of `render --maps`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum MapFormat {
    /// PNG, 8 or 16 bits (--depth); grey maps as grey PNG.
    Png,
    /// OpenEXR, 32-bit float RGB.
    Exr,
}

/// Options of PNG output (default: 8 bits, `Fast`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub(crate) struct PngOptions {
    /// Bits per channel.
    pub(crate) depth: Depth,
    /// Deflate effort.
    pub(crate) compression: Compression,
}

/// Temporary output files are `.pistex-PID-RANDOM.tmp`.
const TMP_PREFIX: &str = ".pistex-";

/// Removes the temporary files that killed pistex processes left in `dir` (a `kill -9` or a power
/// cut mid-render cannot clean up): those whose process no longer exists. Linux only (`/proc`);
/// best effort, errors ignored.
fn remove_stale_temporaries(dir: &Path) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name
            .to_str()
            .filter(|n| n.ends_with(".tmp"))
            .and_then(|n| n.strip_prefix(TMP_PREFIX))
            .and_then(|rest| rest.split('-').next())
            .and_then(|pid| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// The temporary files being written now (and [`remove_on_signal`]'s), which SIGINT and SIGTERM
/// remove.
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Installs, once, the handler of SIGINT (Ctrl-C) and SIGTERM: a thread that removes the temporary
/// files of [`LIVE`] and exits with status 128 + the signal's number (130, 143), what a shell
/// reports for a process the signal ended. It exits holding [`LIVE`]'s lock, so no temporary file
/// is renamed into place after it. Unix only (elsewhere the signal ends the process and the next
/// write removes what it left, as after a `kill -9`).
fn remove_temporaries_on_signal() {
    #[cfg(unix)]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            use signal_hook::consts::{SIGINT, SIGTERM};
            let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
                return;
            };
            std::thread::spawn(move || {
                if let Some(signal) = signals.forever().next() {
                    let live = LIVE.lock().unwrap_or_else(PoisonError::into_inner);
                    for tmp in live.iter() {
                        let _ = std::fs::remove_file(tmp).or_else(|_| std::fs::remove_dir(tmp));
                    }
                    std::process::exit(128 + signal);
                }
            });
        });
    }
}

/// Has SIGINT and SIGTERM remove `path` too (a file, or an empty directory), as they do the
/// temporary files of [`write_atomic`].
pub(crate) fn remove_on_signal(path: PathBuf) {
    remove_temporaries_on_signal();
    LIVE.lock()
        .unwrap_or_else(PoisonError::into_inner)
        .push(path);
}

/// Writes `path` atomically: `fill` writes into a temporary file in the same directory, which is
/// renamed over `path` when `fill` succeeds and removed when it fails or when SIGINT or SIGTERM
/// arrives (then pistex exits with 130 or 143).
pub(crate) fn write_atomic(path: &Path, fill: impl FnOnce(&mut File) -> Result<()>) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        bail!(
            "cannot write {}: directory {} does not exist",
            path.display(),
            dir.display()
        );
    }
    remove_stale_temporaries(dir);
    remove_temporaries_on_signal();
    let live = || LIVE.lock().unwrap_or_else(PoisonError::into_inner);
    // Created and registered under the lock: the signal handler sees every temporary file.
    let mut registry = live();
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!("{TMP_PREFIX}{}-", std::process::id()))
        .suffix(".tmp")
        .tempfile_in(dir)
        .with_context(|| format!("cannot write {}", path.display()))?;
    let tmp_path = tmp.path().to_path_buf();
    registry.push(tmp_path.clone());
    drop(registry);
    let written = fill_and_sync(&mut tmp, path, fill);
    // Forgotten by the handler, and renamed or removed, in one hold of the lock.
    let mut registry = live();
    registry.retain(|p| *p != tmp_path);
    let done = match written {
        Ok(()) => tmp.persist(path).map(drop).map_err(|e| {
            drop(e.file);
            anyhow::Error::from(e.error).context(format!("cannot write {}", path.display()))
        }),
        Err(e) => {
            drop(tmp);
            Err(e)
        }
    };
    drop(registry);
    done
}

/// [`write_atomic`]'s temporary file `tmp` for `path`, filled by `fill`, given its permissions and
/// synced to disk.
fn fill_and_sync(
    tmp: &mut tempfile::NamedTempFile,
    path: &Path,
    fill: impl FnOnce(&mut File) -> Result<()>,
) -> Result<()> {
    fill(tmp.as_file_mut()).with_context(|| format!("cannot write {}", path.display()))?;
    // Temporary files are private (0600); the output gets the destination's permissions, or the
    // usual 0644 for a new file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(path).map_or(0o644, |m| m.permissions().mode() & 0o7777);
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(mode))
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    tmp.as_file_mut()
        .sync_all()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// Output kinds by file name.
enum Kind {
    Png,
    Exr,
    Npy,
}

fn kind_of(path: &Path) -> Result<Kind> {
    if path.as_os_str() == "-" {
        return Ok(Kind::Png);
    }
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("png") => Ok(Kind::Png),
        Some("exr") => Ok(Kind::Exr),
        Some("npy") => Ok(Kind::Npy),
        _ => bail!(
            "cannot write {}: the output must end in .png, .exr or .npy",
            path.display()
        ),
    }
}

/// Checks that `path` names a writable kind of image before any work is done.
pub(crate) fn check_image_path(path: &Path) -> Result<()> {
    kind_of(path).map(|_| ())
}

/// Where rendered rows come from.
pub(crate) enum Rows<'a> {
    /// The CPU raster path.
    Cpu(&'a Texture),
    /// The wgpu renderer.
    Gpu(Box<pistex::gpu::GpuRenderer>),
    /// Any CPU row source: `(first row, rows out)` (morph strips, scenes).
    Func(&'a RowFn<'a>),
}

/// A CPU row source: renders the rows `first..` that fit in `out`.
pub(crate) type RowFn<'a> = dyn Fn(u32, &mut [[f32; 3]]) -> pistex::Result<()> + Sync + 'a;

impl Rows<'_> {
    /// Renders the rows `first..` of `frame` that fit in `out`.
    fn render(&self, frame: &Frame, first: u32, out: &mut [[f32; 3]]) -> Result<()> {
        match self {
            Self::Cpu(t) => t.render_rows(frame, first, out)?,
            Self::Gpu(g) => g.render_rows(frame, first, out)?,
            Self::Func(f) => f(first, out)?,
        }
        Ok(())
    }
}

/// Streams `rows` (a `width × height` picture) into an 8-bit PNG (or EXR) at `path`, with a
/// progress bar labelled `what`.
pub(crate) fn write_rows(
    rows: &RowFn<'_>,
    size: [u32; 2],
    path: &Path,
    what: &str,
    quiet: bool,
) -> Result<()> {
    let bar = Bar::new(quiet, what, u64::from(size[1]));
    write_render(
        &Rows::Func(rows),
        &Frame::new(size[0], size[1]),
        path,
        PngOptions::default(),
        &bar,
    )?;
    bar.finish();
    Ok(())
}

/// Says on stderr, in one line, that `--gpu` got a driver that runs on the CPU (Mesa's llvmpipe,
/// for one): such a render is usually slower than the CPU renderer's (docs/PERFORMANCE.md).
pub(crate) fn warn_software_gpu(adapter: &str) {
    eprintln!(
        "pistex: warning: --gpu runs on {adapter}, a driver that renders on the CPU; \
         without --gpu the CPU renderer is usually faster"
    );
}

/// Rows rendered per step of a streaming render.
const BLOCK_ROWS: u32 = 64;

/// Renders `frame` of `texture` into `path` (`-`: PNG on stdout). PNG rows are encoded as they are
/// rendered, so memory does not grow with the image height.
pub(crate) fn write_render(
    texture: &Rows<'_>,
    frame: &Frame,
    path: &Path,
    png: PngOptions,
    bar: &Bar,
) -> Result<()> {
    frame.validate()?;
    if let Rows::Gpu(g) = texture
        && g.is_software()
    {
        warn_software_gpu(g.adapter());
    }
    match kind_of(path)? {
        Kind::Png if path.as_os_str() == "-" => {
            let stdout = std::io::stdout();
            let mut lock = stdout.lock();
            write_png(texture, frame, &mut lock, png, bar)?;
            lock.flush()?;
            Ok(())
        }
        Kind::Png => write_atomic(path, |file| {
            // Flush explicitly: a BufWriter dropped with data left ignores the write error (a full
            // disk), and the truncated file would be renamed into place.
            let mut out = BufWriter::new(file);
            write_png(texture, frame, &mut out, png, bar)?;
            out.flush()?;
            Ok(())
        }),
        Kind::Exr => write_atomic(path, |file| write_exr(texture, frame, file, bar)),
        Kind::Npy => write_atomic(path, |file| {
            let mut out = BufWriter::new(file);
            write_npy(texture, frame, &mut out, bar)?;
            out.flush()?;
            Ok(())
        }),
    }
}

/// Streams a numpy `.npy` file (format 1.0): a little-endian `f32` array of shape
/// `(height, width, 3)`, RGB, the unquantised values (`numpy.load` reads it).
fn write_npy<W: Write>(texture: &Rows<'_>, frame: &Frame, out: &mut W, bar: &Bar) -> Result<()> {
    let dict = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({}, {}, 3), }}",
        frame.height, frame.width
    );
    // Magic (6) + version (2) + length (2) + the dictionary, padded with spaces and ended by a
    // newline to a multiple of 64 bytes, so that the data is aligned.
    let unpadded = 10 + dict.len() + 1;
    let len = dict.len() + 1 + (64 - unpadded % 64) % 64;
    let header_len = u16::try_from(len).context("npy header too long")?;
    out.write_all(b"\x93NUMPY\x01\x00")?;
    out.write_all(&header_len.to_le_bytes())?;
    out.write_all(format!("{dict:<width$}\n", width = len - 1).as_bytes())?;
    stream_blocks(texture, frame, bar, |block, bytes| {
        bytes.extend(block.iter().flatten().flat_map(|v| v.to_le_bytes()));
        out.write_all(bytes)?;
        Ok(())
    })
}

/// Renders `frame` in blocks of [`BLOCK_ROWS`] rows, in order, and hands each block to `emit`
/// with an emptied byte buffer to encode it into (reused from block to block); advances `bar`.
///
/// Rendering runs on a thread of its own, one block ahead of `emit`, so that encoding (deflate is
/// serial) overlaps the next block's render; at most three blocks are alive at once, so memory
/// still does not grow with the height.
fn stream_blocks(
    texture: &Rows<'_>,
    frame: &Frame,
    bar: &Bar,
    mut emit: impl FnMut(&[[f32; 3]], &mut Vec<u8>) -> Result<()>,
) -> Result<()> {
    type Block = Result<(u32, Vec<[f32; 3]>)>;
    let (blocks, rendered) = std::sync::mpsc::sync_channel::<Block>(1);
    let (recycle, spare) = std::sync::mpsc::channel::<Vec<[f32; 3]>>();
    std::thread::scope(|scope| {
        scope.spawn(move || {
            for y0 in (0..frame.height).step_by(BLOCK_ROWS as usize) {
                let rows = BLOCK_ROWS.min(frame.height - y0);
                let mut buf = spare.try_recv().unwrap_or_default();
                buf.resize((rows * frame.width) as usize, [0.0; 3]);
                let block = texture
                    .render(frame, y0, &mut buf)
                    .map(|()| (y0 + rows, buf));
                let failed = block.is_err();
                // A closed channel: the encoder stopped on an error of its own.
                if blocks.send(block).is_err() || failed {
                    return;
                }
            }
        });
        let mut bytes = Vec::new();
        for block in rendered {
            let (end, buf) = block?;
            bytes.clear();
            emit(&buf, &mut bytes)?;
            bar.set(u64::from(end));
            // The renderer may have finished; then the buffer is simply dropped.
            let _ = recycle.send(buf);
        }
        Ok(())
    })
}

/// Streams an OpenEXR file (RGB `f32`, scan lines in increasing order): the encoder asks for pixels
/// line by line and gets them from a cache of one block of rendered rows, so memory stays one block
/// whatever the height.
fn write_exr(texture: &Rows<'_>, frame: &Frame, file: &mut File, bar: &Bar) -> Result<()> {
    use exr::prelude::{Image, SpecificChannels, Vec2, WritableImage};
    use std::sync::Mutex;
    let w = frame.width as usize;
    // (first row of the cached block, its pixels)
    let cache = Mutex::new((u32::MAX, Vec::<[f32; 3]>::new()));
    let failed = Mutex::new(None);
    let pixel = |Vec2(x, y): Vec2<usize>| {
        let y = y as u32;
        let mut guard = cache
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let (first, rows) = &mut *guard;
        if *first == u32::MAX || y < *first || y >= *first + BLOCK_ROWS.min(frame.height - *first) {
            *first = y - y % BLOCK_ROWS;
            let count = BLOCK_ROWS.min(frame.height - *first);
            rows.resize(count as usize * w, [0.0; 3]);
            if let Err(e) = texture.render(frame, *first, rows) {
                *failed
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner) = Some(e);
            }
            bar.set(u64::from(*first + count));
        }
        let p = rows[(y - *first) as usize * w + x];
        (p[0], p[1], p[2])
    };
    let image = Image::from_channels((w, frame.height as usize), SpecificChannels::rgb(pixel));
    let mut out = BufWriter::new(file);
    image
        .write()
        .non_parallel()
        .to_buffered(&mut out)
        .context("OpenEXR encoding failed")?;
    out.flush()?;
    match failed
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
    {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

pub(crate) fn write_png<W: Write>(
    texture: &Rows<'_>,
    frame: &Frame,
    out: W,
    options: PngOptions,
    bar: &Bar,
) -> Result<()> {
    let PngOptions { depth, compression } = options;
    let mut encoder = png::Encoder::new(out, frame.width, frame.height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(match depth {
        Depth::Eight => png::BitDepth::Eight,
        Depth::Sixteen => png::BitDepth::Sixteen,
    });
    encoder.set_deflate_compression(match compression {
        Compression::None => png::DeflateCompression::NoCompression,
        Compression::Fast => png::DeflateCompression::Level(1),
        Compression::Balanced => png::DeflateCompression::Level(6),
        Compression::High => png::DeflateCompression::Level(9),
    });
    let mut writer = encoder.write_header()?;
    let mut stream = writer.stream_writer()?;
    stream_blocks(texture, frame, bar, |block, bytes| {
        match depth {
            Depth::Eight => bytes.extend(
                block
                    .iter()
                    .flatten()
                    .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8),
            ),
            Depth::Sixteen => {
                for v in block.iter().flatten() {
                    let q = (v.clamp(0.0, 1.0) * 65535.0).round() as u16;
                    bytes.extend(q.to_be_bytes());
                }
            }
        }
        stream.write_all(bytes)?;
        Ok(())
    })?;
    stream.finish()?;
    Ok(())
}
