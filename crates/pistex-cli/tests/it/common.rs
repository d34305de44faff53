//! Helpers shared by the integration tests that run the real binary.

use std::path::{Path, PathBuf};

use assert_cmd::Command;

pub(crate) fn pistex() -> Command {
    Command::cargo_bin("pistex").expect("binary")
}

pub(crate) fn testdata(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../testdata")
        .join(name)
}

/// Map `name` of the testdata map set `set`: `testdata/maps/SET/NAME.png`.
pub(crate) fn map(set: &str, name: &str) -> PathBuf {
    testdata(&format!("maps/{set}/{name}.png"))
}

/// `pistex analyze --map NAME=SET/FILE.png … -o MODEL`, returning stderr.
pub(crate) fn analyze_maps(model: &Path, maps: &[(&str, &str, &str)]) -> String {
    let mut cmd = pistex();
    cmd.arg("analyze").arg("-q");
    for (name, set, file) in maps {
        cmd.arg("--map")
            .arg(format!("{name}={}", map(set, file).display()));
    }
    let out = cmd.arg("-o").arg(model).assert().success();
    String::from_utf8_lossy(&out.get_output().stderr).into_owned()
}

/// Runs `pistex analyze PHOTO -o MODEL` and expects success.
pub(crate) fn analyze_photo(photo: &Path, model: &Path) {
    pistex()
        .arg("analyze")
        .arg(photo)
        .arg("-o")
        .arg(model)
        .assert()
        .success();
}

/// Runs `pistex render MODEL -o OUT ARGS…` and expects success.
pub(crate) fn render_ok(model: &Path, out: &Path, args: &[&str]) {
    pistex()
        .arg("render")
        .arg(model)
        .arg("-o")
        .arg(out)
        .args(args)
        .assert()
        .success();
}

/// Files in `dir`, to check that nothing (no partial or temporary file) was left behind.
pub(crate) fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Asserts a one-line error on stderr that contains every word of `needles`, exit code 1.
pub(crate) fn assert_fails(cmd: &mut Command, needles: &[&str]) {
    let out = cmd.assert().failure().code(1);
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).into_owned();
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.starts_with("help:")).collect();
    assert_eq!(lines.len(), 1, "one error line expected, got {stderr:?}");
    assert!(lines[0].starts_with("pistex: "), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{stderr:?} should mention {n:?}");
    }
}

/// Runs `cmd` and checks that clap refused it as a usage error: exit 2, `error:` first, and
/// every needle in the message.
pub(crate) fn assert_usage(cmd: &mut Command, needles: &[&str]) {
    let out = cmd.assert().failure().code(2);
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).into_owned();
    assert!(stderr.starts_with("error:"), "{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{stderr:?} should mention {n:?}");
    }
}

/// Peak resident memory (`VmHWM`, bytes) of `pistex ARGS…`, polled from /proc while it runs.
#[cfg(target_os = "linux")]
pub(crate) fn peak_rss(args: &[&std::ffi::OsStr]) -> u64 {
    let (peak, status) = run_with_peak_rss(args);
    assert!(status.success(), "pistex {args:?} failed");
    peak
}

/// [`peak_rss`] of a run that may fail.
#[cfg(target_os = "linux")]
pub(crate) fn peak_rss_any(args: &[&std::ffi::OsStr]) -> u64 {
    run_with_peak_rss(args).0
}

#[cfg(target_os = "linux")]
fn run_with_peak_rss(args: &[&std::ffi::OsStr]) -> (u64, std::process::ExitStatus) {
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("pistex"))
        .args(args)
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn pistex");
    let status_path = format!("/proc/{}/status", child.id());
    let mut peak = 0;
    loop {
        if let Ok(text) = std::fs::read_to_string(&status_path)
            && let Some(kb) = text
                .lines()
                .find_map(|l| l.strip_prefix("VmHWM:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        {
            peak = peak.max(kb * 1024);
        }
        if let Some(status) = child.try_wait().expect("wait") {
            return (peak, status);
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// Whether a `--gpu` run succeeded; a failure (no adapter here) is a skip, unless
/// `PISTEX_REQUIRE_GPU` is set (CI), where it fails the test.
pub(crate) fn gpu_ran(out: &std::process::Output) -> bool {
    if out.status.success() {
        return true;
    }
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        std::env::var_os("PISTEX_REQUIRE_GPU").is_none(),
        "GPU required but: {err}"
    );
    skipped(&format!("no GPU: {}", error_line(&err)));
    false
}

/// The largest difference of two images' 8-bit samples.
pub(crate) fn largest_difference(a: &Path, b: &Path) -> u8 {
    let d = largest_difference_16(a, b);
    // Both at 8 bits: their 16-bit samples are multiples of 257.
    u8::try_from(d / 257).expect("8-bit samples")
}

/// The largest difference of two images' samples at 16 bits (an 8-bit image's samples scaled by
/// 257).
pub(crate) fn largest_difference_16(a: &Path, b: &Path) -> u16 {
    let a = image::open(a).expect("image").to_rgb16();
    let b = image::open(b).expect("image").to_rgb16();
    assert_eq!(a.dimensions(), b.dimensions(), "sizes differ");
    a.as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .expect("pixels")
}

/// Records that the running test skipped a check, and why: `skipped: REASON` on stderr and
/// `PACKAGE TEST: REASON` appended to `target/tmp/skipped-tests.txt`, which `./test.sh` prints at
/// its end (a test that skips still passes as `ok`).
pub(crate) fn skipped(reason: &str) {
    use std::io::Write;
    eprintln!("skipped: {reason}");
    let test = std::thread::current()
        .name()
        .unwrap_or("(unnamed test)")
        .to_owned();
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("skipped-tests.txt");
    if let Ok(mut file) = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
    {
        // One write per line: lines of tests running in parallel do not interleave.
        let _ = file.write_all(format!("{} {test}: {reason}\n", env!("CARGO_PKG_NAME")).as_bytes());
    }
}

/// The last line of `text` that is pistex's error (`pistex: …`), else its last line: a failed
/// run's reason without the driver's own lines.
pub(crate) fn error_line(text: &str) -> String {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines
        .iter()
        .rev()
        .find(|l| l.starts_with("pistex: "))
        .or(lines.last())
        .map_or_else(String::new, |l| (*l).to_owned())
}
