//! The command-line tool's integration tests, in one binary (one link instead of three).

mod common;

mod cli;
mod editor;
mod format_check;
mod maps;
mod material_structure;
mod materials;
mod reliability;
