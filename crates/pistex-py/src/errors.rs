//! pistex errors as Python exceptions: `pistex.InputError` (a `ValueError`) for bad input and
//! parameters, `pistex.FileError` (an `OSError`) for files that cannot be read or written. Both
//! derive from `pistex.Error` and are defined in `python/pistex/_errors.py`.

use pyo3::prelude::*;

/// Which exception an error becomes.
#[derive(Clone, Copy)]
pub(crate) enum Kind {
    /// `pistex.InputError`.
    Input,
    /// `pistex.FileError`, with the OS error number where there is one.
    File(Option<i32>),
}

/// The error and its sources, joined by `": "` (how the command-line tool prints a chain).
fn chain(err: &dyn std::error::Error) -> String {
    let mut text = err.to_string();
    let mut source = err.source();
    while let Some(s) = source {
        let next = s.to_string();
        if !text.ends_with(&next) {
            text.push_str(": ");
            text.push_str(&next);
        }
        source = s.source();
    }
    text
}

/// The exception class of a library error: file access is an `OSError`, everything else (an image
/// that does not decode, truncated ones included: the decoder reads bytes already in memory, a
/// model that does not parse, a parameter out of range) bad input.
fn kind_of(err: &pistex::Error) -> Kind {
    match err {
        pistex::Error::Io(e) => Kind::File(e.raw_os_error()),
        _ => Kind::Input,
    }
}

/// An exception of `kind` with `message`; `filename` is set on a `FileError`.
pub(crate) fn raise(kind: Kind, message: String, filename: Option<&str>) -> PyErr {
    Python::attach(|py| {
        let make = || -> PyResult<PyErr> {
            let errors = py.import("pistex._errors")?;
            let (class, errno) = match kind {
                Kind::Input => (errors.getattr("InputError")?, None),
                Kind::File(errno) => (errors.getattr("FileError")?, errno),
            };
            let exc = match kind {
                Kind::Input => class.call1((message.clone(),))?,
                Kind::File(_) => class.call1((message.clone(), errno, filename))?,
            };
            Ok(PyErr::from_value(exc))
        };
        make().unwrap_or_else(|e| e)
    })
}

/// A `pistex.InputError` with `message`.
pub(crate) fn input(message: impl Into<String>) -> PyErr {
    raise(Kind::Input, message.into(), None)
}

/// The message of a library error as a Python user reads it: the library's own, except where it
/// names Rust types.
fn message(err: &pistex::Error) -> String {
    match err {
        pistex::Error::MaterialModel { maps, what } => format!(
            "the model is a material of {maps} maps, and {} does not take materials yet",
            what.trim_start_matches("pistex::")
        ),
        _ => chain(err),
    }
}

/// The exception of a library error, its message prefixed by `context` (`"failed to read photo
/// gravel.png"`), as the command-line tool reports it; `filename` names the file involved.
pub(crate) fn library(err: &pistex::Error, context: &str, filename: Option<&str>) -> PyErr {
    raise(
        kind_of(err),
        format!("{context}: {}", message(err)),
        filename,
    )
}
