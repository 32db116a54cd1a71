#![no_main]
//! COLLADA: any text must give a scene or a LoadError, never a panic or a huge allocation.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = pathtracer_scene::collada::parse_str(text, std::path::Path::new("fuzz.dae"));
    }
});
