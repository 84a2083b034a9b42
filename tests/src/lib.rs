//! End-to-end tests that cross crates, and the fuzz drivers shared by the time-bounded smoke test
//! (`tests/fuzz_smoke.rs`, part of `cargo test --workspace`) and the cargo-fuzz targets in
//! `fuzz/`.

pub mod fuzz;
