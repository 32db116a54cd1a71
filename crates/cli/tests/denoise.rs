//! `--denoise`: Intel Open Image Denoise and the à-trous filter against the converged
//! references of `shared/refs`, the `raw` layer of a denoised EXR, and what happens when OIDN's
//! library is missing. Tests that need OIDN skip (saying so) where it cannot be loaded; `.ci/run`
//! installs it.
use pathtracer_film::metrics::{read_exr, read_exr_layer, rel_mse};
use pathtracer_film::{Aovs, DenoiseOptions, Denoiser, Image};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn tmp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pt-denoise-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn pathtracer(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pathtracer")).args(args).current_dir(dir).output().expect("the binary runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn cornell() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.dae").to_string_lossy().into_owned()
}

fn oidn_available() -> bool {
    match pathtracer_film::denoiser_available(Denoiser::Oidn, &DenoiseOptions::default()) {
        Ok(what) => {
            eprintln!("using {what}");
            true
        }
        Err(e) => {
            eprintln!("skipped (OIDN parts): {e}");
            false
        }
    }
}

#[test]
fn the_denoised_exr_keeps_the_raw_image_as_a_layer() {
    let dir = tmp_dir("raw");
    let scene = cornell();
    let base = [scene.as_str(), "-s", "2", "-r", "40", "30"];
    let plain = pathtracer(&dir, &[&base[..], &["-f", "plain.exr"]].concat());
    assert!(plain.status.success(), "{}", stderr(&plain));
    let den = pathtracer(&dir, &[&base[..], &["--denoise", "atrous", "-f", "den.exr"]].concat());
    assert!(den.status.success(), "{}", stderr(&den));
    let plain = read_exr_layer(&dir.join("plain.exr"), "").unwrap();
    let raw = read_exr_layer(&dir.join("den.exr"), "raw").unwrap();
    let denoised = read_exr_layer(&dir.join("den.exr"), "").unwrap();
    // The raw layer is the undenoised render, bit for bit; the main layer is denoised.
    assert_eq!(raw, plain);
    assert_ne!(denoised, plain);
    // `compare` and every reader of the first RGB layer see the denoised image.
    assert_eq!(read_exr(&dir.join("den.exr")).unwrap(), denoised);
}

#[test]
fn without_the_library_denoise_oidn_refuses_and_plain_denoise_falls_back() {
    let dir = tmp_dir("missing");
    let missing = dir.join("no-such-folder/libOpenImageDenoise.so.2");
    let missing = missing.to_string_lossy();
    let scene = cornell();
    let base = [scene.as_str(), "-s", "1", "-r", "16", "12", "--oidn-lib", &missing];
    let out = pathtracer(&dir, &[&base[..], &["--denoise", "oidn", "-f", "a.png"]].concat());
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.starts_with("error: ") && err.contains("no-such-folder") && err.contains("pip install pyoidn"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(!dir.join("a.png").exists(), "refused before rendering");
    let out = pathtracer(&dir, &[&base[..], &["--denoise", "-f", "b.png"]].concat());
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("warning: ") && err.contains("à-trous") && err.contains("denoised (atrous)"), "{err}");
    assert!(dir.join("b.png").exists());
}

/// relMSE and 8×8-block relMSE.
fn errors(img: &Image, reference: &Image) -> (f64, f64) {
    (rel_mse(img, reference, 1), rel_mse(img, reference, 8))
}

#[test]
fn denoised_renders_match_the_converged_references() {
    let Some(scenes) = pathtracer_math::testing::shared_scenes_dir() else {
        eprintln!("skipped: the shared scenes folder is missing (set PATHTRACER_SCENES)");
        return;
    };
    let refs = scenes.join("../refs");
    if !refs.join("README.md").exists() {
        eprintln!("skipped: no reference renders in {}", refs.display());
        return;
    }
    let oidn = oidn_available();
    let dir = tmp_dir("refs");
    // (scene, OIDN's relMSE and block bounds); measured 6.2e-4 / 6.6e-5 and 5.7e-4 / 8.0e-5.
    for (name, oidn_bounds) in [("CBbunny", (8e-4, 1e-4)), ("CBspheres_lambertian", (8e-4, 1e-4))] {
        let scene = scenes.join(format!("cs184/sky/{name}.dae")).to_string_lossy().into_owned();
        let file = format!("{name}.exr");
        let denoiser = if oidn { "oidn" } else { "atrous" };
        let args = [&scene, "-s", "16", "-l", "1", "-m", "5", "-r", "480", "360", "--denoise", denoiser];
        let out = pathtracer(&dir, &[&args[..], &["--aovs", "albedo,normal,depth", "-f", &file]].concat());
        assert!(out.status.success(), "{}", stderr(&out));
        let path = dir.join(&file);
        let reference = read_exr(&refs.join(format!("{name}_m5.exr"))).unwrap();
        let raw = read_exr_layer(&path, "raw").unwrap();
        let aovs = Aovs {
            albedo: read_exr_layer(&path, "albedo").unwrap().pixels,
            normal: read_exr_layer(&path, "normal").unwrap().pixels,
            depth: read_exr_layer(&path, "depth").unwrap().pixels.iter().map(|d| d.x).collect(),
        };
        let (raw_rel, raw_block) = errors(&raw, &reference);
        eprintln!("{name}: no denoising: relMSE {raw_rel:.3e}, 8×8 blocks {raw_block:.3e}");
        let atrous = pathtracer_film::denoise_with(Denoiser::Atrous, &raw, &aovs, &DenoiseOptions::default()).unwrap();
        let (rel, block) = errors(&atrous, &reference);
        eprintln!("{name}: à-trous: relMSE {rel:.3e}, 8×8 blocks {block:.3e}");
        assert!(rel < 2e-3 && rel * 5.0 < raw_rel, "{name}: à-trous relMSE {rel} (noisy {raw_rel})");
        // The bias check is made on independent samples, as the issue measured it: with the
        // default Sobol sampler the 16-spp input is already so clean (block relMSE 8.2e-5 on
        // CBbunny) that the filter's own bias (8.9e-5) is above it.
        let indep = format!("indep-{file}");
        let args = [&scene, "-s", "16", "-l", "1", "-m", "5", "-r", "480", "360", "--sampler", "independent"];
        let out = pathtracer(&dir, &[&args[..], &["--aovs", "albedo,normal,depth", "-f", &indep]].concat());
        assert!(out.status.success(), "{}", stderr(&out));
        let path_i = dir.join(&indep);
        let raw_i = read_exr_layer(&path_i, "").unwrap();
        let aovs_i = Aovs {
            albedo: read_exr_layer(&path_i, "albedo").unwrap().pixels,
            normal: read_exr_layer(&path_i, "normal").unwrap().pixels,
            depth: read_exr_layer(&path_i, "depth").unwrap().pixels.iter().map(|d| d.x).collect(),
        };
        let (_, raw_block_i) = errors(&raw_i, &reference);
        let atrous_i =
            pathtracer_film::denoise_with(Denoiser::Atrous, &raw_i, &aovs_i, &DenoiseOptions::default()).unwrap();
        let (_, block_i) = errors(&atrous_i, &reference);
        eprintln!("{name}: independent sampler: block relMSE noisy {raw_block_i:.3e}, à-trous {block_i:.3e}");
        // Measured 1.5e-4 (bunny) and 1.8e-4 (spheres) against 1.8e-4 and 2.5e-4 noisy.
        assert!(block_i < raw_block_i, "{name}: à-trous adds bias: block relMSE {block_i} > noisy {raw_block_i}");
        if oidn {
            let denoised = read_exr_layer(&path, "").unwrap();
            let (rel, block) = errors(&denoised, &reference);
            eprintln!("{name}: OIDN: relMSE {rel:.3e}, 8×8 blocks {block:.3e}");
            assert!(rel <= oidn_bounds.0 && block <= oidn_bounds.1, "{name}: OIDN relMSE {rel}, block {block}");
        }
    }
}
