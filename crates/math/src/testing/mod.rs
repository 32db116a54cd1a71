//! Test support shared by the crates' tests (the `testing` feature; not part of the renderer).
//!
//! Crates use it through a dev-dependency:
//! `pathtracer-math = { workspace = true, features = ["testing"] }`.
pub mod chi2;
