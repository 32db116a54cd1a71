//! Regressions for files other tools write and for inputs a new user tries (issue 14): each
//! file under `tests/data/hardening/` reproduces one feature of a foreign file, written for
//! these tests.
use pathtracer_scene::{LoadError, MaterialKind};
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/hardening").join(name)
}

fn tmpdir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pt-hardening-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn warned(warnings: &[String], parts: &[&str]) -> bool {
    warnings.iter().any(|w| parts.iter().all(|p| w.contains(p)))
}

#[test]
fn a_ply_header_line_of_free_text_is_skipped_with_a_warning() {
    let s = pathtracer_scene::load(&data("created_by.ply")).unwrap();
    assert_eq!(s.triangle_count(), 1);
    assert!(warned(&s.warnings, &["created_by.ply:3:", "unknown header line", "'Created'"]), "{:?}", s.warnings);
}

#[test]
fn an_obj_with_a_latin1_comment_loads_with_a_warning_and_ks_0_is_a_grey() {
    let s = pathtracer_scene::load(&data("latin1_comment.obj")).unwrap();
    assert_eq!(s.triangle_count(), 1);
    assert!(warned(&s.warnings, &["latin1_comment.obj:1:", "not UTF-8"]), "{:?}", s.warnings);
    let m = s.materials.iter().find(|m| m.name == "shiny").expect("the MTL's material");
    // Ks 0 (no specular) leaves the Kd diffuse.
    assert!(matches!(m.kind, MaterialKind::Diffuse { reflectance } if (reflectance.x - 0.5).abs() < 1e-6), "{m:?}");
}

#[test]
fn an_mtl_colour_with_two_numbers_is_still_refused() {
    let dir = tmpdir("mtl2");
    std::fs::write(dir.join("a.mtl"), "newmtl a\nKd 0.5 0.5\n").unwrap();
    std::fs::write(dir.join("a.obj"), "mtllib a.mtl\nusemtl a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let e = pathtracer_scene::load(&dir.join("a.obj")).unwrap_err().to_string();
    assert!(e.contains("a.mtl:2:1: <Kd>") && e.contains("three numbers"), "{e}");
}

#[test]
fn a_non_finite_obj_vertex_is_refused_at_its_line_and_column() {
    let e = pathtracer_scene::load(&data("nan_vertex.obj")).unwrap_err();
    match &e {
        LoadError::Invalid { loc, element, .. } => {
            assert_eq!((loc.line, loc.col, element.as_str()), (2, 5, "v"), "{e}");
        }
        other => panic!("expected Invalid, got {other:?}"),
    }
    assert!(e.to_string().contains("'nan' is not a finite number"), "{e}");
}

#[test]
fn a_gltf_scene_without_nodes_is_an_empty_scene() {
    let s = pathtracer_scene::load(&data("scene_without_nodes.gltf")).unwrap();
    assert_eq!(s.triangle_count(), 0);
    assert!(warned(&s.warnings, &["the scene is empty"]), "{:?}", s.warnings);
}

#[test]
fn gltf_1_is_refused_by_name() {
    let e = pathtracer_scene::load(&data("gltf1.gltf")).unwrap_err().to_string();
    assert!(e.contains("gltf1.gltf: glTF 1.0 is not supported") && e.contains("\"1.0\""), "{e}");
}

#[test]
fn empty_and_all_degenerate_files_warn_that_the_scene_is_empty() {
    for f in ["empty.obj", "degenerate.obj"] {
        let s = pathtracer_scene::load(&data(f)).unwrap();
        assert!(warned(&s.warnings, &[f, "the scene is empty"]), "{f}: {:?}", s.warnings);
    }
    let s = pathtracer_scene::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/quad.obj")).unwrap();
    assert!(!warned(&s.warnings, &["the scene is empty"]), "{:?}", s.warnings);
}

#[test]
fn a_native_scene_including_a_toml_file_names_the_problem() {
    let e = pathtracer_scene::load(&data("self_include.toml")).unwrap_err().to_string();
    assert!(e.contains("native scenes do not include one another"), "{e}");
    assert!(!e.contains("unsupported scene format"), "{e}");
}

#[test]
fn a_directory_is_not_a_scene_or_an_environment_map() {
    let dir = tmpdir("dir");
    let e = pathtracer_scene::load(&dir).unwrap_err().to_string();
    assert!(e.contains("is a directory, not a scene file"), "{e}");
    let e = pathtracer_scene::envmap::load(&dir).unwrap_err().to_string();
    assert!(e.contains("is a directory, not an environment map"), "{e}");
}

#[test]
fn an_environment_map_of_another_format_is_named_as_such() {
    let dir = tmpdir("png");
    let png = dir.join("sky.png");
    std::fs::write(&png, b"\x89PNG\r\n\x1a\n").unwrap();
    let e = pathtracer_scene::envmap::load(&png).unwrap_err().to_string();
    assert!(e.contains("unsupported environment map format ('.png')") && !e.contains("scene format"), "{e}");
}

#[test]
fn a_png_renamed_hdr_is_refused_for_its_signature() {
    // A real (1×1) PNG: the image decoder would guess its format from the content.
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image_dispatch(&[255, 0, 0], 1, 1)
        .unwrap_or_else(|e| panic!("{e}"));
    let dir = tmpdir("renamed");
    let hdr = dir.join("sky.hdr");
    std::fs::write(&hdr, &bytes).unwrap();
    let e = pathtracer_scene::envmap::load(&hdr).unwrap_err().to_string();
    assert!(e.contains("not a Radiance HDR file") && e.contains("PNG"), "{e}");
}

/// `ImageEncoder::write_image` with the colour type spelled once.
trait WriteRgb8 {
    fn write_image_dispatch(self, buf: &[u8], w: u32, h: u32) -> image::ImageResult<()>;
}

impl<W: std::io::Write> WriteRgb8 for image::codecs::png::PngEncoder<W> {
    fn write_image_dispatch(self, buf: &[u8], w: u32, h: u32) -> image::ImageResult<()> {
        image::ImageEncoder::write_image(self, buf, w, h, image::ExtendedColorType::Rgb8)
    }
}
