//! Bad input is reported as a [`LoadError`] naming the file, the line:column, the element and
//! what is wrong, never as a panic; absurd counts are compared with the data, never allocated.
//! Unsupported elements give one warning per kind. Valid variants (primitive kinds, transform
//! elements, interleaved inputs) load with the expected geometry.
use pathtracer_scene::{Light, LoadError, MaterialKind, Scene};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// A minimal valid CS184-style document: Z_UP, one camera, one CGL area light, one effect and
/// material, one triangle (polylist with VERTEX + NORMAL) and nodes placed with `<matrix>`.
const BASE: &str = r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset>
    <unit name="meter" meter="1"/>
    <up_axis>Z_UP</up_axis>
  </asset>
  <library_cameras>
    <camera id="cam" name="Camera">
      <optics>
        <technique_common>
          <perspective>
            <xfov>40</xfov>
            <aspect_ratio>1.333333</aspect_ratio>
            <znear>0.1</znear>
            <zfar>100</zfar>
          </perspective>
        </technique_common>
      </optics>
    </camera>
  </library_cameras>
  <library_lights>
    <light id="lamp" name="Lamp">
      <technique_common>
        <point>
          <color>1 1 1</color>
        </point>
      </technique_common>
      <extra>
        <technique profile="CGL">
          <area>
            <color>5 5 5</color>
          </area>
        </technique>
      </extra>
    </light>
  </library_lights>
  <library_effects>
    <effect id="white-effect">
      <profile_COMMON>
        <technique sid="common">
          <lambert>
            <diffuse>
              <color sid="diffuse">0.8 0.7 0.6 1</color>
            </diffuse>
          </lambert>
        </technique>
      </profile_COMMON>
    </effect>
  </library_effects>
  <library_materials>
    <material id="white-material" name="white">
      <instance_effect url="#white-effect"/>
    </material>
  </library_materials>
  <library_geometries>
    <geometry id="tri-mesh" name="tri">
      <mesh>
        <source id="tri-positions">
          <float_array id="tri-positions-array" count="9">-1 0 -1 1 0 -1 0 0 1</float_array>
          <technique_common>
            <accessor source="#tri-positions-array" count="3" stride="3">
              <param name="X" type="float"/>
              <param name="Y" type="float"/>
              <param name="Z" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <source id="tri-normals">
          <float_array id="tri-normals-array" count="3">0 -1 0</float_array>
          <technique_common>
            <accessor source="#tri-normals-array" count="1" stride="3">
              <param name="X" type="float"/>
              <param name="Y" type="float"/>
              <param name="Z" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <vertices id="tri-vertices">
          <input semantic="POSITION" source="#tri-positions"/>
        </vertices>
        <polylist material="white-material" count="1">
          <input semantic="VERTEX" source="#tri-vertices" offset="0"/>
          <input semantic="NORMAL" source="#tri-normals" offset="1"/>
          <vcount>3 </vcount>
          <p>0 0 1 0 2 0</p>
        </polylist>
      </mesh>
    </geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="Scene" name="Scene">
      <node id="Camera" name="Camera" type="NODE">
        <matrix sid="transform">1 0 0 0 0 0 -1 -5 0 1 0 0 0 0 0 1</matrix>
        <instance_camera url="#cam"/>
      </node>
      <node id="Lamp" name="Lamp" type="NODE">
        <matrix sid="transform">1 0 0 0 0 1 0 -3 0 0 1 2 0 0 0 1</matrix>
        <instance_light url="#lamp"/>
      </node>
      <node id="Tri" name="Tri" type="NODE">
        <matrix sid="transform">1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1</matrix>
        <instance_geometry url="#tri-mesh" name="tri">
          <bind_material>
            <technique_common>
              <instance_material symbol="white-material" target="#white-material"/>
            </technique_common>
          </bind_material>
        </instance_geometry>
      </node>
    </visual_scene>
  </library_visual_scenes>
  <scene>
    <instance_visual_scene url="#Scene"/>
  </scene>
</COLLADA>
"##;

/// [`BASE`] with each `(old, new)` applied; every `old` must occur exactly once.
fn doc(edits: &[(&str, &str)]) -> String {
    let mut text = BASE.to_string();
    for (old, new) in edits {
        assert_eq!(text.matches(old).count(), 1, "the edit target {old:?} must occur exactly once");
        text = text.replacen(old, new, 1);
    }
    text
}

/// The 1-based line and column of the one occurrence of `needle` in `text`.
fn line_col(text: &str, needle: &str) -> (u32, u32) {
    assert_eq!(text.matches(needle).count(), 1, "{needle:?} must occur exactly once");
    let at = text.find(needle).unwrap();
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().unwrap().chars().count() + 1;
    (line as u32, col as u32)
}

/// A fresh empty folder for one test.
fn tmp_dir(test: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let n = N.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("pt-bad-input-{}", std::process::id())).join(format!("{test}-{n}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(test: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let path = tmp_dir(test).join("scene.dae");
    std::fs::write(&path, bytes).unwrap();
    path
}

fn load_ok(test: &str, text: &str) -> Scene {
    let path = write(test, text);
    pathtracer_scene::load(&path).unwrap_or_else(|e| panic!("{test}: the document should load: {e}"))
}

fn load_err(test: &str, bytes: impl AsRef<[u8]>) -> (PathBuf, LoadError, String) {
    let path = write(test, bytes);
    let t0 = Instant::now();
    let e = match pathtracer_scene::load(&path) {
        Ok(_) => panic!("{test}: the document should be refused"),
        Err(e) => e,
    };
    assert!(t0.elapsed() < Duration::from_secs(2), "{test}: refusing took {:?}", t0.elapsed());
    let msg = e.to_string();
    assert!(msg.starts_with(&path.display().to_string()), "{test}: the message must start with the path: {msg}");
    (path, e, msg)
}

fn assert_contains(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "the message should contain {p:?}: {msg}");
    }
}

/// Loads `text`, expects [`LoadError::Invalid`] at the start of `at` (a unique piece of `text`)
/// on `<element>`, with a message containing every one of `parts`.
fn assert_invalid(test: &str, text: &str, at: &str, element: &str, parts: &[&str]) {
    let (line, col) = line_col(text, at);
    let (path, e, msg) = load_err(test, text);
    match &e {
        LoadError::Invalid { loc, element: el, .. } => {
            assert_eq!((loc.line, loc.col), (line, col), "{test}: wrong location: {msg}");
            assert_eq!(el, element, "{test}: wrong element: {msg}");
        }
        other => panic!("{test}: expected LoadError::Invalid, got {other:?}"),
    }
    assert_contains(&msg, &[&format!("{}:{line}:{col}: <{element}>: ", path.display())]);
    assert_contains(&msg, parts);
}

fn close(a: [f32; 3], b: [f32; 3]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5)
}

// ---------------------------------------------------------------------------------------------
// The helper document itself.

#[test]
fn the_base_document_loads_with_the_expected_content() {
    let s = load_ok("base", BASE);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert_eq!((s.meshes.len(), s.triangle_count(), s.spheres.len(), s.lights.len()), (1, 1, 0, 1));
    assert_eq!(s.materials.len(), 1);
    assert_eq!(s.materials[0].name, "white");
    assert!(
        matches!(s.materials[0].kind, MaterialKind::Diffuse { reflectance } if close(reflectance.to_array(), [0.8, 0.7, 0.6]))
    );
    assert!(s.camera.is_some());
    let m = &s.meshes[0];
    assert_eq!(m.name, "tri");
    assert_eq!(m.material, 0);
    // Z_UP: (x, y, z) -> (-x, z, y).
    let tri: Vec<[f32; 3]> = m.indices[0].iter().map(|&i| m.positions[i as usize].to_array()).collect();
    assert_eq!(tri, [[1.0, -1.0, 0.0], [-1.0, -1.0, 0.0], [0.0, 1.0, 0.0]]);
    let normals = m.file_normals.as_ref().expect("the file has normals");
    for n in normals[0] {
        assert!(close(n.to_array(), [0.0, 0.0, -1.0]), "{n}");
    }
    match s.lights[0] {
        Light::Area { position, radiance, .. } => {
            assert!(close(position.to_array(), [0.0, 2.0, -3.0]), "{position}");
            assert_eq!(radiance.to_array(), [5.0; 3]);
        }
        ref other => panic!("expected the CGL area light, got {other:?}"),
    }
}

// ---------------------------------------------------------------------------------------------
// The file itself.

#[test]
fn a_missing_file_is_an_io_error_naming_the_path() {
    let path = tmp_dir("missing").join("nowhere.dae");
    let e = pathtracer_scene::load(&path).unwrap_err();
    assert!(matches!(&e, LoadError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound), "{e:?}");
    let msg = e.to_string();
    assert_contains(&msg, &[&format!("{}: cannot read the file: ", path.display())]);
    // The same for an extension no loader reads: "missing", not "unsupported".
    let other = path.with_extension("obj");
    let e = pathtracer_scene::load(&other).unwrap_err();
    assert!(matches!(e, LoadError::Io { .. }), "{e:?}");
    assert_contains(&e.to_string(), &[&other.display().to_string()]);
}

#[test]
fn an_unreadable_file_is_an_io_error_naming_the_path() {
    // Root can read any file, so a directory stands in for an unreadable one.
    let path = tmp_dir("unreadable").join("folder.dae");
    std::fs::create_dir(&path).unwrap();
    let e = pathtracer_scene::load(&path).unwrap_err();
    assert!(matches!(e, LoadError::Io { .. }), "{e:?}");
    assert_contains(&e.to_string(), &[&format!("{}: cannot read the file: ", path.display())]);
}

#[test]
fn an_unknown_extension_is_refused() {
    // (.obj is read since the OBJ loader landed; .fbx is not.)
    let path = tmp_dir("ext").join("scene.fbx");
    std::fs::write(&path, "v 0 0 0\n").unwrap();
    let e = pathtracer_scene::load(&path).unwrap_err();
    assert!(matches!(&e, LoadError::UnsupportedFormat { ext, .. } if ext == "fbx"), "{e:?}");
    assert_contains(&e.to_string(), &[&path.display().to_string(), "unsupported scene format '.fbx'"]);
}

#[test]
fn non_utf8_bytes_are_not_xml() {
    let mut bytes = BASE.as_bytes().to_vec();
    let at = BASE.find("Z_UP").unwrap();
    bytes[at] = 0xff;
    let (_, e, msg) = load_err("utf8", &bytes);
    assert!(matches!(e, LoadError::NotXml { .. }), "{e:?}");
    assert_contains(&msg, &["not an XML document", "not UTF-8", &format!("offset {at}")]);
}

#[test]
fn a_ply_file_or_plain_text_is_not_xml() {
    let (_, e, msg) = load_err("ply", "ply\nformat ascii 1.0\nelement vertex 3\nend_header\n");
    assert!(matches!(e, LoadError::NotXml { .. }), "{e:?}");
    assert_contains(&msg, &["not an XML document", "\"ply"]);

    let (_, e, msg) = load_err("text", "hello, world\n");
    assert!(matches!(e, LoadError::NotXml { .. }), "{e:?}");
    assert_contains(&msg, &["not an XML document", "hello, world"]);

    let (_, e, _) = load_err("empty", "");
    assert!(matches!(e, LoadError::NotXml { .. }), "{e:?}");
}

/// Expects [`LoadError::Xml`] at (`line`, `col`).
fn assert_xml_error(test: &str, text: &str, line: u32, col: u32) -> String {
    let (path, e, msg) = load_err(test, text);
    match &e {
        LoadError::Xml { loc, .. } => assert_eq!((loc.line, loc.col), (line, col), "{test}: {msg}"),
        other => panic!("{test}: expected LoadError::Xml, got {other:?}"),
    }
    assert_contains(&msg, &[&format!("{}:{line}:{col}: XML syntax error: ", path.display())]);
    msg
}

#[test]
fn an_unclosed_tag_is_an_xml_error_at_its_line_and_column() {
    // <up_axis> is never closed: the parser stops at </asset>.
    let text = doc(&[("<up_axis>Z_UP</up_axis>", "<up_axis>Z_UP")]);
    let (line, col) = line_col(&text, "</asset>");
    let msg = assert_xml_error("unclosed", &text, line, col);
    assert_contains(&msg, &["expected 'up_axis' tag, not 'asset'"]);
    assert!(!msg.ends_with(&format!(" at {line}:{col}")), "the location is given once: {msg}");
}

#[test]
fn an_unquoted_attribute_is_an_xml_error_at_its_line_and_column() {
    let text = doc(&[(r#"<camera id="cam" name="Camera">"#, r#"<camera id=cam name="Camera">"#)]);
    let (line, col) = line_col(&text, "cam name=");
    assert_xml_error("unquoted", &text, line, col);
}

#[test]
fn a_truncated_document_is_an_xml_error() {
    // The parser stops at the end of the text: that is the location, not 1:1.
    let text = &BASE[..BASE.find("<library_visual_scenes>").unwrap()];
    let line = text.matches('\n').count() as u32 + 1;
    let msg = assert_xml_error("truncated", text, line, 3);
    assert_contains(&msg, &["never closed"]);
    // Inside a tag.
    let text = &BASE[..BASE.find("name=\"Lamp\"").unwrap() + 6];
    let line = text.matches('\n').count() as u32 + 1;
    let col = text.rsplit('\n').next().unwrap().len() as u32 + 1;
    assert_xml_error("truncated-tag", text, line, col);
}

#[test]
fn a_root_other_than_collada_is_refused() {
    let text = "<?xml version=\"1.0\"?>\n<scene>\n  <node/>\n</scene>\n";
    assert_invalid("root", text, "<scene>", "scene", &["the root element is not <COLLADA>"]);
}

#[test]
fn an_unknown_up_axis_is_refused() {
    let text = doc(&[("<up_axis>Z_UP</up_axis>", "<up_axis>W_UP</up_axis>")]);
    assert_invalid("up", &text, "<up_axis>", "up_axis", &["unknown up axis 'W_UP'"]);
}

// ---------------------------------------------------------------------------------------------
// References.

#[test]
fn an_unresolved_instance_geometry_url_is_named() {
    let text = doc(&[(r##"url="#tri-mesh""##, r##"url="#no-such-mesh""##)]);
    assert_invalid(
        "geom-url",
        &text,
        "<instance_geometry",
        "instance_geometry",
        &["'#no-such-mesh' does not resolve", "no element has id 'no-such-mesh'"],
    );
}

#[test]
fn an_unresolved_instance_material_target_is_named() {
    let text = doc(&[(r##"target="#white-material""##, r##"target="#no-such-material""##)]);
    assert_invalid(
        "mat-target",
        &text,
        "<instance_material",
        "instance_material",
        &["'#no-such-material' does not resolve"],
    );
}

#[test]
fn an_unresolved_instance_effect_url_is_named() {
    let text = doc(&[(r##"url="#white-effect""##, r##"url="#no-such-effect""##)]);
    assert_invalid("effect-url", &text, "<instance_effect", "instance_effect", &["'#no-such-effect' does not resolve"]);
}

#[test]
fn an_unresolved_input_source_is_named() {
    let text = doc(&[(r##"source="#tri-normals""##, r##"source="#no-such-normals""##)]);
    assert_invalid(
        "normal-src",
        &text,
        r#"<input semantic="NORMAL""#,
        "input",
        &["'#no-such-normals' does not resolve"],
    );

    let text = doc(&[(r##"source="#tri-positions""##, r##"source="#no-such-positions""##)]);
    assert_invalid(
        "pos-src",
        &text,
        r#"<input semantic="POSITION""#,
        "input",
        &["'#no-such-positions' does not resolve"],
    );

    let text = doc(&[(r##"source="#tri-vertices""##, r##"source="#no-such-vertices""##)]);
    assert_invalid(
        "vert-src",
        &text,
        r#"<input semantic="VERTEX""#,
        "input",
        &["'#no-such-vertices' does not resolve"],
    );
}

#[test]
fn an_unresolved_camera_light_or_visual_scene_is_named() {
    let text = doc(&[(r##"url="#cam""##, r##"url="#no-cam""##)]);
    assert_invalid("cam-url", &text, "<instance_camera", "instance_camera", &["'#no-cam' does not resolve"]);
    let text = doc(&[(r##"url="#lamp""##, r##"url="#no-lamp""##)]);
    assert_invalid("lamp-url", &text, "<instance_light", "instance_light", &["'#no-lamp' does not resolve"]);
    let text = doc(&[(r##"url="#Scene""##, r##"url="#no-scene""##)]);
    assert_invalid(
        "vs-url",
        &text,
        "<instance_visual_scene",
        "instance_visual_scene",
        &["'#no-scene' does not resolve"],
    );
}

#[test]
fn a_reference_that_is_not_local_is_refused() {
    let text = doc(&[(r##"url="#tri-mesh""##, r#"url="other.dae#tri-mesh""#)]);
    assert_invalid(
        "non-local",
        &text,
        "<instance_geometry",
        "instance_geometry",
        &["'other.dae#tri-mesh' is not a local '#id' reference"],
    );
}

// ---------------------------------------------------------------------------------------------
// Arrays and counts.

const POSITIONS: &str = r#"<float_array id="tri-positions-array" count="9">-1 0 -1 1 0 -1 0 0 1</float_array>"#;
const POS_ACCESSOR: &str = r##"<accessor source="#tri-positions-array" count="3" stride="3">"##;
const POLYLIST: &str = r#"<polylist material="white-material" count="1">"#;

#[test]
fn a_float_array_with_a_non_number_names_the_token() {
    let text =
        doc(&[(POSITIONS, r#"<float_array id="tri-positions-array" count="9">-1 0 -1 1 zero -1 0 0 1</float_array>"#)]);
    assert_invalid(
        "nan-token",
        &text,
        "<float_array id=\"tri-positions",
        "float_array",
        &["value 5 ('zero') is not a number"],
    );
    let text =
        doc(&[(POSITIONS, r#"<float_array id="tri-positions-array" count="9">-1 0 -1 1 inf -1 0 0 1</float_array>"#)]);
    assert_invalid(
        "inf-token",
        &text,
        "<float_array id=\"tri-positions",
        "float_array",
        &["value 5 ('inf') is not finite"],
    );
}

#[test]
fn a_float_array_with_fewer_values_than_its_count_is_refused() {
    let text =
        doc(&[(POSITIONS, r#"<float_array id="tri-positions-array" count="12">-1 0 -1 1 0 -1 0 0 1</float_array>"#)]);
    assert_invalid(
        "short-array",
        &text,
        "<float_array id=\"tri-positions",
        "float_array",
        &["count is 12 but the array holds only 9 numbers"],
    );
}

#[test]
fn an_accessor_reaching_past_its_array_is_refused() {
    let text = doc(&[(POS_ACCESSOR, r##"<accessor source="#tri-positions-array" count="4" stride="3">"##)]);
    assert_invalid(
        "accessor-count",
        &text,
        POS_ACCESSOR.split(" count").next().unwrap(),
        "accessor",
        &["count 4 × stride 3 (+ offset 0) exceeds the 9 numbers of the array"],
    );
    let text = doc(&[(POS_ACCESSOR, r##"<accessor source="#tri-positions-array" count="3" stride="3" offset="1">"##)]);
    assert_invalid(
        "accessor-offset",
        &text,
        POS_ACCESSOR.split(" count").next().unwrap(),
        "accessor",
        &["count 3 × stride 3 (+ offset 1) exceeds the 9 numbers"],
    );
    let text = doc(&[(POS_ACCESSOR, r##"<accessor source="#tri-positions-array" count="3" stride="2">"##)]);
    assert_invalid(
        "accessor-stride",
        &text,
        POS_ACCESSOR.split(" count").next().unwrap(),
        "accessor",
        &["stride 2 is too small for 3-component data"],
    );
}

#[test]
fn an_out_of_range_vertex_index_is_refused() {
    let text = doc(&[("<p>0 0 1 0 2 0</p>", "<p>0 0 1 0 3 0</p>")]);
    assert_invalid(
        "vertex-index",
        &text,
        "<p>",
        "p",
        &["VERTEX index 3 (vertex 3) is out of range: the source has 3 elements"],
    );
}

#[test]
fn an_out_of_range_normal_index_is_refused() {
    let text = doc(&[("<p>0 0 1 0 2 0</p>", "<p>0 0 1 1 2 0</p>")]);
    assert_invalid(
        "normal-index",
        &text,
        "<p>",
        "p",
        &["NORMAL index 1 (vertex 2) is out of range: the source has 1 elements"],
    );
}

#[test]
fn negative_or_fractional_indices_are_refused() {
    for bad in ["-1", "1.5", "1e0", "x"] {
        let text = doc(&[("<p>0 0 1 0 2 0</p>", &format!("<p>0 0 {bad} 0 2 0</p>"))]);
        assert_invalid("bad-index", &text, "<p>", "p", &[&format!("index '{bad}' is not a non-negative integer")]);
    }
    let text = doc(&[("<vcount>3 </vcount>", "<vcount>-3 </vcount>")]);
    assert_invalid("bad-vcount", &text, "<vcount>", "vcount", &["vertex count '-3' is not a non-negative integer"]);
    let text = doc(&[(POLYLIST, r#"<polylist material="white-material" count="-1">"#)]);
    assert_invalid("bad-count", &text, "<polylist", "polylist", &["count '-1' is not a non-negative integer"]);
    let text = doc(&[(r##"source="#tri-normals" offset="1""##, r##"source="#tri-normals" offset="-1""##)]);
    assert_invalid(
        "bad-offset",
        &text,
        r#"<input semantic="NORMAL""#,
        "input",
        &["offset '-1' is not a non-negative integer"],
    );
}

#[test]
fn a_vcount_that_does_not_match_p_is_refused() {
    let text = doc(&[("<vcount>3 </vcount>", "<vcount>4 </vcount>")]);
    assert_invalid(
        "vcount-sum",
        &text,
        "<p>",
        "p",
        &["<vcount> needs 8 indices (2 inputs per vertex) but <p> holds 6"],
    );
    let text = doc(&[("<p>0 0 1 0 2 0</p>", "<p>0 0 1 0 2 0 1</p>")]);
    assert_invalid("p-long", &text, "<p>", "p", &["<vcount> needs 6 indices (2 inputs per vertex) but <p> holds 7"]);
}

#[test]
fn a_polylist_count_that_does_not_match_vcount_is_refused() {
    let text = doc(&[(POLYLIST, r#"<polylist material="white-material" count="2">"#)]);
    assert_invalid("polylist-count", &text, "<polylist", "polylist", &["count is 2 but <vcount> lists 1 polygons"]);
}

#[test]
fn absurd_counts_are_refused_quickly_without_allocating() {
    const MAX: &str = "18446744073709551615"; // u64::MAX
    for big in [MAX, "99999999999999"] {
        let text = doc(&[(
            POSITIONS,
            &format!(r#"<float_array id="tri-positions-array" count="{big}">-1 0 -1 1 0 -1 0 0 1</float_array>"#),
        )]);
        assert_invalid(
            "array-count",
            &text,
            "<float_array id=\"tri-positions",
            "float_array",
            &[&format!("count is {big} but the array holds only 9 numbers")],
        );

        let text =
            doc(&[(POS_ACCESSOR, &format!(r##"<accessor source="#tri-positions-array" count="{big}" stride="3">"##))]);
        assert_invalid(
            "accessor-count",
            &text,
            "<accessor source=\"#tri-positions",
            "accessor",
            &[&format!("count {big} × stride 3")],
        );

        let text = doc(&[(POLYLIST, &format!(r#"<polylist material="white-material" count="{big}">"#))]);
        assert_invalid(
            "polylist-count",
            &text,
            "<polylist",
            "polylist",
            &[&format!("count is {big} but <vcount> lists 1")],
        );

        let text = doc(&[("<vcount>3 </vcount>", &format!("<vcount>{big} </vcount>"))]);
        assert_invalid("vcount", &text, "<p>", "p", &["but <p> holds 6"]);
    }
    // count × stride and offset + count × stride overflow 64 bits.
    let text =
        doc(&[(POS_ACCESSOR, r##"<accessor source="#tri-positions-array" count="6148914691236517206" stride="3">"##)]);
    assert_invalid(
        "accessor-mul",
        &text,
        "<accessor source=\"#tri-positions",
        "accessor",
        &["count 6148914691236517206 × stride 3", "exceeds the 9 numbers"],
    );
    let text =
        doc(&[(POS_ACCESSOR, &format!(r##"<accessor source="#tri-positions-array" count="1" stride="{MAX}">"##))]);
    assert_invalid(
        "accessor-stride",
        &text,
        "<accessor source=\"#tri-positions",
        "accessor",
        &["exceeds the 9 numbers"],
    );
    let text = doc(&[(
        POS_ACCESSOR,
        &format!(r##"<accessor source="#tri-positions-array" count="3" stride="3" offset="{MAX}">"##),
    )]);
    assert_invalid("accessor-add", &text, "<accessor source=\"#tri-positions", "accessor", &["exceeds the 9 numbers"]);
    // The vertex counts' sum overflows.
    let text = doc(&[
        (POLYLIST, r#"<polylist material="white-material" count="2">"#),
        ("<vcount>3 </vcount>", &format!("<vcount>{MAX} {MAX}</vcount>")),
    ]);
    assert_invalid("vcount-sum", &text, "<p>", "p", &["<vcount> needs too many indices", "but <p> holds 6"]);
    // Beyond 64 bits.
    let text = doc(&[(
        POSITIONS,
        r#"<float_array id="tri-positions-array" count="18446744073709551616">-1 0 -1 1 0 -1 0 0 1</float_array>"#,
    )]);
    assert_invalid(
        "array-count-128",
        &text,
        "<float_array id=\"tri-positions",
        "float_array",
        &["count '18446744073709551616' is not a non-negative integer"],
    );
    // An absurd input offset (which would make every vertex that many indices wide).
    let text = doc(&[(r##"source="#tri-normals" offset="1""##, &format!(r##"source="#tri-normals" offset="{MAX}""##))]);
    assert_invalid("offset", &text, r#"<input semantic="NORMAL""#, "input", &[&format!("offset {MAX} is absurd")]);
}

// ---------------------------------------------------------------------------------------------
// Unsupported elements: one warning per kind, and the rest still loads.

#[test]
fn unsupported_elements_warn_once_per_kind_and_loading_succeeds() {
    let lines = r##"<lines count="1"><input semantic="VERTEX" source="#tri-vertices" offset="0"/><p>0 1</p></lines>"##;
    let lookat = "<lookat>0 0 5 0 0 0 0 1 0</lookat>";
    let anim = "  <library_animations>\n    <animation id=\"spin\"/>\n  </library_animations>\n";
    let text = doc(&[
        ("</polylist>", &format!("</polylist>\n        {lines}\n        {lines}\n        {lines}")),
        ("0 1 0 -3 0 0 1 2 0 0 0 1</matrix>", &format!("0 1 0 -3 0 0 1 2 0 0 0 1</matrix>\n        {lookat}")),
        ("0 1 0 0 0 0 1 0 0 0 0 1</matrix>", &format!("0 1 0 0 0 0 1 0 0 0 0 1</matrix>\n        {lookat}")),
        (
            "    </visual_scene>",
            &format!(
                "      <node id=\"Extra\">\n        {lookat}\n        <instance_node url=\"#Lamp\"/>\n        <instance_node url=\"#Tri\"/>\n      </node>\n    </visual_scene>"
            ),
        ),
        ("  <library_visual_scenes>", &format!("{anim}{anim}  <library_controllers/>\n  <library_visual_scenes>")),
    ]);
    let path = write("unsupported", &text);
    let s = pathtracer_scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((s.triangle_count(), s.lights.len()), (1, 1), "the supported content still loads");
    let first = |needle: &str| {
        // The first occurrence.
        let at = text.find(needle).unwrap();
        let (line, col) = line_col(&text[..at + needle.len()], &text[at..at + needle.len()]);
        format!("{}:{line}:{col}: ", path.display())
    };
    let expected = [
        ("<lines>", first("<lines ")),
        ("<lookat>", first("<lookat>")),
        ("<instance_node>", first("<instance_node ")),
        ("<library_animations>", first("<library_animations>")),
    ];
    for (kind, at) in &expected {
        let hits: Vec<&String> = s.warnings.iter().filter(|w| w.contains(kind)).collect();
        assert_eq!(hits.len(), 1, "exactly one warning for {kind}: {:?}", s.warnings);
        assert!(hits[0].starts_with(at.as_str()), "the warning names the first {kind}, at {at}: {}", hits[0]);
        assert!(hits[0].contains("not supported") && hits[0].contains("(reported once)"), "{}", hits[0]);
    }
    assert_eq!(
        s.warnings.len(),
        expected.len(),
        "no other warnings (an empty library is no warning): {:?}",
        s.warnings
    );
}

// ---------------------------------------------------------------------------------------------
// Valid variants.

/// The text of `BASE` from the first `start` to the end of the first `end` after it.
fn block(start: &str, end: &str) -> &'static str {
    let a = BASE.find(start).unwrap();
    let b = a + BASE[a..].find(end).unwrap() + end.len();
    &BASE[a..b]
}

/// Each triangle as its three corner positions.
fn corners(m: &pathtracer_scene::Mesh) -> Vec<[[f32; 3]; 3]> {
    m.indices.iter().map(|t| t.map(|i| m.positions[i as usize].to_array())).collect()
}

#[test]
fn triangles_and_polygons_are_triangulated_as_fans() {
    // Nine vertices v_i = (i, 10 + i, 20 + i), Y up, identity transform.
    let v = |i: usize| [i as f32, 10.0 + i as f32, 20.0 + i as f32];
    let array: String = (0..9).map(|i| format!("{i} {} {} ", 10 + i, 20 + i)).collect();
    let positions = format!(r#"<float_array id="tri-positions-array" count="27">{array}</float_array>"#);
    let prims = r##"<triangles material="white-material" count="2">
          <input semantic="VERTEX" source="#tri-vertices" offset="0"/>
          <input semantic="NORMAL" source="#tri-normals" offset="1"/>
          <p>0 0 1 0 2 0  2 0 3 0 0 0</p>
        </triangles>
        <polygons material="white-material" count="2">
          <input semantic="VERTEX" source="#tri-vertices" offset="0"/>
          <input semantic="NORMAL" source="#tri-normals" offset="1"/>
          <p>0 0 1 0 2 0 3 0</p>
          <p>4 0 5 0 6 0 7 0 8 0</p>
        </polygons>"##;
    let text = doc(&[
        ("<up_axis>Z_UP</up_axis>", "<up_axis>Y_UP</up_axis>"),
        (POSITIONS, &positions),
        (POS_ACCESSOR, r##"<accessor source="#tri-positions-array" count="9" stride="3">"##),
        (block("<polylist", "</polylist>"), prims),
    ]);
    let s = load_ok("fans", &text);
    // The positions (i, 10 + i, 20 + i) are collinear: every triangle is degenerate, which is
    // worth its one warning; nothing else is.
    assert!(s.warnings.len() == 1 && s.warnings[0].contains("the scene is empty"), "{:?}", s.warnings);
    assert_eq!(s.meshes.len(), 2, "one mesh per primitive list");
    assert_eq!(corners(&s.meshes[0]), [[v(0), v(1), v(2)], [v(2), v(3), v(0)]]);
    // Quad -> 2 triangles, pentagon -> 3, fan order (p0, p_i, p_i+1).
    assert_eq!(
        corners(&s.meshes[1]),
        [[v(0), v(1), v(2)], [v(0), v(2), v(3)], [v(4), v(5), v(6)], [v(4), v(6), v(7)], [v(4), v(7), v(8)]]
    );
    assert_eq!(s.triangle_count(), 7);
    assert!(
        s.meshes.iter().all(|m| m.material == 0 && m.file_normals.as_ref().is_some_and(|n| n.len() == m.indices.len()))
    );

    // A polylist with a quad and a pentagon gives the same fans.
    let text = doc(&[
        ("<up_axis>Z_UP</up_axis>", "<up_axis>Y_UP</up_axis>"),
        (POSITIONS, &positions),
        (POS_ACCESSOR, r##"<accessor source="#tri-positions-array" count="9" stride="3">"##),
        (POLYLIST, r#"<polylist material="white-material" count="2">"#),
        ("<vcount>3 </vcount>", "<vcount>4 5</vcount>"),
        ("<p>0 0 1 0 2 0</p>", "<p>0 0 1 0 2 0 3 0 4 0 5 0 6 0 7 0 8 0</p>"),
    ]);
    let s = load_ok("polylist-fans", &text);
    assert_eq!(
        corners(&s.meshes[0]),
        [[v(0), v(1), v(2)], [v(0), v(2), v(3)], [v(4), v(5), v(6)], [v(4), v(6), v(7)], [v(4), v(7), v(8)]]
    );
}

#[test]
fn translate_rotate_and_scale_compose_parent_times_child_then_z_up_maps_to_y_up() {
    // Outer: translate (1, 2, 3). Inner: rotate 90° about z, then scale 2. World (Z up) is
    // T·R·S·v, then (x, y, z) -> (-x, z, y).
    let text = doc(&[
        (
            "<node id=\"Tri\" name=\"Tri\" type=\"NODE\">\n        <matrix sid=\"transform\">1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1</matrix>",
            "<node id=\"Outer\">\n        <translate>1 2 3</translate>\n        <node id=\"Tri\" name=\"Tri\">\n        <rotate>0 0 1 90</rotate>\n        <scale>2 2 2</scale>",
        ),
        ("</instance_geometry>", "</instance_geometry>\n        </node>"),
    ]);
    let s = load_ok("trs", &text);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let tri = corners(&s.meshes[0]);
    let want = [[-1.0, 1.0, 0.0], [-1.0, 1.0, 4.0], [-1.0, 5.0, 2.0]];
    for (got, want) in tri[0].iter().zip(want) {
        assert!(close(*got, want), "{tri:?} != {want:?}");
    }
    // The file normal (0, -1, 0) turns to (1, 0, 0), then maps to (-1, 0, 0).
    for n in s.meshes[0].file_normals.as_ref().unwrap()[0] {
        assert!(close(n.to_array(), [-1.0, 0.0, 0.0]), "{n}");
    }
}

#[test]
fn inputs_at_different_offsets_are_de_interleaved() {
    let uvs = r##"<source id="tri-uvs">
          <float_array id="tri-uvs-array" count="6">0.1 0.2 0.3 0.4 0.5 0.6</float_array>
          <technique_common>
            <accessor source="#tri-uvs-array" count="3" stride="2">
              <param name="S" type="float"/>
              <param name="T" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <vertices id="tri-vertices">"##;
    // Corner k uses normal n, position v, uv t, colour c at offsets 0, 1, 2, 3 (the inputs
    // listed in another order).
    let prim = r##"<polylist material="white-material" count="1">
          <input semantic="TEXCOORD" source="#tri-uvs" offset="2" set="0"/>
          <input semantic="COLOR" source="#tri-normals" offset="3"/>
          <input semantic="VERTEX" source="#tri-vertices" offset="1"/>
          <input semantic="NORMAL" source="#tri-normals" offset="0"/>
          <vcount>3</vcount>
          <p>2 1 0 0  0 2 2 0  1 0 1 0</p>
        </polylist>"##;
    let text = doc(&[
        ("<up_axis>Z_UP</up_axis>", "<up_axis>Y_UP</up_axis>"),
        (
            r#"<float_array id="tri-normals-array" count="3">0 -1 0</float_array>"#,
            r#"<float_array id="tri-normals-array" count="9">1 0 0 0 1 0 0 0 1</float_array>"#,
        ),
        (
            r##"<accessor source="#tri-normals-array" count="1" stride="3">"##,
            r##"<accessor source="#tri-normals-array" count="3" stride="3">"##,
        ),
        ("<vertices id=\"tri-vertices\">", uvs),
        (block("<polylist", "</polylist>"), prim),
    ]);
    let s = load_ok("offsets", &text);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let m = &s.meshes[0];
    assert_eq!(corners(m), [[[1.0, 0.0, -1.0], [0.0, 0.0, 1.0], [-1.0, 0.0, -1.0]]]);
    let n = m.file_normals.as_ref().unwrap()[0].map(|n| n.to_array());
    assert_eq!(n, [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    let uv = m.uvs.as_ref().unwrap()[0].map(|t| t.to_array());
    assert_eq!(uv, [[0.1, 0.2], [0.5, 0.6], [0.3, 0.4]]);

    // The same indices with one input too few per vertex no longer divide evenly.
    let text = text.replace("<p>2 1 0 0  0 2 2 0  1 0 1 0</p>", "<p>2 1 0  0 2 2  1 0 1</p>");
    assert_invalid(
        "offsets-short",
        &text,
        "<p>",
        "p",
        &["<vcount> needs 12 indices (4 inputs per vertex) but <p> holds 9"],
    );
}

#[test]
fn deeply_nested_nodes_do_not_overflow_the_stack() {
    let depth = 100_000;
    let nodes = "<node>".repeat(depth) + &"</node>".repeat(depth);
    let text = doc(&[("    </visual_scene>", &format!("{nodes}\n    </visual_scene>"))]);
    let s = load_ok("deep", &text);
    assert_eq!(s.triangle_count(), 1);
}

// ---------------------------------------------------------------------------------------------
// Issue 14.

#[test]
fn a_negative_light_colour_is_refused_at_its_element() {
    let text = doc(&[("<color>5 5 5</color>", "<color>-10 -10 -10</color>")]);
    assert_invalid("neg-light", &text, "<color>-10 -10 -10</color>", "color", &["negative", "light colour"]);
}

#[test]
fn a_collada_scene_without_light_warns_that_it_renders_black() {
    let text = doc(&[("<instance_light url=\"#lamp\"/>", "")]);
    let s = load_ok("no-light", &text);
    assert!(s.lights.is_empty());
    assert!(s.warnings.iter().any(|w| w.contains("no light") && w.contains("renders black")), "{:?}", s.warnings);
    // The base document, which has a light, does not warn (checked in its own test too).
    assert!(load_ok("light", BASE).warnings.is_empty());
}

#[test]
fn a_decimal_comma_is_refused_naming_the_value() {
    let text = doc(&[("-1 0 -1 1 0 -1 0 0 1", "-1 0 -1 1 0 -1 0 0 -7,589569")]);
    assert_invalid(
        "comma",
        &text,
        "<float_array id=\"tri-positions-array\"",
        "float_array",
        &["'-7,589569'", "decimal comma"],
    );
}
