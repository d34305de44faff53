//! `pistex`: the command-line tool.

mod args;
mod cmd;
mod input;
mod output;
mod progress;

use std::process::ExitCode;

fn main() -> ExitCode {
    let _runtime_dir = private_runtime_dir();
    let cli = args::Cli::from_env();
    let quiet = cli.quiet();
    let result = cli.into_command().and_then(|c| c.run(quiet));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            if is_broken_pipe(&err) {
                return ExitCode::SUCCESS;
            }
            eprintln!("pistex: {}", one_line(&err));
            if let Some(help) = help_for(&err) {
                eprintln!("help: {help}");
            }
            ExitCode::FAILURE
        }
    }
}

/// For a `--gpu` run without an `XDG_RUNTIME_DIR`: a private empty one, removed at exit, so that
/// the GPU driver's display libraries (Wayland's) find none there quietly instead of printing
/// `error: XDG_RUNTIME_DIR is invalid or not set` lines that read as pistex's own.
fn private_runtime_dir() -> Option<tempfile::TempDir> {
    let set =
        std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|v| std::path::Path::new(&v).is_absolute());
    if set || !std::env::args_os().any(|a| a == "--gpu") {
        return None;
    }
    let dir = tempfile::Builder::new()
        .prefix("pistex-runtime-")
        .tempdir()
        .ok()?;
    #[allow(
        unsafe_code,
        reason = "set_var is unsafe while other threads may read the environment"
    )]
    // SAFETY: the first thing main does, before any thread is started.
    unsafe {
        std::env::set_var("XDG_RUNTIME_DIR", dir.path());
    }
    output::remove_on_signal(dir.path().to_path_buf());
    Some(dir)
}

/// The error and its causes on one line, skipping a cause whose text its parent already shows
/// (some decoders repeat their source in their own message).
pub(crate) fn one_line(err: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        let text = text.trim().trim_end_matches('.');
        if text.is_empty() || line.contains(text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(text);
    }
    line.replace('\n', " ")
}

fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// A hint for the failures a user can foresee.
fn help_for(err: &anyhow::Error) -> Option<String> {
    err.chain().find_map(|e| match e.downcast_ref::<pistex::Error>()? {
        pistex::Error::ExampleTooSmall { min, .. } => Some(format!(
            "use a photo or crop of at least {min}x{min} px; 256x256 or more gives better statistics"
        )),
        pistex::Error::TooManyBands { max, .. } => Some(format!("use --bands {max} or fewer")),
        pistex::Error::UnsupportedFormat { .. } => {
            Some("re-run `pistex analyze` on the photo with this version".to_owned())
        }
        _ => None,
    })
}
