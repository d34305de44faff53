//! Progress bars on stderr (indicatif), fed by the library's `Progress` reports.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A progress bar, hidden when stderr is not a terminal or `--quiet` is given.
pub(crate) struct Bar(ProgressBar);

impl Bar {
    /// A bar of `total` units labelled `what`.
    pub(crate) fn new(quiet: bool, what: &str, total: u64) -> Self {
        let bar = ProgressBar::new(total);
        if quiet || !std::io::stderr().is_terminal() {
            bar.set_draw_target(ProgressDrawTarget::hidden());
        } else {
            bar.set_draw_target(ProgressDrawTarget::stderr());
            bar.set_style(
                ProgressStyle::with_template(
                    "{msg:>9} [{bar:40}] {percent:>3}% {elapsed_precise} ETA {eta}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            bar.set_message(what.to_owned());
        }
        Self(bar)
    }

    /// Sets the units done.
    pub(crate) fn set(&self, done: u64) {
        self.0.set_position(done);
    }

    /// Removes the bar.
    pub(crate) fn finish(&self) {
        self.0.finish_and_clear();
    }
}
