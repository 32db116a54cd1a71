#![no_main]
//! OBJ (through tobj), reading no MTL or texture file.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let no_files = |_: &std::path::Path| Err(std::io::Error::from(std::io::ErrorKind::NotFound));
    let _ = pathtracer_scene::obj::parse_with(data, std::path::Path::new("fuzz.obj"), &no_files);
});
