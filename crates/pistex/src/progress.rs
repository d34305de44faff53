//! Progress reporting for long operations.

/// The stage a [`Progress`] report refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Stage {
    /// Analysis of an example: channels done out of channels.
    Analyze,
    /// Rendering: rows done out of rows.
    Render,
}

/// Receives progress reports: `done` units of `total` in `stage`.
///
/// Implemented for every `FnMut(Stage, u64, u64)`; `()` ignores reports.
pub trait Progress {
    /// One report; `done` never decreases within a stage.
    fn report(&mut self, stage: Stage, done: u64, total: u64);
}

impl<F: FnMut(Stage, u64, u64)> Progress for F {
    fn report(&mut self, stage: Stage, done: u64, total: u64) {
        self(stage, done, total);
    }
}

impl Progress for () {
    fn report(&mut self, _stage: Stage, _done: u64, _total: u64) {}
}
