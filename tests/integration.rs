//! The integration tests, linked into one test binary: each file under `tests/` is a module
//! here instead of a test target of its own (`autotests = false` in Cargo.toml). Twenty-one
//! binaries each linking the library, libtorch and MuJoCo cost CI about as much as compiling the
//! tests; one binary links once. Test names read `MODULE::TEST` (`push::…`, `sweep::…`).

mod common;

mod cli;
mod compare;
mod episode;
mod eval;
mod fuzz;
mod generator;
mod greenhouse;
mod integrity;
mod local_physics;
mod model;
mod mujoco;
mod observe;
mod observed;
mod paired;
mod push;
mod push_fixture;
mod push_labels;
mod push_observed;
mod soft;
mod sweep;
mod validation;
