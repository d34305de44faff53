//! `pistex serve`: the API through real HTTP requests, and the page in a real browser (Debian's
//! chromium, headless with `SwiftShader` WebGL2, driven through `chromedriver`).
//!
//! The browser test skips when chromium or chromedriver is missing, unless `PISTEX_REQUIRE_BROWSER`
//! is set (CI sets it). `PISTEX_SCREENSHOT=PATH` saves the page's screenshot there as well
//! (docs/editor.png was made so), `PISTEX_MATERIAL_SCREENSHOT=PATH` the material view's
//! (docs/editor-material.png), `PISTEX_STRUCTURE_SCREENSHOT=PATH` the structured texture's
//! (docs/editor-structure.png).

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine as _;
use pistex::measure::band_energies_db;
use pistex::{Frame, Texture};

use crate::common::testdata;

/// A running `pistex serve --port 0`, in an empty working directory with its own TMPDIR; killed
/// on drop.
struct Server {
    child: Child,
    url: String,
    cwd: tempfile::TempDir,
    tmp: tempfile::TempDir,
}

impl Server {
    fn start(args: &[&str]) -> Self {
        let cwd = tempfile::tempdir().expect("tempdir");
        let tmp = tempfile::tempdir().expect("tempdir");
        let mut child = Command::new(env!("CARGO_BIN_EXE_pistex"))
            .args(["serve", "--port", "0"])
            .args(args)
            .current_dir(cwd.path())
            .env("TMPDIR", tmp.path())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start pistex serve");
        let mut line = String::new();
        BufReader::new(child.stdout.take().expect("stdout"))
            .read_line(&mut line)
            .expect("read the address");
        let url = line
            .split_whitespace()
            .find(|w| w.starts_with("http://"))
            .unwrap_or_else(|| panic!("no address in {line:?}"))
            .trim_end_matches('/')
            .to_owned();
        assert!(
            url.starts_with("http://127.0.0.1:"),
            "must bind to loopback by default: {url}"
        );
        Self {
            child,
            url,
            cwd,
            tmp,
        }
    }

    /// Asserts that the server wrote nothing in its working directory or TMPDIR.
    fn assert_wrote_nothing(&self) {
        for dir in [self.cwd.path(), self.tmp.path()] {
            let left: Vec<_> = std::fs::read_dir(dir).expect("dir").collect();
            assert!(
                left.is_empty(),
                "server wrote {left:?} into {}",
                dir.display()
            );
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(300)))
        .build()
        .into()
}

/// `(status, body)` of a POST of `body` with optional headers.
fn post(agent: &ureq::Agent, url: &str, headers: &[(&str, &str)], body: &[u8]) -> (u16, Vec<u8>) {
    let mut req = agent.post(url);
    for (k, v) in headers {
        req = req.header(*k, *v);
    }
    let mut resp = req.send(body).expect("request");
    let status = resp.status().as_u16();
    let bytes = resp
        .body_mut()
        .with_config()
        .limit(1 << 30)
        .read_to_vec()
        .expect("body");
    (status, bytes)
}

fn error_of(body: &[u8]) -> String {
    let v: serde_json::Value = serde_json::from_slice(body).expect("JSON error body");
    v["error"].as_str().expect("error string").to_owned()
}

/// A multipart/form-data body with one file field.
fn multipart(field: &str, name: &str, data: &[u8]) -> (String, Vec<u8>) {
    let boundary = "pistexboundary7d1f";
    let mut b = format!(
        "--{boundary}\r\nContent-Disposition: form-data; name=\"{field}\"; filename=\"{name}\"\r\nContent-Type: application/octet-stream\r\n\r\n"
    )
    .into_bytes();
    b.extend_from_slice(data);
    b.extend_from_slice(format!("\r\n--{boundary}--\r\n").as_bytes());
    (format!("multipart/form-data; boundary={boundary}"), b)
}

#[test]
fn api_analyzes_and_refuses_bad_uploads_with_the_cli_message() {
    let server = Server::start(&["--max-upload-mb", "4"]);
    let agent = agent();
    let photo = std::fs::read(testdata("rock_nexuiz.png")).expect("photo");
    let url = format!("{}/api/analyze", server.url);

    // A raw body and a multipart upload give the same model, and it is the CLI's model.
    let (status, raw) = post(&agent, &url, &[("x-filename", "rock.png")], &photo);
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&raw));
    let (ct, body) = multipart("photo", "rock.png", &photo);
    let (status, form) = post(&agent, &url, &[("content-type", &ct)], &body);
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&form));
    assert_eq!(raw, form, "raw and multipart uploads must analyse alike");
    let dir = tempfile::tempdir().expect("tempdir");
    let cli_model = dir.path().join("rock.pistex.json");
    let out = Command::new(env!("CARGO_BIN_EXE_pistex"))
        .arg("analyze")
        .arg(testdata("rock_nexuiz.png"))
        .arg("-o")
        .arg(&cli_model)
        .output()
        .expect("cli");
    assert!(out.status.success(), "cli analyze failed");
    let cli = Texture::from_json(&std::fs::read_to_string(&cli_model).expect("model"))
        .expect("cli model");
    let api = Texture::from_json(std::str::from_utf8(&raw).expect("utf-8")).expect("api model");
    assert_eq!(
        cli.model(),
        api.model(),
        "the API must analyse as the CLI does"
    );

    // Render and shader downloads are what `pistex render` and `pistex shader` write.
    let model_text = String::from_utf8_lossy(&raw).into_owned();
    let (status, png) = post(
        &agent,
        &format!("{}/api/render", server.url),
        &[],
        format!(
            r#"{{"texture":{{"model":{model_text}}},"width":96,"height":64,"scale":0.3,"origin":[5,-7]}}"#
        )
        .as_bytes(),
    );
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&png));
    let cli_png = dir.path().join("r.png");
    let out = Command::new(env!("CARGO_BIN_EXE_pistex"))
        .arg("render")
        .arg(&cli_model)
        .args([
            "--size", "96x64", "--scale", "0.3", "--origin", "5,-7", "-o",
        ])
        .arg(&cli_png)
        .output()
        .expect("cli");
    assert!(out.status.success(), "cli render");
    let api_img = image::load_from_memory(&png).expect("PNG").to_rgb8();
    let cli_img = image::open(&cli_png).expect("PNG").to_rgb8();
    assert_eq!(api_img.dimensions(), (96, 64));
    assert!(
        api_img == cli_img,
        "/api/render must render as `pistex render`"
    );
    let (status, glsl) = post(
        &agent,
        &format!("{}/api/shader", server.url),
        &[],
        format!(r#"{{"texture":{{"model":{model_text}}},"lang":"glsl-es"}}"#).as_bytes(),
    );
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&glsl));
    let cli_glsl = dir.path().join("s.frag");
    let out = Command::new(env!("CARGO_BIN_EXE_pistex"))
        .arg("shader")
        .arg(&cli_model)
        .args(["--lang", "glsl-es", "-o"])
        .arg(&cli_glsl)
        .output()
        .expect("cli");
    assert!(out.status.success(), "cli shader");
    assert!(
        glsl == std::fs::read(&cli_glsl).expect("shader"),
        "/api/shader must export as `pistex shader`"
    );

    // A truncated PNG: 400 with the message the CLI prints for the same file.
    let broken = dir.path().join("broken.png");
    std::fs::write(&broken, &photo[..photo.len() / 3]).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_pistex"))
        .arg("analyze")
        .arg(&broken)
        .arg("-o")
        .arg(dir.path().join("x.json"))
        .output()
        .expect("cli");
    let cli_line = String::from_utf8_lossy(&out.stderr)
        .lines()
        .next()
        .unwrap_or_default()
        .to_owned();
    let cli_message = cli_line
        .strip_prefix("pistex: ")
        .expect("cli error line")
        .replace(&broken.display().to_string(), "broken.png");
    let (status, body) = post(
        &agent,
        &url,
        &[("x-filename", "broken.png")],
        &photo[..photo.len() / 3],
    );
    assert_eq!(status, 400);
    assert_eq!(error_of(&body), cli_message);

    // Not an image, too small an image, an empty upload, a multipart without the field.
    for (name, data, needle) in [
        (
            "notes.png",
            b"hello, this is not a picture".to_vec(),
            "failed to read photo notes.png",
        ),
        ("empty.png", Vec::new(), "failed to read photo empty.png"),
    ] {
        let (status, body) = post(&agent, &url, &[("x-filename", name)], &data);
        assert_eq!(status, 400, "{name}");
        assert!(
            error_of(&body).contains(needle),
            "{name}: {}",
            error_of(&body)
        );
    }
    let tiny = {
        let mut png = Vec::new();
        image::RgbImage::new(8, 8)
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .expect("encode");
        png
    };
    let (status, body) = post(&agent, &url, &[("x-filename", "tiny.png")], &tiny);
    assert_eq!(status, 400);
    assert!(error_of(&body).contains("tiny.png"), "{}", error_of(&body));
    let (ct, body) = multipart("picture", "rock.png", &photo);
    let (status, body) = post(&agent, &url, &[("content-type", &ct)], &body);
    assert_eq!(status, 400);
    assert!(error_of(&body).contains("photo"), "{}", error_of(&body));

    // Over the limit, raw and multipart: 413 and a message that names the limit.
    // (As curl and browsers do, announce the body: the server answers before it reads it.)
    let big = vec![7u8; 5 << 20];
    let expect = ("expect", "100-continue");
    let (status, body) = post(&agent, &url, &[("x-filename", "big.png"), expect], &big);
    assert_eq!(status, 413);
    assert!(error_of(&body).contains("4 MiB"), "{}", error_of(&body));
    let (ct, body) = multipart("photo", "big.png", &big);
    let (status, body) = post(&agent, &url, &[("content-type", &ct), expect], &body);
    assert_eq!(status, 413);
    assert!(error_of(&body).contains("4 MiB"), "{}", error_of(&body));

    // Malformed JSON and models.
    for body in [
        "{".to_owned(),
        r#"{"texture":{"model":{"format":1}}}"#.to_owned(),
        format!(
            r#"{{"texture":{{"model":{}}},"scale":-1}}"#,
            String::from_utf8_lossy(&raw)
        ),
    ] {
        let (status, answer) = post(
            &agent,
            &format!("{}/api/view", server.url),
            &[("content-type", "application/json")],
            body.as_bytes(),
        );
        assert_eq!(status, 400, "{body:.60}");
        assert!(!error_of(&answer).is_empty());
    }
    let (status, _) = post(
        &agent,
        &format!("{}/api/render", server.url),
        &[],
        format!(
            r#"{{"texture":{{"model":{}}},"width":100000,"height":100000}}"#,
            String::from_utf8_lossy(&raw)
        )
        .as_bytes(),
    );
    assert_eq!(status, 400, "a 10-gigapixel render must be refused");
    server.assert_wrote_nothing();
}

/// Every API route with hostile parameters (negative, zero, huge, malformed, missing) answers
/// 4xx with a message, never 5xx, and the server keeps serving.
#[test]
fn every_route_refuses_hostile_parameters_with_4xx() {
    let server = Server::start(&["--max-megapixels", "1"]);
    let agent = agent();
    let photo = std::fs::read(testdata("walnut_gimp.png")).expect("photo");
    let (status, model) = post(&agent, &format!("{}/api/analyze", server.url), &[], &photo);
    assert_eq!(status, 200, "analysis");
    let model = String::from_utf8(model).expect("utf-8");
    let texture = |extra: &str| format!(r#"{{"model": {model}{extra}}}"#);
    let json = [("content-type", "application/json")];
    let posts: Vec<(&str, String)> = vec![
        (
            "render",
            format!(
                r#"{{"texture": {}, "width": 64, "height": 64, "scale": -1}}"#,
                texture("")
            ),
        ),
        (
            "render",
            format!(
                r#"{{"texture": {}, "width": 64, "height": 64, "scale": 0}}"#,
                texture("")
            ),
        ),
        (
            "render",
            format!(
                r#"{{"texture": {}, "width": 64, "height": 64, "scale": 1e-300}}"#,
                texture("")
            ),
        ),
        (
            "render",
            format!(
                r#"{{"texture": {}, "width": 64, "height": 64, "origin": [1e308, 0]}}"#,
                texture("")
            ),
        ),
        (
            "render",
            format!(
                r#"{{"texture": {}, "width": 64, "height": 64, "z": -1e300}}"#,
                texture("")
            ),
        ),
        (
            "render",
            format!(
                r#"{{"texture": {}, "width": 0, "height": 64}}"#,
                texture("")
            ),
        ),
        (
            "render",
            format!(
                r#"{{"texture": {}, "width": 4294967295, "height": 4294967295}}"#,
                texture("")
            ),
        ),
        (
            "render",
            format!(
                r#"{{"texture": {}, "width": -3, "height": 64}}"#,
                texture("")
            ),
        ),
        (
            "render",
            r#"{"texture": {"model": {"format": 1}}, "width": 8, "height": 8}"#.to_owned(),
        ),
        (
            "view",
            format!(r#"{{"texture": {}, "scale": -1}}"#, texture("")),
        ),
        (
            "view",
            format!(r#"{{"texture": {}, "scale": 0}}"#, texture("")),
        ),
        (
            "view",
            format!(
                r#"{{"texture": {}}}"#,
                texture(r#", "band_gains": [-1, 2]"#)
            ),
        ),
        (
            "view",
            format!(r#"{{"texture": {}}}"#, texture(r#", "band_gains": [1e39]"#)),
        ),
        (
            "view",
            format!(r#"{{"texture": {}}}"#, texture(r#", "contrast": -2"#)),
        ),
        (
            "view",
            format!(r#"{{"texture": {}}}"#, texture(r#", "contrast": 0"#)),
        ),
        (
            "view",
            format!(
                r#"{{"texture": {}}}"#,
                texture(&format!(r#", "morph": {{"model": {model}, "t": 2}}"#))
            ),
        ),
        (
            "view",
            format!(
                r#"{{"texture": {}}}"#,
                texture(r#", "morph": {"model": {"format": 9}, "t": 0.5}"#)
            ),
        ),
        (
            "shader",
            format!(r#"{{"texture": {}, "lang": "cuda"}}"#, texture("")),
        ),
        (
            "shader",
            format!(
                r#"{{"texture": {}, "lang": "wgsl", "entry": "main"}}"#,
                texture("")
            ),
        ),
        (
            "shader",
            format!(
                r#"{{"texture": {}, "lang": "glsl-es", "entry": "compute"}}"#,
                texture("")
            ),
        ),
        (
            "shader",
            format!(
                r#"{{"texture": {}, "lang": "spv", "entry": "function"}}"#,
                texture("")
            ),
        ),
        ("shader", "{}".to_owned()),
        ("render", "not json".to_owned()),
        ("material", "{}".to_owned()),
        ("material", r#"{"model": {"format": 99}}"#.to_owned()),
        ("material", r#"{"model": 1}"#.to_owned()),
        ("material-tiles", "not json".to_owned()),
        ("detail", "not json".to_owned()),
        // The Gaussian model has no detail texture.
        (
            "detail",
            format!(r#"{{"texture": {}}}"#, texture(r#", "structure": false"#)),
        ),
        (
            "view",
            format!(r#"{{"texture": {}}}"#, texture(r#", "structure": "yes""#)),
        ),
        (
            "material-tiles",
            r#"{"model": {"format": 3, "maps": []}}"#.to_owned(),
        ),
    ];
    for (route, body) in &posts {
        let url = format!("{}/api/{route}", server.url);
        let (status, reply) = post(&agent, &url, &json, body.as_bytes());
        assert!(
            (400..500).contains(&status),
            "{route} {body:.120}: {status} {}",
            String::from_utf8_lossy(&reply)
        );
        assert!(!error_of(&reply).is_empty(), "{route}: a message");
    }
    for (route, body) in [
        ("analyze", &b""[..]),
        ("analyze", b"garbage"),
        ("compare", b"garbage"),
        ("analyze?structure=sometimes", &photo[..]),
        ("analyze?structure=on&structure_size=8", &photo[..]),
        ("analyze?colour=red", &photo[..]),
    ] {
        let url = format!("{}/api/{route}", server.url);
        let (status, reply) = post(&agent, &url, &[], body);
        assert!(
            (400..500).contains(&status),
            "{route}: {status} {}",
            String::from_utf8_lossy(&reply)
        );
    }
    for query in [
        "seed=1&size=7",
        "seed=1&size=4096&dims=3",
        "seed=1&size=16&dims=5",
        "seed=-1&size=16",
        "size=16",
        "seed=1&size=99999999999",
    ] {
        let url = format!("{}/api/tile?{query}", server.url);
        let mut resp = agent.get(&url).call().expect("request");
        let status = resp.status().as_u16();
        let _ = resp.body_mut().read_to_vec();
        assert!((400..500).contains(&status), "tile {query}: {status}");
    }
    for route in ["render", "view", "shader", "compare", "analyze", "material"] {
        let url = format!("{}/api/{route}", server.url);
        let mut resp = agent.get(&url).call().expect("request");
        assert!((400..500).contains(&resp.status().as_u16()), "GET {route}");
        let _ = resp.body_mut().read_to_vec();
    }
    let (status, _) = post(&agent, &format!("{}/api/analyze", server.url), &[], &photo);
    assert_eq!(
        status, 200,
        "the server still serves after the hostile requests"
    );
}

#[test]
fn fifty_concurrent_analyses_complete() {
    let server = Server::start(&[]);
    let photo = std::fs::read(testdata("gravel_skimage.png")).expect("photo");
    let url = format!("{}/api/analyze", server.url);
    let start = Instant::now();
    let answers: Vec<(u16, Vec<u8>)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..50)
            .map(|_| {
                let (url, photo) = (&url, &photo);
                s.spawn(move || post(&agent(), url, &[("x-filename", "gravel.png")], photo))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("thread"))
            .collect()
    });
    eprintln!(
        "50 concurrent analyses of a 512² photo: {:.1} s",
        start.elapsed().as_secs_f64()
    );
    for (status, body) in &answers {
        assert_eq!(*status, 200, "{}", String::from_utf8_lossy(body));
        assert_eq!(
            body, &answers[0].1,
            "every analysis of one photo is the same"
        );
    }
    server.assert_wrote_nothing();
}

/// Slow-loris clients, a slow upload, malformed multipart bodies and 200 requests at
/// once; the server answers each correctly and stays up.
#[test]
fn server_survives_slow_malformed_and_many_clients() {
    use std::io::{Read, Write};
    let server = Server::start(&["--request-timeout", "2"]);
    let addr = server.url.trim_start_matches("http://").to_owned();
    let agent = agent();

    // 100 slow-loris connections: headers one byte at a time, never finished.
    let loris: Vec<std::net::TcpStream> = (0..100)
        .map(|_| {
            let mut s = std::net::TcpStream::connect(&addr).expect("connect");
            s.write_all(b"POST /api/analyze HTTP/1.1\r\nHost: x\r\nX-Slow: ")
                .expect("write");
            s
        })
        .collect();

    // A slow upload: complete headers, then the body one byte per 300 ms.
    let mut slow = std::net::TcpStream::connect(&addr).expect("connect");
    slow.write_all(b"POST /api/analyze HTTP/1.1\r\nHost: x\r\nContent-Length: 1000\r\n\r\n")
        .expect("write");
    let slow_thread = std::thread::spawn(move || {
        for _ in 0..40 {
            if slow.write_all(b"x").is_err() {
                break;
            }
            std::thread::sleep(Duration::from_millis(300));
        }
        let mut answer = String::new();
        let _ = slow.read_to_string(&mut answer);
        answer
    });

    // 200 requests at once while they hang on: every one answered correctly.
    let tile_url = format!("{}/api/tile?seed=5&size=16", server.url);
    let want: Vec<u8> = pistex::noise::Tile::shared(
        5,
        16,
        pistex::noise::Dims::Two,
        pistex::noise::NoiseKind::CookDeRose,
    )
    .expect("tile")
    .data()
    .iter()
    .flat_map(|v| v.to_le_bytes())
    .collect();
    let start = Instant::now();
    let ok = std::thread::scope(|s| {
        let handles: Vec<_> = (0..200)
            .map(|_| {
                let (url, agent) = (&tile_url, &agent);
                s.spawn(move || {
                    let mut r = agent.get(url).call().expect("request");
                    let status = r.status().as_u16();
                    (status, r.body_mut().read_to_vec().expect("body"))
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("thread"))
            .filter(|(status, body)| *status == 200 && body == &want)
            .count()
    });
    eprintln!(
        "200 concurrent requests beside 100 slow-loris connections: {ok} correct in {:.2} s",
        start.elapsed().as_secs_f64()
    );
    assert_eq!(ok, 200, "every request answered correctly");

    // The slow upload is cut off with 408.
    let answer = slow_thread.join().expect("slow client");
    assert!(
        answer.starts_with("HTTP/1.1 408"),
        "slow upload: {answer:.80}"
    );
    // The slow-loris connections are closed by the header timeout.
    for mut s in loris {
        s.set_read_timeout(Some(Duration::from_secs(10)))
            .expect("timeout");
        let mut buf = Vec::new();
        let closed = match s.read_to_end(&mut buf) {
            Ok(_) => true,
            Err(e) => !matches!(
                e.kind(),
                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
            ),
        };
        assert!(closed, "a slow-loris connection stayed open");
    }

    // Malformed multipart bodies: 400 with a message.
    let url = format!("{}/api/analyze", server.url);
    for (ct, body) in [
        ("multipart/form-data; boundary=XYZ", b"garbage without any boundary".to_vec()),
        (
            "multipart/form-data; boundary=XYZ",
            b"--XYZ\r\nContent-Disposition: form-data; name=\"photo\"; filename=\"a.png\"\r\n\r\n\x89PNG".to_vec(),
        ),
        ("multipart/form-data", b"--XYZ--\r\n".to_vec()),
    ] {
        let (status, answer) = post(&agent, &url, &[("content-type", ct)], &body);
        assert_eq!(status, 400, "{ct}: {}", String::from_utf8_lossy(&answer));
        assert!(!error_of(&answer).is_empty());
    }
    // Still up.
    let mut page = agent.get(&format!("{}/", server.url)).call().expect("page");
    assert_eq!(page.status().as_u16(), 200);
    assert!(
        page.body_mut()
            .read_to_string()
            .expect("html")
            .contains("pistex editor")
    );
    server.assert_wrote_nothing();
}

// ---- the page in a browser ---------------------------------------------------------------------

/// A running chromedriver on a free port; killed on drop.
struct Driver {
    child: Child,
    port: u16,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("free port")
        .port()
}

/// chromedriver and chromium, or `None` (skip) when either is missing and not required.
fn browser() -> Option<(Driver, String)> {
    let driver = std::env::var("PISTEX_CHROMEDRIVER").unwrap_or_else(|_| "chromedriver".into());
    let chromium = std::env::var("PISTEX_CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    let required = std::env::var_os("PISTEX_REQUIRE_BROWSER").is_some();
    let have_chromium = Path::new(&chromium).exists();
    let port = free_port();
    let child = Command::new(&driver)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn();
    match (child, have_chromium) {
        (Ok(child), true) => {
            let d = Driver { child, port };
            let start = Instant::now();
            while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
                assert!(
                    start.elapsed() < Duration::from_secs(30),
                    "chromedriver did not start"
                );
                std::thread::sleep(Duration::from_millis(50));
            }
            Some((d, chromium))
        }
        _ => {
            assert!(
                !required,
                "chromium ({chromium}) and chromedriver ({driver}) are required here"
            );
            crate::common::skipped(
                "chromium or chromedriver missing (apt-get install chromium chromium-driver)",
            );
            None
        }
    }
}

type Client = fantoccini::Client;

/// A chromium session through `driver`: headless, WebGL2 on `SwiftShader`, a fresh profile in
/// `profile`, scripts allowed 300 s (`SwiftShader` draws the blended solid texture, four corners of
/// 27 taps per band, in tens of seconds per frame of the sphere; scripts wait behind a frame in
/// progress).
async fn session(driver: &Driver, chromium: &str, profile: &Path) -> Client {
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        serde_json::json!({
            "binary": chromium,
            "args": [
                "--headless=new", "--no-sandbox", "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
                "--disable-background-networking", "--disable-component-update",
                "--disable-sync", "--disable-quic", "--no-first-run", "--disable-default-apps",
                "--disable-dev-shm-usage", "--window-size=1500,1150",
                format!("--user-data-dir={}", profile.display()),
            ],
        }),
    );
    let connector = hyper_util::client::legacy::connect::HttpConnector::new();
    let c = fantoccini::ClientBuilder::new(connector)
        .capabilities(caps)
        .connect(&format!("http://127.0.0.1:{}", driver.port))
        .await
        .expect("connect to chromedriver");
    c.update_timeouts(fantoccini::wd::TimeoutConfiguration::new(
        Some(Duration::from_secs(300)),
        Some(Duration::from_secs(300)),
        Some(Duration::from_secs(0)),
    ))
    .await
    .expect("timeouts");
    c
}

/// Runs `test` on the editor's page in chromium (a fresh `pistex serve`, a fresh profile, whose
/// folder `test` may write in), then checks that the server wrote nothing; skips where there is
/// no browser ([`browser`]).
fn on_page(test: impl AsyncFnOnce(Client, &Path)) {
    let Some((driver, chromium)) = browser() else {
        return;
    };
    let server = Server::start(&[]);
    let profile = tempfile::tempdir().expect("profile dir");
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    runtime.block_on(async {
        let c = session(&driver, &chromium, profile.path()).await;
        c.goto(&format!("{}/", server.url))
            .await
            .expect("open the page");
        test(c, profile.path()).await;
    });
    server.assert_wrote_nothing();
}

async fn js(c: &Client, script: &str) -> serde_json::Value {
    c.execute(script, vec![]).await.expect("script")
}

/// Waits until the page is idle and has drawn more than `after` times; panics on an error status.
async fn settle(c: &Client, after: u64) -> u64 {
    let start = Instant::now();
    loop {
        let v = js(
            c,
            "return [window.pistex.idle(), window.pistex.drawn(), document.getElementById('status').dataset.state, window.pistex.status()];",
        )
        .await;
        assert_ne!(v[2], "error", "page error: {}", v[3]);
        let drawn = v[1].as_u64().unwrap_or(0);
        if v[0] == true && drawn > after {
            return drawn;
        }
        assert!(
            start.elapsed() < Duration::from_secs(240),
            "page did not settle: {v}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// The canvas as RGB bytes (top row first) and its view.
async fn canvas(c: &Client) -> (Vec<u8>, serde_json::Value) {
    let b64 = js(c, "return window.pistex.pixels();").await;
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(b64.as_str().expect("base64 string"))
        .expect("base64");
    (bytes, js(c, "return window.pistex.view();").await)
}

/// The frame of the page's view (`window.pistex.view()`): its size, origin and scale, and its
/// depth for a slice of the solid texture.
fn frame_of(view: &serde_json::Value) -> Frame {
    let f = |k: &str| view[k].as_f64().expect("number");
    let frame = Frame::new(f("width") as u32, f("height") as u32)
        .with_origin([
            view["origin"][0].as_f64().expect("x"),
            view["origin"][1].as_f64().expect("y"),
        ])
        .with_scale(f("scale"));
    if view["mode"] == "slice" {
        frame.with_z(Some(f("z")))
    } else {
        frame
    }
}

/// The CPU render of the page's current model and view, as 8-bit RGB.
async fn cpu_render(c: &Client, view: &serde_json::Value) -> Vec<u8> {
    let model = js(c, "return window.pistex.model();").await;
    let t = Texture::from_json(model.as_str().expect("model text")).expect("model");
    let frame = frame_of(view);
    t.render(&frame)
        .expect("render")
        .iter()
        .flatten()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect()
}

fn mean_abs(a: &[u8], b: &[u8]) -> f64 {
    assert_eq!(a.len(), b.len(), "sizes differ");
    a.iter()
        .zip(b)
        .map(|(&x, &y)| f64::from(x.abs_diff(y)))
        .sum::<f64>()
        / a.len() as f64
}

fn energies(rgb: &[u8], view: &serde_json::Value) -> Vec<f64> {
    let px: Vec<[f32; 3]> = rgb
        .chunks(3)
        .map(|p| [p[0], p[1], p[2]].map(|v| f32::from(v) / 255.0))
        .collect();
    let w = view["width"].as_u64().expect("width") as u32;
    let h = view["height"].as_u64().expect("height") as u32;
    band_energies_db(&px, w, h).expect("size")
}

#[test]
fn editor_renders_like_the_cpu_and_its_sliders_edit_bands() {
    on_page(async |c, profile| {
        // The Gaussian model, whose bands the sliders edit (the ripples' photo has structure:
        // `auto` would add the layer, which takes no edits).
        js(&c, "window.pistex.setAnalysis('off', null);").await;
        let mut drawn = upload_photo(&c, "sand_ripples_wide_ufoai.png", 0).await;

        // 1. Browser vs CPU at scale 1, zoomed out 8× (anti-aliased) and on a slice of the solid.
        let mut report = Vec::new();
        for (setup, what) in [
            (
                "window.pistex.setView([37.5, -120.25], 1, 0);",
                "2D, scale 1",
            ),
            (
                "window.pistex.setView([-900, 400], 1 / 6, 0);",
                "2D, scale 1/6",
            ),
            (
                "window.pistex.setMode('slice'); window.pistex.setView([12, 34], 1, 21);",
                "solid slice z = 21",
            ),
        ] {
            js(&c, setup).await;
            drawn = settle(&c, drawn).await;
            let (gpu, view) = canvas(&c).await;
            let cpu = cpu_render(&c, &view).await;
            let d = mean_abs(&gpu, &cpu);
            let max = gpu
                .iter()
                .zip(&cpu)
                .map(|(a, b)| a.abs_diff(*b))
                .max()
                .unwrap_or(0);
            let differ = gpu.iter().zip(&cpu).filter(|(a, b)| a != b).count();
            eprintln!(
                "browser vs CPU, {what}: mean |diff| {d:.6}/255, max {max}/255, {differ} of {} values differ",
                gpu.len()
            );
            report.push((what, d));
            assert!(
                d <= 2.0,
                "{what}: browser differs from the CPU by {d:.3}/255 on average"
            );
        }

        // 2. A band slider changes its band's energy, not the others'.
        js(
            &c,
            "window.pistex.setMode('2d'); window.pistex.setView([0, 0], 1, 0);",
        )
        .await;
        drawn = settle(&c, drawn).await;
        let (before, view) = canvas(&c).await;
        let band = 2;
        slide(&c, &format!("band-{band}"), "0.3").await;
        drawn = settle(&c, drawn).await;
        let (after, _) = canvas(&c).await;
        let (e0, e1) = (energies(&before, &view), energies(&after, &view));
        let change: Vec<f64> = e0.iter().zip(&e1).map(|(a, b)| b - a).collect();
        eprintln!("band {band} gain 0.3: octave energy change (dB) {change:.2?}");
        assert!(
            change[band] < -4.0,
            "band {band} must lose energy: {change:.2?}"
        );
        for (i, d) in change.iter().enumerate() {
            if i.abs_diff(band) >= 2 && i < 6 {
                assert!(d.abs() < 1.0, "band {i} must keep its energy: {change:.2?}");
            }
        }

        // 2b. The sand ripples' model is directional: the rotation slider turns it, the view shows it
        // (a tile per band, fetched from /api/tile2d), still as the CPU renders it.
        let direction = |m: &serde_json::Value| {
            pistex::Model::from_json(m.as_str().expect("model text"))
                .expect("model")
                .direction()
                .expect("a directional model")
                .0
        };
        let before = direction(&js(&c, "return window.pistex.model();").await);
        slide(&c, "rotate", "30").await;
        drawn = settle(&c, drawn).await;
        let (gpu, view) = canvas(&c).await;
        let after = direction(&js(&c, "return window.pistex.model();").await);
        let d = mean_abs(&gpu, &cpu_render(&c, &view).await);
        eprintln!(
            "rotate 30°: model direction {before:.2}° → {after:.2}°; browser vs CPU mean |diff| {d:.6}/255"
        );
        assert!(
            pistex::measure::direction_difference_deg(after, before + 30.0) < 0.5,
            "rotation: {before}° → {after}°"
        );
        assert!(
            d <= 2.0,
            "rotated: browser differs from the CPU by {d:.3}/255"
        );
        slide(&c, "rotate", "0").await;
        drawn = settle(&c, drawn).await;

        // 3. Morph half way to a second model (a model file analysed by the CLI): still the CPU's
        // render of the page's (morphed, edited) model.
        let second = profile.join("sand.pistex.json");
        let out = Command::new(env!("CARGO_BIN_EXE_pistex"))
            .arg("analyze")
            .arg(testdata("sand_etr.png"))
            .arg("-o")
            .arg(&second)
            .output()
            .expect("cli");
        assert!(out.status.success(), "analyze sand");
        c.find(fantoccini::Locator::Id("second-input"))
            .await
            .expect("second input")
            .send_keys(&second.canonicalize().expect("path").display().to_string())
            .await
            .expect("upload the second model");
        drawn = settle(&c, drawn).await;
        slide(&c, "morph", "0.5").await;
        settle(&c, drawn).await;
        let (gpu, view) = canvas(&c).await;
        let model = js(&c, "return window.pistex.model();").await;
        assert!(
            model.as_str().is_some_and(|m| m.contains("sigma")),
            "the morphed, edited model pins σ"
        );
        let d = mean_abs(&gpu, &cpu_render(&c, &view).await);
        eprintln!("browser vs CPU, morph t = 0.5 with band 2 at 0.3: mean |diff| {d:.6}/255");
        assert!(
            d <= 2.0,
            "morph: browser differs from the CPU by {d:.3}/255"
        );

        // 4. Compare and the sphere draw without errors; then the screenshot.
        compare(&c).await;
        // Stop the rotation first: SwiftShader takes many seconds per frame of the blended solid
        // texture, so the sphere is drawn once, for the screenshot.
        js(&c, "document.getElementById('spin').checked = false;").await;
        js(&c, "window.pistex.setMode('sphere');").await;
        // Reading the canvas back waits for the sphere's frame (the script may take minutes;
        // the screenshot would give up after 10 s of a frame in progress).
        js(&c, "window.pistex.pixels(); return 0;").await;
        assert_no_error(&c).await;
        let png = c.screenshot().await.expect("screenshot");
        let shot = image::load_from_memory(&png).expect("screenshot is a PNG");
        assert!(
            shot.width() >= 1000,
            "screenshot {}x{}",
            shot.width(),
            shot.height()
        );
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
        std::fs::write(dir.join("editor.png"), &png).expect("save screenshot");
        if let Some(path) = std::env::var_os("PISTEX_SCREENSHOT") {
            std::fs::write(path, &png).expect("save screenshot");
        }
        c.close().await.expect("close");
    });
}

/// 8-bit values of `v` in `[0, 1]`, as a UNORM colour target stores them.
fn unorm(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// The material view (`loadMaterial`): each map's tab and the normal's as the CPU renders them,
/// and the lit view as the CPU lights the same maps, before and after the light turns.
#[test]
fn editor_shows_a_material_and_lights_it() {
    let material = plaster_material();
    on_page(async |c, _| {
        load_material(&c, &material).await;
        let mut drawn = settle(&c, 0).await;
        js(&c, "window.pistex.setView([-140.5, 60.25], 1, 0);").await;
        drawn = settle(&c, drawn).await;
        let (_, view) = canvas(&c).await;
        let frame = frame_of(&view);
        let (w, h) = (frame.width, frame.height);
        let values = material.render(&frame).expect("render");
        let n = material.outputs();
        let (strength, convention) = material.normal_defaults();
        let mut normals = vec![[0.0f32; 3]; (w * h) as usize];
        let weights = material.height_weights();
        material
            .render_normal_rows(&frame, 0, (&weights, strength, convention), &mut normals)
            .expect("normals");
        let map_rgb = |m: usize| -> Vec<u8> {
            let r = material.map_outputs(m);
            values
                .chunks_exact(n)
                .flat_map(|px| {
                    let v = &px[r.clone()];
                    match v.len() {
                        1 => [v[0]; 3],
                        2 => [v[0], v[1], 0.0],
                        _ => [v[0], v[1], v[2]],
                    }
                    .map(unorm)
                })
                .collect()
        };
        let normal_rgb: Vec<u8> = normals
            .iter()
            .flat_map(|v| v.map(|c| unorm(0.5 * c + 0.5)))
            .collect();
        for (m, name) in ["albedo", "height", "specular"].iter().enumerate() {
            js(&c, &format!("window.pistex.setTab('{name}');")).await;
            drawn = settle(&c, drawn).await;
            let d = mean_abs(&canvas(&c).await.0, &map_rgb(m));
            eprintln!("material tab {name}: mean |browser - CPU| {d:.4}/255");
            assert!(
                d <= 2.0,
                "{name}: the browser differs from the CPU by {d:.3}/255"
            );
        }
        js(&c, "window.pistex.setTab('normal');").await;
        drawn = settle(&c, drawn).await;
        let d = mean_abs(&canvas(&c).await.0, &normal_rgb);
        eprintln!("material tab normal: mean |browser - CPU| {d:.4}/255");
        assert!(
            d <= 2.0,
            "normal: the browser differs from the CPU by {d:.3}/255"
        );
        // Lit: the 8-bit albedo shaded by the 8-bit normal (as the page reads its targets).
        let green = if convention == pistex::NormalConvention::DirectX {
            -1.0
        } else {
            1.0
        };
        let albedo = map_rgb(0);
        let lit = |light: &serde_json::Value| -> Vec<u8> {
            let l: Vec<f32> = (0..3)
                .map(|k| light[k].as_f64().expect("light") as f32)
                .collect();
            normal_rgb
                .chunks_exact(3)
                .zip(albedo.chunks_exact(3))
                .flat_map(|(nb, ab)| {
                    let mut v = [0usize, 1, 2].map(|k| f32::from(nb[k]) / 255.0 * 2.0 - 1.0);
                    v[1] *= green;
                    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                    let dot = (v[0] * l[0] + v[1] * l[1] + v[2] * l[2]) / len;
                    let shade = 0.15 + 0.85 * dot.max(0.0);
                    [0, 1, 2].map(|k| unorm(f32::from(ab[k]) / 255.0 * shade))
                })
                .collect()
        };
        js(
            &c,
            "window.pistex.setTab('lit'); window.pistex.setLight(135, 40);",
        )
        .await;
        drawn = settle(&c, drawn).await;
        let first = canvas(&c).await.0;
        let d = mean_abs(&first, &lit(&js(&c, "return window.pistex.light();").await));
        js(&c, "window.pistex.setLight(315, 40);").await;
        settle(&c, drawn).await;
        let second = canvas(&c).await.0;
        let d2 = mean_abs(
            &second,
            &lit(&js(&c, "return window.pistex.light();").await),
        );
        let turned = mean_abs(&first, &second);
        eprintln!(
            "material lit: mean |browser - CPU| {d:.4}/255 and {d2:.4}/255 (light from 135° and 315°); the turn changes the view by {turned:.2}/255"
        );
        assert!(
            d <= 2.0 && d2 <= 2.0,
            "lit view differs from the CPU: {d:.3}, {d2:.3}"
        );
        assert!(
            turned >= 2.0,
            "turning the light must change the view: {turned:.3}/255"
        );
        let png = c.screenshot().await.expect("screenshot");
        std::fs::write(
            Path::new(env!("CARGO_TARGET_TMPDIR")).join("editor-material.png"),
            &png,
        )
        .expect("save screenshot");
        if let Some(path) = std::env::var_os("PISTEX_MATERIAL_SCREENSHOT") {
            std::fs::write(path, &png).expect("save screenshot");
        }
        c.close().await.expect("close");
    });
}

/// The state of the page's controls, as JSON: whether a photo is shown, the band sliders, the
/// orientation and material lines, the comparison's rows, and each control's `disabled` and
/// tooltip (its own or its label's).
const CONTROLS: &str = r##"
const $ = (id) => document.getElementById(id);
const ctl = (el) => ({ disabled: el.disabled, title: el.title || (el.closest("label") || {}).title || "" });
const ids = ["compare", "spin", "z", "morph", "second-input", "contrast", "rotate", "anisotropy",
  "reset-edits", "dl-model", "dl-png", "dl-shader", "dl-tiles"];
const controls = Object.fromEntries(ids.map((id) => [id, ctl($(id))]));
for (const m of ["slice", "sphere"]) controls[m] = ctl(document.querySelector(`input[name="mode"][value="${m}"]`));
return {
  photo: $("photo").hasAttribute("src"),
  bands: [...document.querySelectorAll("#band-sliders input")].map((s) => s.disabled),
  band_box: $("band-sliders").textContent,
  band_title: $("band-sliders").title,
  direction: $("direction-out").textContent,
  tabs: $("material-tabs").textContent,
  label: $("view-label").textContent,
  stats: $("stats").rows.length,
  controls,
  spin: $("spin").checked,
  slow: $("slow").hidden ? "" : $("slow").textContent,
  mode: window.pistex.view().mode,
};"##;

/// The material of the plaster's albedo, height and specular maps.
fn plaster_material() -> pistex::Material {
    let maps: Vec<pistex::MapExample> = ["albedo", "height", "specular"]
        .iter()
        .map(|n| {
            let path = testdata(&format!("maps/plaster_cube2/{n}.png"));
            pistex::MapExample::new(*n, pistex::Example::open(&path).expect("map"))
        })
        .collect();
    // The Gaussian material: the editor takes no structure layer yet.
    let params = pistex::AnalysisParams::default().with_structure(pistex::StructureMode::Off);
    pistex::analyze_maps(&maps, &params).expect("maps")
}

/// Loads `material` into the page (`loadMaterial`).
async fn load_material(c: &Client, material: &pistex::Material) {
    let text = serde_json::to_string(&material.model().to_json()).expect("json string");
    js(c, &format!("window.pistex.loadMaterial({text});")).await;
}

/// Sets the slider `id` to `value` as a user would (an `input` event).
async fn slide(c: &Client, id: &str, value: &str) {
    js(
        c,
        &format!(
            "const s = document.getElementById('{id}'); s.value = '{value}'; s.dispatchEvent(new Event('input'));"
        ),
    )
    .await;
}

/// Asserts that the page's status is not an error.
async fn assert_no_error(c: &Client) {
    let state = js(c, "return document.getElementById('status').dataset.state;").await;
    assert_ne!(
        state,
        "error",
        "{}",
        js(c, "return window.pistex.status();").await
    );
}

/// Clicks Compare and waits for its table.
async fn compare(c: &Client) {
    c.find(fantoccini::Locator::Id("compare"))
        .await
        .expect("compare button")
        .click()
        .await
        .expect("click");
    let start = Instant::now();
    while js(c, "return document.getElementById('stats').rows.length;").await == 0 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no compare table"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Uploads `photo` (a testdata file) through the photo pane's file input and waits for its view.
async fn upload_photo(c: &Client, photo: &str, drawn: u64) -> u64 {
    let input = c
        .find(fantoccini::Locator::Id("photo-input"))
        .await
        .expect("file input");
    let path = testdata(photo).canonicalize().expect("photo path");
    input
        .send_keys(&path.display().to_string())
        .await
        .expect("upload");
    settle(c, drawn).await
}

/// The bands of the page's current (photo) model.
async fn page_bands(c: &Client) -> usize {
    let model = js(c, "return window.pistex.model();").await;
    Texture::from_json(model.as_str().expect("model text"))
        .expect("model")
        .model()
        .bands()
}

/// Each loaded model resets the page: a material after a photo clears the photo, its band
/// sliders, orientation and comparison, and disables what does not apply to a material (with a
/// tooltip saying why); a photo after the material brings back the photo's controls and draws
/// the new photo's texture, not the material. On a software rasteriser the sphere starts still,
/// with a line saying why.
#[test]
fn editor_resets_for_each_model_and_disables_what_does_not_apply() {
    let material = plaster_material();
    let material_bands = material.model().bands();
    on_page(async |c, _| {
        // Before any model: nothing to compare or download.
        let empty = js(&c, CONTROLS).await;
        for id in ["compare", "dl-model", "second-input"] {
            assert_eq!(empty["controls"][id]["disabled"], true, "{id}: {empty}");
            assert_ne!(empty["controls"][id]["title"], "", "{id} has no tooltip");
        }

        // 1. A photo: its sliders, its photo, compare on; compared once.
        // Gaussian models (gravel's photo has structure, which would disable the edits).
        js(&c, "window.pistex.setAnalysis('off', null);").await;
        let mut drawn = upload_photo(&c, "rock_nexuiz.png", 0).await;
        let rock_bands = page_bands(&c).await;
        let photo = js(&c, CONTROLS).await;
        assert_eq!(photo["photo"], true, "{photo}");
        assert_eq!(photo["bands"].as_array().map(Vec::len), Some(rock_bands));
        for id in [
            "compare",
            "slice",
            "sphere",
            "spin",
            "second-input",
            "contrast",
            "dl-model",
        ] {
            assert_eq!(photo["controls"][id]["disabled"], false, "{id}: {photo}");
        }
        compare(&c).await;

        // 2. A material: the photo's state is gone, and what does not apply is disabled.
        load_material(&c, &material).await;
        drawn = settle(&c, drawn).await;
        let m = js(&c, CONTROLS).await;
        eprintln!("controls with a material: {m}");
        assert_eq!(
            m["photo"], false,
            "the photo pane still shows the photo: {m}"
        );
        assert_eq!(m["stats"], 0, "the photo's comparison is still shown: {m}");
        assert!(
            !m["direction"].as_str().unwrap_or("").contains('°'),
            "the photo's orientation is still shown: {m}"
        );
        assert_eq!(m["mode"], "2d");
        for id in [
            "compare",
            "slice",
            "sphere",
            "spin",
            "z",
            "morph",
            "second-input",
            "rotate",
            "anisotropy",
            "dl-model",
            "dl-png",
            "dl-shader",
            "dl-tiles",
        ] {
            assert_eq!(
                m["controls"][id]["disabled"], true,
                "{id} applies to a material? {m}"
            );
            let why = m["controls"][id]["title"].as_str().unwrap_or("");
            assert!(why.len() > 20, "{id}: no tooltip saying why ({why:?})");
        }
        // The band sliders are the material's where the library edits materials, else none,
        // with the reason.
        let bands = m["bands"].as_array().expect("bands");
        if bands.is_empty() {
            assert!(
                m["band_title"].as_str().unwrap_or("").len() > 20,
                "no reason for the missing band sliders: {m}"
            );
        } else {
            assert_eq!(bands.len(), material_bands, "{m}");
            let (before, _) = canvas(&c).await;
            slide(&c, "band-0", "0").await;
            drawn = settle(&c, drawn).await;
            let (after, _) = canvas(&c).await;
            let d = mean_abs(&before, &after);
            assert!(
                d > 0.5,
                "band 0's gain 0 must change the material: {d:.3}/255"
            );
        }
        // The solid views cannot be chosen for a material.
        js(&c, "window.pistex.setMode('sphere');").await;
        assert_eq!(js(&c, "return window.pistex.view().mode;").await, "2d");

        // 3. Another photo: the material is gone, and the view is the new photo's texture.
        drawn = upload_photo(&c, "gravel_skimage.png", drawn).await;
        let g = js(&c, CONTROLS).await;
        assert_eq!(g["photo"], true, "{g}");
        assert_eq!(g["tabs"], "no material loaded", "{g}");
        assert!(
            g["label"]
                .as_str()
                .unwrap_or("")
                .contains("gravel_skimage.png"),
            "{g}"
        );
        assert_eq!(
            g["bands"].as_array().map(Vec::len),
            Some(page_bands(&c).await),
            "{g}"
        );
        for id in [
            "compare",
            "slice",
            "sphere",
            "spin",
            "second-input",
            "dl-model",
        ] {
            assert_eq!(g["controls"][id]["disabled"], false, "{id}: {g}");
        }
        js(&c, "window.pistex.setView([10.5, -20.25], 1, 0);").await;
        settle(&c, drawn).await;
        let (pixels, view) = canvas(&c).await;
        let d = mean_abs(&pixels, &cpu_render(&c, &view).await);
        eprintln!("after material → photo: mean |browser - CPU| {d:.4}/255");
        assert!(
            d <= 2.0,
            "the view is not the new photo's texture: {d:.3}/255"
        );

        // 4. The sphere on this renderer: SwiftShader is a software one, so the sphere starts
        // without rotation and a line says why.
        let r = js(&c, "return window.pistex.renderer();").await;
        eprintln!("renderer: {r}");
        if r["software"] == true {
            js(&c, "window.pistex.setMode('sphere');").await;
            let s = js(&c, CONTROLS).await;
            assert_eq!(
                s["spin"], false,
                "the sphere turns on a software renderer: {s}"
            );
            assert!(
                s["slow"].as_str().unwrap_or("").contains("CPU"),
                "no line saying why the sphere is still: {s}"
            );
            // The one frame drawn (a script waits behind it) leaves no error.
            assert_no_error(&c).await;
        }
        c.close().await.expect("close");
    });
}

/// Max and mean |a − b| of two 8-bit images, and how many values differ.
fn differences(a: &[u8], b: &[u8]) -> (u8, f64, usize) {
    let max = a
        .iter()
        .zip(b)
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap_or(0);
    let differ = a.iter().zip(b).filter(|(x, y)| x != y).count();
    (max, mean_abs(a, b), differ)
}

/// The CPU render of `t` at the page's view, as 8-bit RGB.
fn cpu_render_of(t: &Texture, view: &serde_json::Value) -> Vec<u8> {
    t.render(&frame_of(view))
        .expect("render")
        .iter()
        .flatten()
        .map(|&v| unorm(v))
        .collect()
}

/// A structured texture (pebbles, analysed with the layer) drawn by WebGL2 with the exported
/// GLSL ES shader and the detail texture equals the CPU's render within 1/255, at scale 1 and
/// zoomed out (the layer's mips and fade); the structure toggle switches to the Gaussian model
/// (the CPU's render of `Texture::without_structure`), whose edits then apply, and back.
#[test]
fn editor_shows_a_structured_texture_and_toggles_its_layer() {
    on_page(async |c, _| {
        js(&c, "window.pistex.setAnalysis('on', 256);").await;
        let mut drawn = upload_photo(&c, "pebbles_sweethome3d.png", 0).await;
        let model = js(&c, "return window.pistex.model();").await;
        let structured = Texture::from_json(model.as_str().expect("model text")).expect("model");
        assert!(structured.has_structure(), "the page's model has no layer");
        let status = js(&c, "return window.pistex.status();").await;
        assert!(
            status
                .as_str()
                .is_some_and(|s| s.contains("structure layer")),
            "{status}"
        );

        // 1. The structured texture as the CPU renders it: within 1/255 at scale 1, at
        // power-of-two zooms and between them (1/3), where the detail's two mip levels mix (the
        // shader passes the CPU's level of detail to textureLod, docs/SHADERS.md).
        let mut first = Vec::new();
        for (setup, what, bar) in [
            (
                "window.pistex.setView([37.5, -120.25], 1, 0);",
                "scale 1",
                (1, 0.05),
            ),
            (
                "window.pistex.setView([-900, 400], 1 / 2, 0);",
                "scale 1/2",
                (1, 0.05),
            ),
            (
                "window.pistex.setView([-900, 400], 1 / 4, 0);",
                "scale 1/4",
                (1, 0.05),
            ),
            (
                "window.pistex.setView([-900, 400], 1 / 3, 0);",
                "scale 1/3",
                (1, 0.05),
            ),
            (
                "window.pistex.setView([0, 0], 1, 0);",
                "scale 1, origin 0",
                (1, 0.05),
            ),
        ] {
            js(&c, setup).await;
            drawn = settle(&c, drawn).await;
            let (gpu, view) = canvas(&c).await;
            let (max, mean, differ) = differences(&gpu, &cpu_render_of(&structured, &view));
            eprintln!(
                "structured, browser vs CPU, {what}: mean |diff| {mean:.6}/255, max {max}/255, {differ} of {} values differ",
                gpu.len()
            );
            assert!(
                max <= bar.0 && mean <= bar.1,
                "structured {what}: browser differs from the CPU by up to {max}/255, {mean:.4}/255 on average"
            );
            first = gpu;
        }
        // While the layer is shown the edits are disabled, with a reason.
        let controls = js(
            &c,
            "return ['structure', 'contrast', 'band-0', 'reset-edits'].map((id) => [document.getElementById(id).disabled, document.getElementById(id).title]);",
        )
        .await;
        assert_eq!(controls[0][0], false, "the toggle is enabled: {controls}");
        for k in 1..4 {
            assert_eq!(controls[k][0], true, "edits are disabled: {controls}");
            assert!(
                controls[k][1].as_str().is_some_and(|t| t.len() > 20),
                "{controls}"
            );
        }

        // 2. Off: the Gaussian model, as the CPU renders `without_structure`.
        js(&c, "window.pistex.setStructure(false);").await;
        drawn = settle(&c, drawn).await;
        let (off, view) = canvas(&c).await;
        let gaussian = structured.without_structure();
        let (max, mean, differ) = differences(&off, &cpu_render_of(&gaussian, &view));
        let change = mean_abs(&off, &first);
        eprintln!(
            "structure off, browser vs CPU of the Gaussian model: mean |diff| {mean:.6}/255, max {max}/255, {differ} differ; the toggle changes the view by {change:.2}/255"
        );
        assert!(max <= 1, "Gaussian view differs from the CPU by {max}/255");
        assert!(
            change > 2.0,
            "the toggle changed the view by {change}/255 only"
        );
        let page = js(&c, "return window.pistex.model();").await;
        let page = Texture::from_json(page.as_str().expect("model text")).expect("model");
        assert!(!page.has_structure(), "the page's model keeps its layer");
        // The edits apply to the Gaussian model.
        let enabled = js(
            &c,
            "return ['contrast', 'band-0'].map((id) => document.getElementById(id).disabled);",
        )
        .await;
        assert_eq!(enabled, serde_json::json!([false, false]));
        slide(&c, "contrast", "0.5").await;
        drawn = settle(&c, drawn).await;
        let (edited, view) = canvas(&c).await;
        let (max, mean, _) = differences(&edited, &cpu_render(&c, &view).await);
        eprintln!(
            "Gaussian model at contrast 0.5: browser vs CPU mean |diff| {mean:.6}/255, max {max}/255"
        );
        assert!(
            max <= 1,
            "edited Gaussian view differs from the CPU by {max}/255"
        );

        // 3. On again: the edits are undone and the structured view is back.
        js(&c, "window.pistex.setStructure(true);").await;
        drawn = settle(&c, drawn).await;
        let (again, view) = canvas(&c).await;
        let (max, _, _) = differences(&again, &cpu_render_of(&structured, &view));
        assert!(max <= 1, "structured again: {max}/255 from the CPU");
        let contrast = js(&c, "return document.getElementById('contrast').value;").await;
        assert_eq!(contrast, "1", "the edits are reset");
        let _ = drawn;

        assert_no_error(&c).await;
        let png = c.screenshot().await.expect("screenshot");
        image::load_from_memory(&png).expect("screenshot is a PNG");
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
        std::fs::write(dir.join("editor-structure.png"), &png).expect("save screenshot");
        if let Some(path) = std::env::var_os("PISTEX_STRUCTURE_SCREENSHOT") {
            std::fs::write(path, &png).expect("save screenshot");
        }
        c.close().await.expect("close");
    });
}
