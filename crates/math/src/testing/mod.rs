//! Test support shared by the crates' tests and benchmarks (the `testing` feature; not part of
//! the renderer): the χ² harness and the folder of shared test scenes.
//!
//! Crates use it through a dev-dependency:
//! `pathtracer-math = { workspace = true, features = ["testing"] }`.
pub mod chi2;

/// The folder of shared test scenes: `$PATHTRACER_SCENES` if set, else `../shared/scenes` beside
/// the workspace root. `None` when it does not exist (tests that need it then skip, saying so).
#[must_use]
pub fn shared_scenes_dir() -> Option<std::path::PathBuf> {
    let dir = match std::env::var_os("PATHTRACER_SCENES") {
        Some(d) => std::path::PathBuf::from(d),
        None => std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/scenes"),
    };
    dir.is_dir().then_some(dir)
}
