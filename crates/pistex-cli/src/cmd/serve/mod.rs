//! `pistex serve [--port 8080] [--host 127.0.0.1] [--open]`: the browser editor.
//!
//! One page embedded in the binary (`index.html`, `app.js`) and a JSON/binary API (docs/EDITOR.md).
//! The server keeps no state and writes no files: every request carries its model, and every
//! answer is built in memory.

mod api;

use std::net::SocketAddr;
use std::sync::Arc;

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
}

/// What every handler shares.
pub(crate) struct Shared {
    /// Largest accepted request body, in bytes.
    max_upload: usize,
    /// Largest render, in pixels.
    max_render_pixels: u64,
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
        .fallback(|| async { api::ApiError::not_found().into_response() })
        .layer(DefaultBodyLimit::max(shared.max_upload))
        .with_state(shared)
}

pub(crate) fn run(c: &Config) -> Result<()> {
    let shared = Arc::new(Shared {
        max_upload: c.max_upload,
        max_render_pixels: c.max_render_pixels,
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
        axum::serve(listener, router(shared))
            .with_graceful_shutdown(async {
                let _ = tokio::signal::ctrl_c().await;
            })
            .await
            .context("server failed")
    })
}
