#![no_main]
//! glTF JSON and GLB (embedded `data:` buffers and images only; no external file is read).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let no_files = |_: &std::path::Path| Err(std::io::Error::from(std::io::ErrorKind::NotFound));
    let _ = pathtracer_scene::gltf::parse_with(data, std::path::Path::new("fuzz.gltf"), &no_files);
});
