//! The integration tests, linked into one test binary: each file under `tests/` is a module
//! here instead of a test target of its own (`autotests = false` in Cargo.toml). Every test
//! binary links the library, libtorch and MuJoCo: after the library was built, the 21 binaries
//! took ~98 s of a 2-core machine and this one takes 44 s (`cargo build --release --tests
//! --timings`, 2026-12-21). nextest still runs every test in a process of its own. Test names
//! read `MODULE::TEST` (`push::…`, `sweep::…`); `-E 'test(/^push::/)'` selects one file's tests.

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
