//! `pistex serve [--port 8080] [--host 127.0.0.1] [--open]`: the browser editor.
//!
//! One page embedded in the binary (`index.html`, `app.js`) and a JSON/binary API (docs/EDITOR.md).
//! The server keeps no state and writes no files: every request carries its model, and every
//! answer is built in memory.

mod api;

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::http::header;
use axum::response::IntoResponse;
use axum::routing::{get, post};
use tokio::sync::Semaphore;

/// Validated arguments of `serve`.
pub(crate) struct Config {
    /// Address to listen on (127.0.0.1 unless `--host` says otherwise).
    pub(crate) addr: SocketAddr,
    /// Open the page in the default browser.
    pub(crate) open: bool,
    /// Largest accepted request body, in bytes (photo uploads, model JSON).
    pub(crate) max_upload: usize,
    /// Largest render `POST /api/render` makes, in pixels.
    pub(crate) max_render_pixels: u64,
    /// Longest a client may take to send a request's headers, and then its body.
    pub(crate) request_timeout: Duration,
}

/// What every handler shares.
pub(crate) struct Shared {
    /// Largest accepted request body, in bytes.
    max_upload: usize,
    /// Largest render, in pixels.
    max_render_pixels: u64,
    /// Longest a client may take to send a request's headers, and then its body.
    request_timeout: Duration,
    /// One permit per core for CPU work (analysis, renders, exports): a burst of requests queues
    /// instead of multiplying memory.
    work: Semaphore,
}

const INDEX_HTML: &str = include_str!("index.html");
const APP_JS: &str = include_str!("app.js");

/// The application: page and API routes.
pub(crate) fn router(shared: Arc<Shared>) -> Router {
    Router::new()
        .route(
            "/",
            get(|| async {
                (
                    [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
                    INDEX_HTML,
                )
            }),
        )
        .route(
            "/app.js",
            get(|| async {
                (
                    [(header::CONTENT_TYPE, "text/javascript; charset=utf-8")],
                    APP_JS,
                )
            }),
        )
        .route("/api/analyze", post(api::analyze))
        .route("/api/view", post(api::view))
        .route("/api/render", post(api::render))
        .route("/api/shader", post(api::shader))
        .route("/api/compare", post(api::compare))
        .route("/api/tile", get(api::tile))
        .route("/api/tile2d", post(api::tile2d))
        .route("/api/detail", post(api::detail))
        .route("/api/material", post(api::material))
        .route("/api/material-tiles", post(api::material_tiles))
        .fallback(|| async { api::ApiError::not_found().into_response() })
        .layer(DefaultBodyLimit::max(shared.max_upload))
        .with_state(shared)
}

/// Most connections served at once; further ones wait in the listen queue.
const MAX_CONNECTIONS: usize = 512;

/// Accepts connections until Ctrl-C: HTTP/1.1, headers within `timeout` (slow-loris clients are cut
/// off), at most [`MAX_CONNECTIONS`] at a time.
async fn serve(listener: tokio::net::TcpListener, app: Router, timeout: Duration) -> Result<()> {
    let slots = Arc::new(Semaphore::new(MAX_CONNECTIONS));
    let stop = tokio::signal::ctrl_c();
    tokio::pin!(stop);
    loop {
        let permit = tokio::select! {
            _ = &mut stop => return Ok(()),
            p = Arc::clone(&slots).acquire_owned() => p.context("connection limit closed")?,
        };
        let (stream, _) = tokio::select! {
            _ = &mut stop => return Ok(()),
            a = listener.accept() => match a {
                Ok(a) => a,
                // Out of file descriptors or a connection reset before accept: keep serving.
                Err(_) => {
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
        };
        let service = hyper_util::service::TowerToHyperService::new(app.clone());
        tokio::spawn(async move {
            let _permit = permit;
            let mut http = hyper::server::conn::http1::Builder::new();
            http.timer(hyper_util::rt::TokioTimer::new())
                .header_read_timeout(timeout);
            // A client that goes away mid-request is not an error of the server.
            let _ = http
                .serve_connection(hyper_util::rt::TokioIo::new(stream), service)
                .await;
        });
    }
}

pub(crate) fn run(c: &Config) -> Result<()> {
    let shared = Arc::new(Shared {
        max_upload: c.max_upload,
        max_render_pixels: c.max_render_pixels,
        request_timeout: c.request_timeout,
        work: Semaphore::new(rayon::current_num_threads().max(1)),
    });
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the server's runtime")?;
    runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(c.addr)
            .await
            .with_context(|| format!("cannot listen on {}", c.addr))?;
        let addr = listener.local_addr()?;
        let url = format!("http://{addr}/");
        println!("pistex: editor at {url} (Ctrl-C stops it)");
        if c.open
            && let Err(e) = opener::open(&url)
        {
            eprintln!("pistex: cannot open a browser ({e}); open {url} yourself");
        }
        let timeout = shared.request_timeout;
        serve(listener, router(shared), timeout).await
    })
}
