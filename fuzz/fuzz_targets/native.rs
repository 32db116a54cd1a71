#![no_main]
//! The native TOML scene format (no other file is read).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = pathtracer_scene::native::parse_standalone(data, std::path::Path::new("fuzz.toml"));
});
