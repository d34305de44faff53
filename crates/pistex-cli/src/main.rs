//! `pistex`: the command-line tool.

mod args;
mod cmd;
mod input;
mod output;
mod progress;

use std::process::ExitCode;

fn main() -> ExitCode {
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
