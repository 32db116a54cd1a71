#![no_main]
//! PLY (ASCII and binary).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = pathtracer_scene::ply::parse(data, std::path::Path::new("fuzz.ply"));
});
