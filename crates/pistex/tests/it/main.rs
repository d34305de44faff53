//! The library's integration tests, in one binary: one link instead of one per file, which is most
//! of what building the tests costs.

mod common;

mod antialias;
mod direction;
mod edit;
mod fidelity;
mod hostile;
mod isotropy;
mod material;
#[cfg(feature = "shader")]
mod material_shader;
mod material_structure;
mod model;
mod robustness;
mod roundtrip;
#[cfg(feature = "shader")]
mod shader;
mod solid;
mod statistics;
mod structure;
mod tidy;
