//! The bad-input matrix of docs/RELIABILITY.md, crash-safe output and determinism, each through the
//! real binary. Row ids (P1, M3, …) are the document's.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use assert_cmd::Command;

use crate::common::{analyze_photo, assert_fails, assert_usage, files_in, pistex, testdata};

/// A working directory with one good model (`m.pistex.json`, the walnut photo's).
struct Dir {
    dir: tempfile::TempDir,
}

impl Dir {
    fn new() -> Self {
        let dir = tempfile::tempdir().expect("tmp");
        analyze_photo(
            &testdata("walnut_gimp.png"),
            &dir.path().join("m.pistex.json"),
        );
        Self { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn model(&self) -> PathBuf {
        self.path("m.pistex.json")
    }

    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.path(name);
        std::fs::write(&p, bytes).expect("write input");
        p
    }

    /// `pistex analyze INPUT -o out.json` fails with one line naming the input, and writes nothing.
    fn analyze_fails(&self, input: &Path, needles: &[&str]) {
        let before = files_in(self.dir.path());
        let name = input
            .file_name()
            .expect("name")
            .to_string_lossy()
            .into_owned();
        let mut all = vec![name.as_str()];
        all.extend_from_slice(needles);
        assert_fails(
            pistex()
                .arg("analyze")
                .arg(input)
                .arg("-o")
                .arg(self.path("out.json")),
            &all,
        );
        assert_eq!(files_in(self.dir.path()), before, "{name}: nothing written");
    }

    /// `pistex analyze INPUT` succeeds with a valid model.
    fn analyze_works(&self, input: &Path) -> pistex::Texture {
        let out = self.path("works.pistex.json");
        analyze_photo(input, &out);
        let t = pistex::Texture::from_json(&std::fs::read_to_string(&out).expect("model"))
            .expect("a valid model");
        std::fs::remove_file(&out).expect("remove");
        t
    }

    /// `pistex render MODEL -o OUT --size 8192 -q` in the background: a render long enough to
    /// interrupt.
    #[cfg(target_os = "linux")]
    fn long_render(&self, out: &Path) -> std::process::Child {
        std::process::Command::new(env!("CARGO_BIN_EXE_pistex"))
            .arg("render")
            .arg(self.model())
            .arg("-o")
            .arg(out)
            .args(["--size", "8192", "-q"])
            .spawn()
            .expect("spawn")
    }

    /// Waits (up to 60 s, while `child` runs) for a temporary file of `min_len` bytes or more in
    /// the directory, and gives its path.
    #[cfg(target_os = "linux")]
    fn temporary_file(&self, child: &mut std::process::Child, min_len: u64) -> PathBuf {
        let start = Instant::now();
        loop {
            let found = std::fs::read_dir(self.dir.path())
                .expect("dir")
                .flatten()
                .find(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
                .filter(|e| e.metadata().is_ok_and(|m| m.len() >= min_len));
            if let Some(e) = found {
                return e.path();
            }
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "no temporary file appeared"
            );
            assert!(
                child.try_wait().expect("wait").is_none(),
                "render ended too soon"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// A render refused by clap (exit 2), with nothing written.
    fn render_usage(&self, model: &Path, args: &[&str], needles: &[&str]) {
        let before = files_in(self.dir.path());
        assert_usage(
            pistex()
                .arg("render")
                .arg(model)
                .arg("-o")
                .arg(self.path("out.png"))
                .args(args),
            needles,
        );
        assert_eq!(files_in(self.dir.path()), before, "no output after errors");
    }

    /// `pistex render MODEL -o out.png ARGS` fails with one line, and writes nothing.
    fn render_fails(&self, model: &Path, args: &[&str], needles: &[&str]) {
        let before = files_in(self.dir.path());
        assert_fails(
            pistex()
                .arg("render")
                .arg(model)
                .arg("-o")
                .arg(self.path("out.png"))
                .args(args),
            needles,
        );
        assert_eq!(
            files_in(self.dir.path()),
            before,
            "{args:?}: nothing written"
        );
    }
}

fn png_bytes(w: u32, h: u32, f: impl Fn(u32, u32) -> [u8; 3]) -> Vec<u8> {
    let mut out = Vec::new();
    image::RgbImage::from_fn(w, h, |x, y| image::Rgb(f(x, y)))
        .write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .expect("encode");
    out
}

fn noise(x: u32, y: u32) -> [u8; 3] {
    let h = (x.wrapping_mul(2_654_435_761) ^ y.wrapping_mul(40_503)).wrapping_mul(2_246_822_519);
    [(h >> 8) as u8, (h >> 16) as u8, (h >> 24) as u8]
}

/// A PNG whose header claims `w × h` pixels, with a few bytes of data.
fn png_claiming(w: u32, h: u32) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut e = png::Encoder::new(&mut out, w, h);
        e.set_color(png::ColorType::Rgb);
        let mut writer = e.write_header().expect("header");
        writer
            .write_chunk(png::chunk::IDAT, &[0x78, 0x9c, 0x03, 0x00])
            .expect("chunk");
        let _ = writer.write_chunk(png::chunk::IEND, &[]);
        std::mem::forget(writer);
    }
    out
}

#[test]
fn bad_photos_p1_to_p8() {
    let d = Dir::new();
    // P1 empty file
    d.analyze_fails(&d.write("empty.png", b""), &["empty"]);
    // P2 truncated PNG
    let png = std::fs::read(testdata("sand_etr.png")).expect("photo");
    d.analyze_fails(&d.write("cut.png", &png[..png.len() / 3]), &[]);
    // P3 truncated JPEG
    let mut jpeg = Vec::new();
    image::open(testdata("sand_etr.png"))
        .expect("photo")
        .write_to(
            &mut std::io::Cursor::new(&mut jpeg),
            image::ImageFormat::Jpeg,
        )
        .expect("jpeg");
    d.analyze_fails(&d.write("cut.jpg", &jpeg[..jpeg.len() / 3]), &[]);
    // P4 decompression bombs: a header claiming 100000×100000, and 30000×30000 (within the side
    // limit, but 2.7 GB of pixels): refused from the header, in little memory and time.
    for (name, side) in [("bomb.png", 100_000), ("bomb30k.png", 30_000)] {
        let path = d.write(name, &png_claiming(side, side));
        let start = Instant::now();
        d.analyze_fails(&path, &["limit"]);
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{name} took long"
        );
        #[cfg(target_os = "linux")]
        {
            let args = [
                std::ffi::OsStr::new("analyze"),
                path.as_os_str(),
                std::ffi::OsStr::new("-o"),
                d.path("bomb.json").into_os_string().leak(),
            ];
            let peak = crate::common::peak_rss_any(&args);
            assert!(peak < 200 << 20, "{name}: peak RSS {} MB", peak >> 20);
        }
    }
    // P5–P7 too small: 1×1, 15×15, 1×4096
    for (w, h) in [(1, 1), (15, 15), (1, 4096)] {
        let name = format!("small{w}x{h}.png");
        d.analyze_fails(&d.write(&name, &png_bytes(w, h, noise)), &["16x16"]);
    }
    // P8 a file that is no image at all, named .png
    d.analyze_fails(
        &d.write("text.png", b"just some text, not a picture"),
        &["PNG signature"],
    );
}

#[test]
fn odd_photos_that_work_p9_to_p14() {
    let d = Dir::new();
    // P9 constant image: a flat texture of that colour.
    let flat = d.write("flat.png", &png_bytes(64, 64, |_, _| [90, 120, 200]));
    let t = d.analyze_works(&flat);
    let px = t.eval([123.4, -56.7]);
    for (c, want) in px.iter().zip([90.0f32, 120.0, 200.0]) {
        assert!((c * 255.0 - want).abs() < 0.51, "flat: {px:?}");
    }
    // P10 16-bit RGB
    let p16 = d.path("rgb16.png");
    image::ImageBuffer::<image::Rgb<u16>, _>::from_fn(64, 64, |x, y| {
        let n = noise(x, y);
        image::Rgb([u16::from(n[0]) * 257, u16::from(n[1]) * 200, 30000])
    })
    .save(&p16)
    .expect("save");
    d.analyze_works(&p16);
    // P11 grey + alpha
    let la = d.path("la.png");
    image::GrayAlphaImage::from_fn(64, 64, |x, y| image::LumaA([noise(x, y)[0], 7]))
        .save(&la)
        .expect("save");
    assert_eq!(d.analyze_works(&la).model().channels.len(), 1, "grey");
    // P12 palette PNG
    let pal = d.path("palette.png");
    {
        let file = std::fs::File::create(&pal).expect("create");
        let mut e = png::Encoder::new(file, 64, 64);
        e.set_color(png::ColorType::Indexed);
        e.set_depth(png::BitDepth::Eight);
        let palette: Vec<u8> = (0..=255u8).flat_map(|i| [i, 255 - i, i / 2]).collect();
        e.set_palette(palette);
        let mut w = e.write_header().expect("header");
        let data: Vec<u8> = (0..64 * 64).map(|k| noise(k % 64, k / 64)[1]).collect();
        w.write_image_data(&data).expect("data");
    }
    d.analyze_works(&pal);
    // P13 CMYK JPEG (made by Pillow; fixtures/SOURCES.md)
    let cmyk = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/cmyk.jpg");
    assert_eq!(
        d.analyze_works(&cmyk).model().channels.len(),
        3,
        "CMYK is colour"
    );
    // P14 one channel all black (zero variance in red): finite model.
    let black_red = d.write(
        "nored.png",
        &png_bytes(64, 64, |x, y| {
            let n = noise(x, y);
            [0, n[1], n[2]]
        }),
    );
    let t = d.analyze_works(&black_red);
    let v = t.eval([5.5, 6.5]);
    assert!(v.iter().all(|c| c.is_finite()), "{v:?}");
}

#[test]
fn non_finite_float_photo_is_refused_p15() {
    let d = Dir::new();
    let exr = d.path("nan.exr");
    image::Rgb32FImage::from_fn(32, 32, |x, y| {
        if (x, y) == (3, 4) {
            image::Rgb([f32::NAN, 0.5, 0.5])
        } else {
            image::Rgb([0.2, 0.5, 0.7])
        }
    })
    .save(&exr)
    .expect("save");
    d.analyze_fails(&exr, &["(3, 4)", "finite"]);
}

#[test]
fn bad_models_m1_to_m10() {
    let d = Dir::new();
    let text = std::fs::read_to_string(d.model()).expect("model");
    // 2, or 4 where the analysis added a structure layer.
    let format = serde_json::from_str::<serde_json::Value>(&text).expect("json")["format"].clone();
    let cases: Vec<(&str, String, &[&str])> = vec![
        // M1 NaN, M2 Infinity, M3 negative weight
        (
            "nan.json",
            text.replacen("\"weights\": [", "\"weights\": [NaN, ", 1),
            &["nan.json"],
        ),
        (
            "inf.json",
            text.replacen("\"weights\": [", "\"weights\": [1e999, ", 1),
            &["inf.json"],
        ),
        (
            "neg.json",
            text.replacen("\"weights\": [", "\"weights\": [-0.5, ", 1),
            &["weights[0]"],
        ),
        // M4 wrong array length: an axis of 2 numbers
        (
            "axis.json",
            text.replacen("\"axis\": [", "\"axis\": [0.5, 0.5], \"x\": [", 1),
            &["axis.json"],
        ),
        // M5 non-monotone quantiles
        (
            "quant.json",
            reverse_first_quantiles(&text),
            &["quant.json", "quantiles"],
        ),
        // M6 zero-size tile
        (
            "tile.json",
            text.replacen("\"tile_size\": 128", "\"tile_size\": 0", 1),
            &["tile_size"],
        ),
        // M7 unknown format
        (
            "format.json",
            text.replacen(&format!("\"format\": {format}"), "\"format\": 99", 1),
            &["format 99"],
        ),
        // M9 truncated JSON, M10 empty file
        ("cut.json", text[..text.len() / 2].to_owned(), &["cut.json"]),
        ("empty.json", String::new(), &["empty.json"]),
    ];
    for (name, body, needles) in &cases {
        let path = d.write(name, body.as_bytes());
        d.render_fails(&path, &[], needles);
    }
    // M8 100 MB of JSON: refused by size before it is parsed.
    let big = d.path("big.json");
    {
        use std::io::Write;
        let mut f = std::io::BufWriter::new(std::fs::File::create(&big).expect("create"));
        f.write_all(b"{\"pad\": \"").expect("write");
        let chunk = vec![b'x'; 1 << 20];
        for _ in 0..100 {
            f.write_all(&chunk).expect("write");
        }
        f.write_all(b"\"}").expect("write");
    }
    let start = Instant::now();
    d.render_fails(&big, &[], &["big.json", "bytes"]);
    assert!(start.elapsed() < Duration::from_secs(5), "refused at once");
}

/// The model text with the first channel's quantiles in decreasing order.
fn reverse_first_quantiles(text: &str) -> String {
    let mut v: serde_json::Value = serde_json::from_str(text).expect("json");
    let q = v["channels"][0]["transfer"]["quantiles"]
        .as_array_mut()
        .expect("quantiles");
    q.reverse();
    serde_json::to_string_pretty(&v).expect("json")
}

#[test]
fn bad_options_o1_to_o5() {
    let d = Dir::new();
    let m = d.model();
    // O1 --size 0, O2 --size 1000000x1000000, O3 --scale -1, O4 --origin nan,0: usage errors.
    d.render_usage(&m, &["--size", "0"], &["--size"]);
    d.render_usage(&m, &["--size", "1000000x1000000"], &["--size"]);
    d.render_usage(&m, &["--scale", "-1"], &["--scale"]);
    d.render_usage(&m, &["--origin", "nan,0"], &["--origin"]);
    // O5 above the render-size cap (1100 megapixels by default), with the flag that raises it.
    d.render_fails(
        &m,
        &["--size", "40000x40000"],
        &["megapixels", "--max-megapixels"],
    );
}

/// Runs `script` with `sh` in a private mount namespace (`unshare -m`, as root or with a user
/// namespace), so the tmpfs it mounts vanishes with it. `None` when namespaces are unavailable.
fn in_mount_namespace(script: &str, dir: &Path) -> Option<String> {
    let root = std::env::var("USER").as_deref() == Ok("root")
        || std::fs::read_to_string("/proc/self/status").is_ok_and(|s| {
            s.lines()
                .any(|l| l.starts_with("Uid:") && l.split_whitespace().nth(1) == Some("0"))
        });
    let mut cmd = std::process::Command::new("unshare");
    cmd.arg(if root { "-m" } else { "-rm" });
    let out = cmd
        .args(["sh", "-c", script])
        .env("PISTEX", env!("CARGO_BIN_EXE_pistex"))
        .env("D", dir)
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.contains("MOUNTED").then_some(text)
}

#[test]
fn unwritable_outputs_f1_to_f5() {
    let d = Dir::new();
    let m = d.model();
    // F1 missing directory
    assert_fails(
        pistex()
            .arg("render")
            .arg(&m)
            .arg("-o")
            .arg(d.path("no/such/out.png")),
        &["out.png", "does not exist"],
    );
    // F2 output path is a directory
    std::fs::create_dir(d.path("adir.png")).expect("mkdir");
    assert_fails(
        pistex()
            .arg("render")
            .arg(&m)
            .arg("-o")
            .arg(d.path("adir.png")),
        &["adir.png"],
    );
    // F3 read-only directory, F4 full disk: a read-only tmpfs and a 64 KiB tmpfs.
    let mnt = d.path("mnt");
    std::fs::create_dir(&mnt).expect("mkdir");
    let model = m.display().to_string();
    for (what, opts, needle) in [
        ("read-only", "ro,size=1m", "Read-only file system"),
        ("full", "size=64k", "No space left on device"),
    ] {
        let script = format!(
            r#"mount -t tmpfs -o {opts} tmpfs "$D" && echo MOUNTED || exit 0
"$PISTEX" render "{model}" -o "$D/out.png" --size 512 2>&1; echo "rc=$?"; echo "left:$(ls -A "$D" | tr '\n' ' ')""#
        );
        let Some(out) = in_mount_namespace(&script, &mnt) else {
            crate::common::skipped(&format!(
                "F3/F4 ({what}): cannot mount a tmpfs here (needs root or user namespaces)"
            ));
            continue;
        };
        let lines: Vec<&str> = out.lines().collect();
        let err: Vec<&&str> = lines.iter().filter(|l| l.starts_with("pistex: ")).collect();
        assert_eq!(err.len(), 1, "{what}: one error line in {out}");
        assert!(
            err[0].contains("out.png") && err[0].contains(needle),
            "{what}: {out}"
        );
        assert!(out.contains("rc=1"), "{what}: exit 1 in {out}");
        assert!(
            out.contains("left:\n") || out.lines().any(|l| l.trim() == "left:"),
            "{what}: files left in {out}"
        );
    }
    // F5 stdout on a full device
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full");
    if let Ok(full) = full {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_pistex"))
            .arg("render")
            .arg(&m)
            .args(["-o", "-", "--size", "256"])
            .stdout(Stdio::from(full))
            .output()
            .expect("run");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(err.contains("No space left"), "{err}");
    }
}

/// F6: a render killed with SIGKILL half way leaves the previous file at the destination, and the
/// next write into that directory removes the dead process's temporary file.
#[cfg(target_os = "linux")]
#[test]
fn killed_render_leaves_the_previous_file_f6() {
    let d = Dir::new();
    let out = d.path("out.png");
    let previous = png_bytes(32, 32, noise);
    std::fs::write(&out, &previous).expect("previous");
    let mut child = d.long_render(&out);
    // Wait until the temporary file has data (rendering is under way), then kill.
    let tmp = d.temporary_file(&mut child, 100_000);
    child.kill().expect("SIGKILL");
    child.wait().expect("reap");
    assert_eq!(
        std::fs::read(&out).expect("dest"),
        previous,
        "previous file intact"
    );
    assert!(tmp.exists(), "a killed process cannot clean up");
    // The next write into the directory removes it.
    pistex()
        .arg("render")
        .arg(d.model())
        .arg("-o")
        .arg(d.path("other.png"))
        .args(["--size", "64"])
        .assert()
        .success();
    assert!(
        !tmp.exists(),
        "stale temporary file of a dead process removed"
    );
    let img = image::open(&out).expect("still the previous PNG");
    assert_eq!(img.width(), 32);
}

/// F8: SIGINT (Ctrl-C) and SIGTERM during a render remove its temporary file, leave no output and
/// end with the status a shell gives a process the signal ended (130, 143).
#[cfg(target_os = "linux")]
#[test]
fn interrupted_render_removes_its_temporary_file_f8() {
    let d = Dir::new();
    for (signal, code) in [("-INT", 130), ("-TERM", 143)] {
        let out = d.path("out.png");
        let mut child = d.long_render(&out);
        d.temporary_file(&mut child, 0);
        let sent = std::process::Command::new("kill")
            .arg(signal)
            .arg(child.id().to_string())
            .status()
            .expect("kill");
        assert!(sent.success(), "kill {signal}");
        let status = child.wait().expect("reap");
        assert_eq!(status.code(), Some(code), "{signal}: {status}");
        assert_eq!(
            files_in(d.dir.path()),
            ["m.pistex.json"],
            "{signal}: no temporary file, no output"
        );
    }
}

/// F7: parallel renders to one path never interleave: the result is exactly one of them.
#[test]
fn parallel_renders_to_one_path_f7() {
    let d = Dir::new();
    let out = d.path("same.png");
    let variants: Vec<Vec<&str>> = (0..6)
        .map(|k| {
            [
                "--size",
                "700",
                "--origin",
                ["0,0", "1000,0", "0,1000", "5000,5", "-300,77", "9,9"][k],
            ]
            .to_vec()
        })
        .collect();
    std::thread::scope(|s| {
        for v in &variants {
            let out = &out;
            let model = d.model();
            s.spawn(move || {
                pistex()
                    .arg("render")
                    .arg(&model)
                    .arg("-o")
                    .arg(out)
                    .args(v)
                    .assert()
                    .success();
            });
        }
    });
    let got = image::open(&out).expect("a complete PNG").to_rgb8();
    let matches = variants
        .iter()
        .enumerate()
        .filter(|(k, v)| {
            let p = d.path(&format!("solo{k}.png"));
            pistex()
                .arg("render")
                .arg(d.model())
                .arg("-o")
                .arg(&p)
                .args(*v)
                .assert()
                .success();
            image::open(&p).expect("png").to_rgb8() == got
        })
        .count();
    assert_eq!(matches, 1, "the file must be exactly one of the renders");
    let left: Vec<String> = files_in(d.dir.path())
        .into_iter()
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
}

/// D1: the same model gives byte-identical PNGs with 1, 2 and 8 threads and across runs.
#[test]
fn renders_are_identical_for_any_thread_count_d1() {
    let d = Dir::new();
    let photo_model = d.path("rock.pistex.json");
    pistex()
        .arg("analyze")
        .arg(testdata("rock_nexuiz.png"))
        .arg("-o")
        .arg(&photo_model)
        .assert()
        .success();
    let mut outputs = Vec::new();
    for (threads, run) in [(1, 0), (2, 0), (8, 0), (8, 1), (2, 1)] {
        let p = d.path(&format!("t{threads}-{run}.png"));
        Command::cargo_bin("pistex")
            .expect("binary")
            .env("RAYON_NUM_THREADS", threads.to_string())
            .arg("render")
            .arg(&photo_model)
            .arg("-o")
            .arg(&p)
            .args([
                "--size", "640x400", "--scale", "0.7", "--origin", "-33.5,12",
            ])
            .assert()
            .success();
        outputs.push((threads, std::fs::read(&p).expect("png")));
    }
    for (threads, bytes) in &outputs[1..] {
        assert!(
            bytes == &outputs[0].1,
            "{threads} threads differ from 1 thread"
        );
    }
    // The analysis too: models from 1 and 8 threads are the same bytes.
    let mut models = Vec::new();
    for threads in [1, 8] {
        let p = d.path(&format!("m{threads}.json"));
        Command::cargo_bin("pistex")
            .expect("binary")
            .env("RAYON_NUM_THREADS", threads.to_string())
            .arg("analyze")
            .arg(testdata("rock_nexuiz.png"))
            .arg("-o")
            .arg(&p)
            .assert()
            .success();
        models.push(std::fs::read(&p).expect("model"));
    }
    assert!(
        models[0] == models[1],
        "analysis differs between 1 and 8 threads"
    );
}
