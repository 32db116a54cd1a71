//! Inputs the fuzzers (fuzz/run.sh) found crashing a parser: each must now give a LoadError
//! (or a scene), never a panic. Add new ones to tests/data/fuzz/ and to the table.
use std::path::Path;

/// (file under tests/data/fuzz, what the error must say)
const CASES: &[(&str, &str)] = &[
    // gltf-json's validation indexed `accessors` with a primitive's POSITION index unchecked.
    ("gltf-missing-position-accessor.gltf", "POSITION: accessor 0 does not exist"),
    // The gltf crate computed the GLB header's `length − 12` unchecked.
    ("glb-header-length-under-12.glb", "shorter than the header"),
];

#[test]
fn fuzz_crashes_are_load_errors() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz");
    for (file, want) in CASES {
        let e = pathtracer_scene::load(&dir.join(file)).unwrap_err().to_string();
        assert!(e.contains(file) && e.contains(want), "{file}: {e}");
    }
}
