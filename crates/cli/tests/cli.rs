//! The `pathtracer` binary on bad input: exit code 2, one `error:` line on stderr that names
//! the file and what is wrong, never a panic; bad options are refused before rendering; a tiny
//! valid scene renders to PNG and EXR.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A minimal CS184-style scene (Z up, a camera, a CGL area light, one material, one triangle).
const BASE: &str = r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset>
    <up_axis>Z_UP</up_axis>
  </asset>
  <library_cameras>
    <camera id="cam">
      <optics><technique_common><perspective><xfov>40</xfov><aspect_ratio>1.333333</aspect_ratio></perspective></technique_common></optics>
    </camera>
  </library_cameras>
  <library_lights>
    <light id="lamp">
      <extra><technique profile="CGL"><area><color>5 5 5</color></area></technique></extra>
    </light>
  </library_lights>
  <library_effects>
    <effect id="white-effect">
      <profile_COMMON><technique sid="common"><lambert><diffuse><color>0.8 0.8 0.8 1</color></diffuse></lambert></technique></profile_COMMON>
    </effect>
  </library_effects>
  <library_materials>
    <material id="white-material" name="white"><instance_effect url="#white-effect"/></material>
  </library_materials>
  <library_geometries>
    <geometry id="tri-mesh" name="tri">
      <mesh>
        <source id="tri-positions">
          <float_array id="tri-positions-array" count="9">-1 0 -1 1 0 -1 0 0 1</float_array>
          <technique_common><accessor source="#tri-positions-array" count="3" stride="3"/></technique_common>
        </source>
        <source id="tri-normals">
          <float_array id="tri-normals-array" count="3">0 -1 0</float_array>
          <technique_common><accessor source="#tri-normals-array" count="1" stride="3"/></technique_common>
        </source>
        <vertices id="tri-vertices">
          <input semantic="POSITION" source="#tri-positions"/>
        </vertices>
        <polylist material="white-material" count="1">
          <input semantic="VERTEX" source="#tri-vertices" offset="0"/>
          <input semantic="NORMAL" source="#tri-normals" offset="1"/>
          <vcount>3</vcount>
          <p>0 0 1 0 2 0</p>
        </polylist>
      </mesh>
    </geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="Scene">
      <node id="Camera">
        <matrix>1 0 0 0 0 0 -1 -5 0 1 0 0 0 0 0 1</matrix>
        <instance_camera url="#cam"/>
      </node>
      <node id="Lamp">
        <matrix>1 0 0 0 0 1 0 -3 0 0 1 2 0 0 0 1</matrix>
        <instance_light url="#lamp"/>
      </node>
      <node id="Tri">
        <matrix>1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1</matrix>
        <instance_geometry url="#tri-mesh">
          <bind_material><technique_common>
            <instance_material symbol="white-material" target="#white-material"/>
          </technique_common></bind_material>
        </instance_geometry>
      </node>
    </visual_scene>
  </library_visual_scenes>
  <scene>
    <instance_visual_scene url="#Scene"/>
  </scene>
</COLLADA>
"##;

/// [`BASE`] with `old` (which must occur once) replaced by `new`.
fn base_with(old: &str, new: &str) -> String {
    assert_eq!(BASE.matches(old).count(), 1, "{old:?} must occur exactly once");
    BASE.replacen(old, new, 1)
}

/// The 1-based `line:col` of the one occurrence of `needle`.
fn line_col(text: &str, needle: &str) -> String {
    assert_eq!(text.matches(needle).count(), 1, "{needle:?} must occur exactly once");
    let before = &text[..text.find(needle).unwrap()];
    format!("{}:{}", before.matches('\n').count() + 1, before.rsplit('\n').next().unwrap().chars().count() + 1)
}

/// A fresh empty folder for one test.
fn tmp_dir(test: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("pt-cli-{}", std::process::id())).join(format!("{test}-{n}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `pathtracer` in `dir`.
fn pathtracer(dir: &Path, args: &[&str]) -> Output {
    let out =
        Command::new(env!("CARGO_BIN_EXE_pathtracer")).args(args).current_dir(dir).output().expect("the binary runs");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(!stdout.contains("panicked") && !stderr.contains("panicked"), "a panic:\n{stdout}\n{stderr}");
    out
}

/// Expects exit code 2 and a stderr that starts with `error:` and contains every one of `parts`.
/// Returns stderr.
fn assert_fails(out: &Output, parts: &[&str]) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "exit code; stderr:\n{stderr}");
    assert!(stderr.starts_with("error:"), "stderr should start with 'error:':\n{stderr}");
    for p in parts {
        assert!(stderr.contains(p), "stderr should contain {p:?}:\n{stderr}");
    }
    assert!(!stderr.contains("wrote"), "nothing is written:\n{stderr}");
    stderr
}

/// Writes `text` to `<dir>/scene.dae` and runs `pathtracer scene.dae -r 16 12 -f out.png`.
fn run_scene(test: &str, text: impl AsRef<[u8]>) -> (PathBuf, Output) {
    let dir = tmp_dir(test);
    let scene = dir.join("scene.dae");
    std::fs::write(&scene, text).unwrap();
    let out =
        pathtracer(&dir, &[scene.to_str().unwrap(), "-r", "16", "12", "-f", dir.join("out.png").to_str().unwrap()]);
    (scene, out)
}

// ---------------------------------------------------------------------------------------------
// Bad scene files.

#[test]
fn a_missing_scene_file_is_an_error_naming_it() {
    let dir = tmp_dir("missing");
    let scene = dir.join("nowhere.dae");
    let out = pathtracer(&dir, &[scene.to_str().unwrap(), "-f", "out.png"]);
    let stderr = assert_fails(&out, &[&format!("error: {}: cannot read the file: ", scene.display())]);
    // The OS error is given once, not once by the message and again as its cause.
    assert_eq!(stderr.matches("(os error 2)").count(), 1, "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
}

#[test]
fn a_file_that_is_not_xml_is_an_error() {
    let (scene, out) = run_scene("not-xml", "ply\nformat ascii 1.0\nend_header\n");
    assert_fails(&out, &[&format!("error: {}: not an XML document: it starts with \"ply", scene.display())]);
}

#[test]
fn an_xml_syntax_error_gives_its_line_and_column() {
    let text = base_with("<up_axis>Z_UP</up_axis>", "<up_axis>Z_UP");
    let at = line_col(&text, "</asset>");
    let (scene, out) = run_scene("xml", &text);
    assert_fails(
        &out,
        &[&format!("error: {}:{at}: XML syntax error: expected 'up_axis' tag, not 'asset'", scene.display())],
    );
}

#[test]
fn an_unresolved_reference_is_named() {
    let text = base_with(r##"url="#tri-mesh""##, r##"url="#no-such-mesh""##);
    let at = line_col(&text, "<instance_geometry");
    let (scene, out) = run_scene("unresolved", &text);
    assert_fails(
        &out,
        &[&format!("error: {}:{at}: <instance_geometry>: reference '#no-such-mesh' does not resolve", scene.display())],
    );
}

#[test]
fn an_out_of_range_index_is_refused() {
    let text = base_with("<p>0 0 1 0 2 0</p>", "<p>0 0 1 0 7 0</p>");
    let at = line_col(&text, "<p>");
    let (scene, out) = run_scene("index", &text);
    assert_fails(
        &out,
        &[&format!(
            "error: {}:{at}: <p>: VERTEX index 7 (vertex 3) is out of range: the source has 3 elements",
            scene.display()
        )],
    );
}

#[test]
fn an_absurd_count_is_refused_quickly() {
    let text =
        base_with(r#"id="tri-positions-array" count="9""#, r#"id="tri-positions-array" count="18446744073709551615""#);
    let at = line_col(&text, "<float_array id=\"tri-positions");
    let t0 = std::time::Instant::now();
    let (scene, out) = run_scene("absurd", &text);
    assert_fails(
        &out,
        &[&format!(
            "error: {}:{at}: <float_array>: count is 18446744073709551615 but the array holds only 9 numbers",
            scene.display()
        )],
    );
    assert!(t0.elapsed().as_secs() < 5, "took {:?}", t0.elapsed());

    let text = base_with(
        r##"<accessor source="#tri-positions-array" count="3" stride="3"/>"##,
        r##"<accessor source="#tri-positions-array" count="6148914691236517206" stride="3"/>"##,
    );
    let (_, out) = run_scene("absurd-accessor", &text);
    assert_fails(&out, &["<accessor>: count 6148914691236517206 × stride 3"]);
}

#[test]
fn an_unsupported_element_is_warned_about_once() {
    let lines = r##"<lines count="1"><input semantic="VERTEX" source="#tri-vertices" offset="0"/><p>0 1</p></lines>"##;
    let text = base_with("</polylist>", &format!("</polylist>\n{lines}\n{lines}\n{lines}"));
    let at = line_col(
        &text,
        "<lines count=\"1\"><input semantic=\"VERTEX\" source=\"#tri-vertices\" offset=\"0\"/><p>0 1</p></lines>\n<lines",
    );
    let (scene, out) = run_scene("warning", &text);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let warnings: Vec<&str> = stderr.lines().filter(|l| l.starts_with("warning:")).collect();
    assert_eq!(warnings.len(), 1, "{stderr}");
    assert!(
        warnings[0].starts_with(&format!("warning: {}:{at}: <lines> primitives are not supported", scene.display())),
        "{stderr}"
    );
}

// ---------------------------------------------------------------------------------------------
// Options.

/// A valid scene in a fresh folder.
fn valid_scene(test: &str) -> (PathBuf, String) {
    let dir = tmp_dir(test);
    let scene = dir.join("scene.dae");
    std::fs::write(&scene, BASE).unwrap();
    (dir, scene.to_str().unwrap().to_string())
}

#[test]
fn an_unwritable_output_is_refused_before_rendering() {
    let (dir, scene) = valid_scene("unwritable");
    let out = pathtracer(&dir, &[&scene, "-r", "16", "12", "-f", "/nonexistent-dir/out.png"]);
    let stderr = assert_fails(
        &out,
        &["error: /nonexistent-dir/out.png: cannot write the output file: No such file or directory"],
    );
    assert_eq!(stderr.matches("(os error 2)").count(), 1, "{stderr}");
    assert!(!stderr.contains("triangles") && !stderr.contains("render"), "nothing was rendered:\n{stderr}");

    // A folder is not a file either.
    let out = pathtracer(&dir, &[&scene, "-r", "16", "12", "-f", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn an_unknown_output_format_is_refused() {
    let (dir, scene) = valid_scene("jpg");
    let out = pathtracer(&dir, &[&scene, "-r", "16", "12", "-f", "out.jpg"]);
    assert_fails(&out, &["error: out.jpg: unsupported output format '.jpg' (use .png or .exr)"]);
    assert!(!dir.join("out.jpg").exists());
}

#[test]
fn zero_samples_sizes_or_threads_are_refused() {
    let (dir, scene) = valid_scene("zero");
    let cases: &[(&[&str], &str)] = &[
        (&["-s", "0"], "error: -s 0: at least one sample per pixel is needed"),
        (&["-r", "0", "10"], "error: -r 0 10: the image must have between 1 and"),
        (&["-r", "10", "0"], "error: -r 10 0: the image must have between 1 and"),
        (&["-r", "100000", "100000"], "error: -r 100000 100000: the image must have between 1 and"),
        (&["-t", "0"], "error: -t 0: at least one thread is needed"),
    ];
    for (flags, msg) in cases {
        let mut args = vec![scene.as_str(), "-f", "out.png"];
        args.extend_from_slice(flags);
        let out = pathtracer(&dir, &args);
        assert_fails(&out, &[msg]);
    }
    // Malformed options are clap's errors, with the same exit code.
    for flags in [&["-s", "many"][..], &["--bogus"], &["-r", "16"]] {
        let mut args = vec![scene.as_str(), "-f", "out.png"];
        args.extend_from_slice(flags);
        assert_fails(&pathtracer(&dir, &args), &[]);
    }
}

#[test]
fn camera_files_round_trip_and_cells_can_be_cropped() {
    let (dir, scene) = valid_scene("camera");
    let a = pathtracer(
        &dir,
        &[&scene, "-r", "20", "16", "-s", "2", "-b", "0.05", "--camera-out", "cam.txt", "-f", "a.exr"],
    );
    assert_eq!(a.status.code(), Some(0), "{}", String::from_utf8_lossy(&a.stderr));
    let text = std::fs::read_to_string(dir.join("cam.txt")).unwrap();
    assert_eq!(text.lines().count(), 6, "{text}");
    // Rendering from the written camera file gives the same image.
    let b = pathtracer(&dir, &[&scene, "-r", "20", "16", "-s", "2", "-c", "cam.txt", "-f", "b.exr"]);
    assert_eq!(b.status.code(), Some(0), "{}", String::from_utf8_lossy(&b.stderr));
    assert_eq!(std::fs::read(dir.join("a.exr")).unwrap(), std::fs::read(dir.join("b.exr")).unwrap());
    // A cropped cell is DX × DY; an uncropped one keeps the full frame.
    let c = pathtracer(&dir, &[&scene, "-r", "20", "16", "-p", "3", "4", "7", "5", "--crop-output", "-f", "c.png"]);
    assert_eq!(c.status.code(), Some(0), "{}", String::from_utf8_lossy(&c.stderr));
    let img = image::open(dir.join("c.png")).unwrap();
    assert_eq!((img.width(), img.height()), (7, 5));
    let d = pathtracer(&dir, &[&scene, "-r", "20", "16", "-p", "3", "4", "7", "5", "-f", "d.png"]);
    assert_eq!(d.status.code(), Some(0));
    assert_eq!(image::open(dir.join("d.png")).unwrap().width(), 20);
    // Bad values are refused clearly.
    assert_fails(
        &pathtracer(&dir, &[&scene, "-p", "15", "0", "10", "10", "-r", "20", "16", "-f", "x.png"]),
        &["-p 15 0 10 10"],
    );
    assert_fails(&pathtracer(&dir, &[&scene, "--aperture", "blob", "-f", "x.png"]), &["unknown aperture"]);
    assert_fails(&pathtracer(&dir, &[&scene, "-b=-1", "-f", "x.png"]), &["lens radius"]);
    std::fs::write(dir.join("bad.txt"), "1 2\n").unwrap();
    assert_fails(&pathtracer(&dir, &[&scene, "-c", "bad.txt", "-f", "x.png"]), &["bad.txt", "6 lines"]);
    assert_fails(&pathtracer(&dir, &[&scene, "-e", "missing.exr", "-f", "x.png"]), &["missing.exr"]);
}

#[test]
fn a_tiny_scene_renders_to_png_and_exr() {
    let (dir, scene) = valid_scene("render");
    let png = dir.join("out.png");
    let out = pathtracer(&dir, &[&scene, "-r", "16", "12", "-s", "2", "-f", png.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("warning:") && !stderr.contains("error:"), "{stderr}");
    assert!(stderr.contains(&format!("wrote {}", png.display())), "{stderr}");
    let img = image::open(&png).expect("the PNG decodes").to_rgb8();
    assert_eq!(img.dimensions(), (16, 12));
    // The triangle faces the camera: the centre shows it, not the black background.
    assert_ne!(img.get_pixel(8, 6).0, [0, 0, 0], "the centre pixel shows the triangle");

    let exr = dir.join("out.exr");
    let out = pathtracer(&dir, &[&scene, "-r", "16", "12", "-s", "2", "-f", exr.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(&exr).expect("the EXR exists");
    assert_eq!(bytes[..4], [0x76, 0x2f, 0x31, 0x01], "OpenEXR magic number");
    let has = |attr: &[u8]| bytes.windows(attr.len()).any(|w| w == attr);
    assert!(has(b"channels\0") && has(b"dataWindow\0"), "an EXR header follows the magic number");
}

#[test]
fn hemisphere_flag_is_the_hemisphere_strategy() {
    let (dir, scene) = valid_scene("hemisphere");
    let a = pathtracer(&dir, &[&scene, "-r", "16", "12", "-s", "2", "-H", "-f", "h1.exr"]);
    let b = pathtracer(&dir, &[&scene, "-r", "16", "12", "-s", "2", "--direct", "hemisphere", "-f", "h2.exr"]);
    let c = pathtracer(&dir, &[&scene, "-r", "16", "12", "-s", "2", "--direct", "lights", "-f", "l.exr"]);
    for o in [&a, &b, &c] {
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let read = |n: &str| std::fs::read(dir.join(n)).unwrap();
    assert_eq!(read("h1.exr"), read("h2.exr"), "-H and --direct hemisphere give the same image");
    assert_ne!(read("h1.exr"), read("l.exr"), "light sampling is another estimator");
}

#[test]
fn every_sampler_renders_and_a_bad_name_is_refused() {
    let (dir, scene) = valid_scene("sampler");
    let mut images = Vec::new();
    for name in ["cmj", "sobol", "zsobol", "stratified", "independent"] {
        let f = format!("{name}.exr");
        let o = pathtracer(&dir, &[&scene, "-r", "16", "12", "-s", "4", "--sampler", name, "-f", &f]);
        assert_eq!(o.status.code(), Some(0), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        images.push(std::fs::read(dir.join(&f)).unwrap());
    }
    let default = pathtracer(&dir, &[&scene, "-r", "16", "12", "-s", "4", "-f", "default.exr"]);
    assert_eq!(default.status.code(), Some(0));
    assert_eq!(std::fs::read(dir.join("default.exr")).unwrap(), images[0], "cmj is the default");
    assert_ne!(images[0], images[1], "cmj and sobol differ");
    assert_ne!(images[1], images[4], "sobol and independent differ");
    // With adaptive sampling the default is sobol.
    let run_a = |extra: &[&str], f: &str| {
        let mut a = vec![scene.as_str(), "-r", "16", "12", "-s", "8", "-a", "4", "0.05"];
        a.extend_from_slice(extra);
        a.extend_from_slice(&["-f", f]);
        let o = pathtracer(&dir, &a);
        assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(dir.join(f)).unwrap()
    };
    assert_eq!(run_a(&[], "ad.exr"), run_a(&["--sampler", "sobol"], "ad_sobol.exr"), "sobol is the default with -a");
    let bad = pathtracer(&dir, &[&scene, "--sampler", "halton", "-f", "x.png"]);
    assert_fails(&bad, &["halton"]);
}

#[test]
fn adaptive_sampling_writes_the_rate_map_beside_the_image() {
    let (dir, scene) = valid_scene("adaptive");
    let out = pathtracer(&dir, &[&scene, "-r", "16", "12", "-s", "8", "-a", "4", "0.05", "-f", "img.png"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("samples:") && stderr.contains("img_rate.png"), "{stderr}");
    let rate = image::open(dir.join("img_rate.png")).unwrap().to_rgb8();
    assert_eq!((rate.width(), rate.height()), (16, 12));
    // Every pixel is on CS184's ramp: blue to green to red, no other mix.
    for p in rate.pixels() {
        let [r, g, b] = p.0;
        assert!(r == 0 || b == 0, "{:?}", p.0);
        assert!(u16::from(r) + u16::from(g) + u16::from(b) >= 254, "{:?}", p.0);
    }
    let bad = pathtracer(&dir, &[&scene, "-a", "0", "0.05", "-f", "x.png"]);
    assert_fails(&bad, &["-a 0 0.05"]);
}

#[test]
fn post_processing_aovs_and_denoising_from_the_command_line() {
    let (dir, scene) = valid_scene("post");
    let run = |args: &[&str]| {
        let mut all = vec![scene.as_str(), "-r", "24", "18", "-s", "4"];
        all.extend_from_slice(args);
        pathtracer(&dir, &all)
    };
    let ok = |o: &Output| assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    ok(&run(&["--aovs", "albedo,normal,depth", "-f", "aov.exr"]));
    let header = std::fs::read(dir.join("aov.exr")).unwrap();
    for name in ["albedo.R", "normal.G", "depth.B"] {
        assert!(header.windows(name.len()).any(|w| w == name.as_bytes()), "{name} channel missing");
    }
    ok(&run(&["--denoise", "-f", "d.png"]));
    ok(&run(&[
        "--exposure",
        "-1",
        "--bloom",
        "1,0.5,2",
        "--vignette",
        "0.5",
        "--radial-blur",
        "2",
        "--tonemap",
        "aces",
        "-f",
        "p.png",
    ]));
    // EXR stays linear unless --post-exr: exposure changes the PNG but not the EXR.
    ok(&run(&["-f", "plain.exr"]));
    ok(&run(&["--exposure", "1", "-f", "bright.exr"]));
    assert_eq!(std::fs::read(dir.join("plain.exr")).unwrap(), std::fs::read(dir.join("bright.exr")).unwrap());
    ok(&run(&["--exposure", "1", "--post-exr", "-f", "bright2.exr"]));
    assert_ne!(std::fs::read(dir.join("plain.exr")).unwrap(), std::fs::read(dir.join("bright2.exr")).unwrap());
    assert_fails(&run(&["--bloom", "1,2", "-f", "x.png"]), &["--bloom"]);
    assert_fails(&run(&["--tonemap", "filmic", "-f", "x.png"]), &["filmic"]);
    assert_fails(&run(&["--aovs", "albedo", "-f", "x.png"]), &["--aovs needs an .exr"]);
}

#[test]
fn ctrl_c_stops_the_render_and_still_writes_what_is_finished() {
    let (dir, scene) = valid_scene("sigint");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_pathtracer"))
        .current_dir(&dir)
        .args([&scene, "-r", "512", "32", "-s", "4000", "-t", "1", "-f", "partial.png"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let status = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("interrupted") && stderr.contains("partial.png"), "{stderr}");
    let img = image::open(dir.join("partial.png")).unwrap().to_rgb8();
    assert_eq!((img.width(), img.height()), (512, 32));
}

// ---------------------------------------------------------------------------------------------
// Long renders: interrupt, resume, merge, checkpoints.

/// The project's Cornell box (noisy: glass and a mirror sphere).
fn cornell() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.dae").to_str().unwrap().to_string()
}

fn film(path: &Path) -> pathtracer_film::FilmState {
    pathtracer_film::FilmState::read_exr(path).unwrap_or_else(|e| panic!("{e}"))
}

/// Largest per-pixel relative difference of two films' means.
fn max_rel_diff(a: &pathtracer_film::FilmState, b: &pathtracer_film::FilmState) -> f32 {
    let (ia, ib) = (a.image(), b.image());
    ia.pixels
        .iter()
        .zip(&ib.pixels)
        .map(|(p, q)| (*p - *q).abs().max_element() / q.abs().max_element().max(1e-6))
        .fold(0.0, f32::max)
}

#[test]
fn split_renders_merge_into_the_whole_and_bad_merges_are_refused() {
    let dir = tmp_dir("merge");
    let scene = cornell();
    let ok = |o: &Output| assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let r = ["-r", "64", "48", "-m", "3"];
    let run = |extra: &[&str]| {
        let mut a = vec![scene.as_str()];
        a.extend_from_slice(&r);
        a.extend_from_slice(extra);
        pathtracer(&dir, &a)
    };
    // The default sampler (cmj) lays its pattern out for the whole job's count: every part is
    // given it.
    ok(&run(&["-s", "8", "--sample-count", "16", "-f", "a.exr"]));
    ok(&run(&["-s", "8", "--sample-offset", "8", "--sample-count", "16", "-t", "1", "-f", "b.exr"]));
    ok(&run(&["-s", "16", "-f", "full.exr"]));
    // A part laid out for its own 8 samples is another job.
    ok(&run(&["-s", "8", "--sample-offset", "8", "-f", "b8.exr"]));
    assert_fails(
        &pathtracer(&dir, &["merge", "-o", "x.exr", "a.exr", "b8.exr"]),
        &["b8.exr", "sample_count (16 vs 8)"],
    );
    let merged = pathtracer(&dir, &["merge", "-o", "m.exr", "b.exr", "a.exr"]);
    ok(&merged);
    assert!(String::from_utf8_lossy(&merged.stderr).contains("samples 0..16 (16 per pixel)"));
    let (m, full) = (film(&dir.join("m.exr")), film(&dir.join("full.exr")));
    assert_eq!(m.meta.ranges, vec![(0, 16)]);
    let d = max_rel_diff(&m, &full);
    assert!(d <= 1e-5, "merged vs whole: max relative difference {d}");
    assert!(max_rel_diff(&film(&dir.join("a.exr")), &full) > 1e-3, "the parts differ from the whole");

    // Refusals: overlapping ranges, other settings, other scenes, files without film state.
    assert_fails(&pathtracer(&dir, &["merge", "-o", "x.exr", "a.exr", "a.exr"]), &["a.exr", "overlap (0..8 and 0..8)"]);
    ok(&run(&["-s", "8", "--sample-offset", "16", "--sample-count", "16", "--seed", "3", "-f", "c.exr"]));
    assert_fails(&pathtracer(&dir, &["merge", "-o", "x.exr", "a.exr", "c.exr"]), &["c.exr", "seed (0 vs 3)"]);
    let (other_dir, other) = valid_scene("merge-other");
    ok(&pathtracer(
        &other_dir,
        &[&other, "-r", "64", "48", "-m", "3", "-s", "8", "--sample-offset", "32", "-f", "d.exr"],
    ));
    let d_exr = other_dir.join("d.exr");
    assert_fails(&pathtracer(&dir, &["merge", "-o", "x.exr", "a.exr", d_exr.to_str().unwrap()]), &["different scenes"]);
    pathtracer_film::write_image(
        &pathtracer_film::Image { width: 64, height: 48, pixels: vec![pathtracer_math::Vec3::ONE; 64 * 48] },
        &dir.join("plain.exr"),
    )
    .unwrap();
    assert_fails(&pathtracer(&dir, &["merge", "-o", "x.exr", "a.exr", "plain.exr"]), &["plain.exr", "no film state"]);
    assert!(!dir.join("x.exr").exists());
}

#[test]
fn resume_continues_to_the_whole_and_refuses_other_settings() {
    let dir = tmp_dir("resume");
    let scene = cornell();
    let ok = |o: &Output| assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let base = [scene.as_str(), "-r", "64", "48"];
    let run = |extra: &[&str]| pathtracer(&dir, &[&base[..], extra].concat());
    // The default sampler (cmj) lays out its pattern for the job's total: a render that is to be
    // continued is given the final total from the start (a resumed film keeps its own).
    ok(&run(&["-m", "3", "-s", "4", "--sample-count", "12", "-f", "part.exr"]));
    ok(&run(&["-m", "3", "-s", "12", "--resume", "part.exr", "-f", "resumed.exr"]));
    ok(&run(&["-m", "3", "-s", "12", "-f", "whole.exr"]));
    let d = max_rel_diff(&film(&dir.join("resumed.exr")), &film(&dir.join("whole.exr")));
    assert!(d <= 1e-5, "resumed vs whole: {d}");
    assert_fails(
        &run(&["-s", "12", "-m", "2", "--resume", "part.exr", "-f", "x.exr"]),
        &["part.exr", "max_depth (3 vs 2)"],
    );
    assert_fails(&run(&["-m", "3", "-s", "2", "--resume", "part.exr", "-f", "x.exr"]), &["already holds 4 samples"]);
    assert_fails(&run(&["-m", "3", "-s", "8", "--resume", "missing.exr", "-f", "x.exr"]), &["missing.exr"]);
}

#[test]
fn ctrl_c_writes_the_whole_image_and_a_resumable_state_and_checkpoints_continue() {
    let dir = tmp_dir("sigint-state");
    let scene = cornell();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_pathtracer"))
        .current_dir(&dir)
        .args([&scene, "-r", "96", "72", "-s", "100000", "-t", "1", "--checkpoint", "0.3", "-f", "long.png"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(2000));
    // A checkpoint is there while the render runs, and it is a valid film.
    assert!(dir.join("long.film.exr").exists() && dir.join("long.png").exists(), "a checkpoint was written");
    let t0 = std::time::Instant::now();
    std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(t0.elapsed().as_secs_f64() < 2.0, "Ctrl-C took {:?}", t0.elapsed());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("interrupted at ") && stderr.contains(" of 100000 samples per pixel"), "{stderr}");
    assert!(stderr.contains("continue with --resume long.film.exr"), "{stderr}");
    let f = film(&dir.join("long.film.exr"));
    let (lo, hi) = f.count_range();
    assert!(lo >= 1, "every pixel has samples: {lo}..{hi}");
    // Resuming the interrupted film for a few more samples equals rendering them at once.
    let target = (hi + 2).to_string();
    let ok = |o: &Output| assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    ok(&pathtracer(&dir, &[&scene, "-r", "96", "72", "-s", &target, "--resume", "long.film.exr", "-f", "done.exr"]));
    // The resumed film keeps the total it was started for (the default cmj's pattern).
    ok(&pathtracer(&dir, &[&scene, "-r", "96", "72", "-s", &target, "--sample-count", "100000", "-f", "direct.exr"]));
    let d = max_rel_diff(&film(&dir.join("done.exr")), &film(&dir.join("direct.exr")));
    assert!(d <= 1e-5, "resumed after Ctrl-C vs direct: {d}");
}

#[test]
fn the_library_example_renders() {
    let dir = tmp_dir("example");
    // The example is built by `cargo test` (examples are compiled for tests), next to the test binaries.
    let exe = Path::new(env!("CARGO_BIN_EXE_pathtracer")).parent().unwrap().join("examples/render");
    if !exe.exists() {
        eprintln!("skipped: {} is not built (run cargo test --workspace)", exe.display());
        return;
    }
    let out = Command::new(&exe).args([&cornell(), dir.join("ex.exr").to_str().unwrap(), "2"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(film(&dir.join("ex.exr")).count_range(), (2, 2));
}

// ---------------------------------------------------------------------------------------------
// Issue 14: messages and pbrt's flags.

#[test]
fn negative_numbers_reach_the_checks_and_get_their_messages() {
    let (dir, scene) = valid_scene("negative");
    let cases: &[(&[&str], &str)] = &[
        (&["-b", "-0.1"], "lens radius"),
        (&["-s", "-1"], "'-1' for '--spp <N>': it must be a whole number >= 0"),
        (&["-m", "-1"], "'-1' for '--max-depth <N>': it must be a whole number >= 0"),
        (&["-t", "-2"], "'-2' for '--threads <N>': it must be a whole number >= 0"),
        (&["-a", "64", "-0.05"], "-a 64 -0.05"),
    ];
    for (flags, msg) in cases {
        let mut args = vec![scene.as_str(), "-r", "8", "6", "-f", "out.png"];
        args.extend_from_slice(flags);
        let stderr = assert_fails(&pathtracer(&dir, &args), &[msg]);
        assert!(!stderr.contains("unexpected argument"), "{flags:?}: {stderr}");
    }
}

#[test]
fn wrong_environment_maps_and_scene_arguments_are_named() {
    let (dir, scene) = valid_scene("names");
    std::fs::write(dir.join("sky.png"), b"\x89PNG\r\n\x1a\n").unwrap();
    let stderr = assert_fails(&pathtracer(&dir, &[&scene, "-e", "sky.png", "-f", "x.png"]), &["environment map"]);
    assert!(!stderr.contains("scene format"), "{stderr}");
    let d = dir.to_str().unwrap();
    assert_fails(&pathtracer(&dir, &[&scene, "-e", d, "-f", "x.png"]), &["is a directory, not an environment map"]);
    assert_fails(&pathtracer(&dir, &[d, "-f", "x.png"]), &["is a directory, not a scene file"]);
    let stderr = assert_fails(&pathtracer(&dir, &[&scene, &scene, "-f", "x.png"]), &["one scene per run"]);
    assert!(!stderr.contains("subcommand"), "{stderr}");
}

#[test]
fn pbrt_style_flags_are_aliases() {
    let (dir, scene) = valid_scene("pbrt");
    let r = ["-r", "20", "16"];
    let ok = |args: &[&str]| {
        let mut a = vec![scene.as_str()];
        a.extend_from_slice(&r);
        a.extend_from_slice(args);
        let out = pathtracer(&dir, &a);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        out
    };
    ok(&["-p", "5", "4", "10", "8", "--crop-output", "-f", "cell.exr"]);
    // --pixelbounds X0 X1 Y0 Y1 and --cropwindow 0.25 0.75 0.25 0.75 are that same cell.
    ok(&["--pixelbounds", "5", "15", "4", "12", "--crop-output", "-o", "bounds.exr"]);
    ok(&[
        "--cropwindow",
        "0.25",
        "0.75",
        "0.25",
        "0.75",
        "--crop-output",
        "--outfile",
        "window.exr",
        "--nthreads",
        "1",
    ]);
    let cell = std::fs::read(dir.join("cell.exr")).unwrap();
    assert_eq!(cell, std::fs::read(dir.join("bounds.exr")).unwrap());
    assert_eq!(cell, std::fs::read(dir.join("window.exr")).unwrap());
    assert_fails(
        &pathtracer(&dir, &[&scene, "--cropwindow", "0.5", "0.2", "0", "1", "-f", "x.png"]),
        &["--cropwindow"],
    );
    assert_fails(&pathtracer(&dir, &[&scene, "--crop-output", "-f", "x.png"]), &["--crop-output needs a region"]);
    // An absurd thread count is capped, with a warning, not spent creating threads.
    let t0 = std::time::Instant::now();
    let out = ok(&["-t", "100000", "-f", "t.png"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("-t 100000: capped at"));
    assert!(t0.elapsed() < std::time::Duration::from_secs(10), "{:?}", t0.elapsed());
    let help = String::from_utf8_lossy(&pathtracer(&dir, &["--help"]).stdout).into_owned();
    for part in ["--outfile", "--nthreads", "--cropwindow", "--pixelbounds", ".gltf", ".obj", ".toml"] {
        assert!(help.contains(part), "--help should mention {part}");
    }
}

#[test]
fn the_quick_start_scene_is_seen_by_its_own_camera_not_cs184_framing() {
    // scenes/cornell.toml (the README's first command) keeps the published Cornell camera: eye
    // at (278, 273, −800) mm looking down +z, in the file's metres centred on the box, with a
    // 39.3077° field of view on the square film of its [render] hint. cornell.dae, the same
    // box, is framed by CS184's rule: the eye 1.5 bounding-box diagonals from the centre.
    let dir = tmp_dir("quick-start");
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let camera = |file: &str, extra: &[&str]| {
        let scene = scenes.join(file);
        let mut args = vec![scene.to_str().unwrap(), "-s", "1", "-m", "0", "--camera-out", "cam.txt", "-f", "q.png"];
        args.extend_from_slice(extra);
        let out = pathtracer(&dir, &args);
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        let text = std::fs::read_to_string(dir.join("cam.txt")).unwrap();
        let nums = |line: usize| -> Vec<f64> {
            text.lines().nth(line).unwrap().split_whitespace().map(|v| v.parse().unwrap()).collect()
        };
        (nums(0), nums(1))
    };
    let (fov, placement) = camera("cornell.toml", &[]);
    let img = image::open(dir.join("q.png")).unwrap();
    assert_eq!((img.width(), img.height()), (512, 512), "the scene's resolution hint");
    assert!((fov[0] - 39.3077).abs() < 1e-3 && (fov[1] - 39.3077).abs() < 1e-3, "hfov, vfov {fov:?}");
    let expected = [0.0, -0.0014, -1.0796, 0.0, -0.0014, 0.0];
    for (got, want) in placement.iter().zip(expected) {
        assert!((got - want).abs() < 1e-5, "eye and target {placement:?}, expected {expected:?}");
    }
    let (_, framed) = camera("cornell.dae", &["-r", "16", "16"]);
    let eye_distance = (framed[0] - framed[3]).hypot(framed[1] - framed[4]).hypot(framed[2] - framed[5]);
    let diagonal = (0.556f64.powi(2) + 0.5488f64.powi(2) + 0.5592f64.powi(2)).sqrt();
    assert!((eye_distance - 1.5 * diagonal).abs() < 1e-3, "cornell.dae keeps CS184's framing: {framed:?}");
}

/// `info` prints the tree's figures: nodes and leaves, both costs, memory per primitive that
/// adds up, for every builder.
#[test]
fn info_reports_the_tree_and_its_costs() {
    let dir = tmp_dir("info");
    let scene = cornell();
    for bvh in ["sah", "midpoint", "sbvh"] {
        let out = pathtracer(&dir, &["info", scene.as_str(), "--bvh", bvh]);
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout);
        let field = |name: &str| -> Vec<f64> {
            let line = text.lines().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("no {name} line:\n{text}"));
            line[name.len()..]
                .split(|c: char| !(c.is_ascii_digit() || c == '.'))
                .filter_map(|w| w.parse().ok())
                .collect()
        };
        let (nodes, sah, cost, mem) = (field("nodes"), field("SAH cost"), field("build cost"), field("memory"));
        assert!(nodes[0] > nodes[1] && nodes[1] >= 1.0, "{text}");
        assert!(sah[0] >= 1.0 && cost[0] > 0.0, "{text}");
        // total = nodes + primitive data (one decimal each)
        assert!((mem[0] - mem[1] - mem[2]).abs() <= 0.11 && mem[0] < 200.0, "{text}");
    }
}

/// `bench --simd` runs the queries on the path asked for (every path the CPU has gives the
/// same hits, byte for byte), says which in its JSON, and refuses a path the CPU lacks.
#[test]
fn bench_runs_on_the_simd_path_asked_for() {
    let dir = tmp_dir("bench-simd");
    let sets = dir.join("sets");
    let out = pathtracer(&dir, &["rays", "--mesh", cornell().as_str(), "--out", sets.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let tris = std::fs::read_dir(&sets)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "tris"))
        .expect("a .tris file");
    let supported = |name: &str| {
        use pathtracer_accel::SimdPath;
        match name {
            "baseline" => SimdPath::Baseline.is_supported(),
            "avx2" => SimdPath::Avx2.is_supported(),
            "avx512" => SimdPath::Avx512.is_supported(),
            _ => false,
        }
    };
    for (set, occlusion) in [("diffuse", false), ("shadow", true)] {
        let mut first: Option<Vec<u8>> = None;
        for simd in ["baseline", "avx2", "avx512", "auto"] {
            let hits = dir.join(format!("{set}-{simd}.hits"));
            let rays = sets.join(format!("{set}.rays"));
            let mut args = vec!["bench", "--mesh", tris.to_str().unwrap(), "--rays", rays.to_str().unwrap()];
            args.extend(["--simd", simd, "--passes", "1", "--json", "--hits", hits.to_str().unwrap()]);
            if occlusion {
                args.push("--occlusion");
            }
            let out = pathtracer(&dir, &args);
            if simd != "auto" && !supported(simd) {
                let stderr = assert_fails(&out, &["--simd", simd, "cannot run"]);
                assert!(!hits.exists(), "{stderr}");
                continue;
            }
            assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
            let stdout = String::from_utf8_lossy(&out.stdout);
            let json = stdout.lines().last().unwrap();
            if simd != "auto" {
                assert!(json.contains(&format!("\"simd\":\"{simd}\"")), "{json}");
            }
            let bytes = std::fs::read(&hits).unwrap();
            match &first {
                None => first = Some(bytes),
                Some(f) => assert!(f == &bytes, "{set}: --simd {simd} gives other hits than the baseline"),
            }
        }
    }
}
