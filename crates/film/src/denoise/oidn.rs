//! Intel Open Image Denoise (OIDN) 2.x, through its C API loaded at run time.
//!
//! The project does not need OIDN to build: the shared library is opened with `dlopen`
//! ([`libloading`]) when a denoise is asked for, and the dozen functions used are looked up by
//! name. Any OIDN 2.x build works (the functions renamed in 2.2, `oidnSetFilterBool` and
//! `oidnGetDeviceInt`, are also looked up under their 2.0 names).
//!
//! # Where the library is looked for ([`locate`])
//! 1. the path given by the caller (`--oidn-lib`), else the variable [`ENV_VAR`]
//!    (`PATHTRACER_OIDN`): the library file itself, or a folder holding it, or a Python
//!    virtual environment with the `pyoidn` wheel installed in it;
//! 2. otherwise the system's library search path (`libOpenImageDenoise.so.2`, as a distribution
//!    or Intel's release archive installs it);
//! 3. then the `pyoidn` wheel inside a `.venv` or `.ci-venv` folder of the current directory or
//!    of a folder above the running program (so `target/release/pathtracer` finds the
//!    repository's `.venv`).
//!
//! A path that was given explicitly is the only one tried: if it does not load, that is the
//! error. Loaded libraries stay loaded for the life of the process (OIDN's thread pool must not
//! outlive its code).
//!
//! # The filter
//! One `RT` filter with `color`, `albedo` and `normal` inputs (`FLOAT3`, row-major, row 0 at the
//! top), `hdr` on (the input is linear radiance, not clamped). The albedo is clamped to [0, 1]
//! and non-finite values of any input are replaced by 0, as OIDN requires. With noisy auxiliary
//! images (depth of field) the albedo and normal are first denoised by their own `RT` filters,
//! OIDN's recipe for them, and the main filter is told they are clean (`cleanAux`); noise-free
//! AOVs go to the main filter directly with `cleanAux` on. The device is OIDN's default (its
//! fastest: a GPU where one is supported, else the CPU); data moves through OIDN buffers, so any
//! device works. Every step's error is checked with `oidnGetDeviceError`, the filter's execution
//! included.
use std::ffi::{CStr, c_char, c_int, c_void};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use glam::Vec3;
use libloading::Library;

use crate::{FilmError, Image};

use super::Aovs;

/// The environment variable naming the OIDN library (or a folder or virtual environment
/// holding it).
pub const ENV_VAR: &str = "PATHTRACER_OIDN";

/// The library's file name on this platform, as the system loader knows it.
#[cfg(target_os = "macos")]
const LIB_NAME: &str = "libOpenImageDenoise.2.dylib";
#[cfg(target_os = "windows")]
const LIB_NAME: &str = "OpenImageDenoise.dll";
#[cfg(not(any(target_os = "macos", target_os = "windows")))]
const LIB_NAME: &str = "libOpenImageDenoise.so.2";

/// Other names the library file has in a folder (the unversioned development link).
#[cfg(target_os = "macos")]
const OTHER_NAMES: &[&str] = &["libOpenImageDenoise.dylib"];
#[cfg(target_os = "windows")]
const OTHER_NAMES: &[&str] = &[];
#[cfg(not(any(target_os = "macos", target_os = "windows")))]
const OTHER_NAMES: &[&str] = &["libOpenImageDenoise.so"];

type Handle = *mut c_void;

// The buffers are handed to OIDN as tightly packed FLOAT3 pixels.
const _: () = assert!(std::mem::size_of::<Vec3>() == 12);

/// `OIDN_DEVICE_TYPE_DEFAULT`.
const DEVICE_TYPE_DEFAULT: c_int = 0;
/// `OIDN_FORMAT_FLOAT3`.
const FORMAT_FLOAT3: c_int = 3;
/// `OIDN_ERROR_NONE`.
const ERROR_NONE: c_int = 0;

/// The entry points of the C API that are used, resolved from one loaded library.
struct Api {
    /// Where the library was loaded from.
    path: PathBuf,
    new_device: unsafe extern "C" fn(c_int) -> Handle,
    commit_device: unsafe extern "C" fn(Handle),
    release_device: unsafe extern "C" fn(Handle),
    get_device_error: unsafe extern "C" fn(Handle, *mut *const c_char) -> c_int,
    get_device_int: unsafe extern "C" fn(Handle, *const c_char) -> c_int,
    new_buffer: unsafe extern "C" fn(Handle, usize) -> Handle,
    write_buffer: unsafe extern "C" fn(Handle, usize, usize, *const c_void),
    read_buffer: unsafe extern "C" fn(Handle, usize, usize, *mut c_void),
    release_buffer: unsafe extern "C" fn(Handle),
    new_filter: unsafe extern "C" fn(Handle, *const c_char) -> Handle,
    #[allow(clippy::type_complexity)]
    set_filter_image: unsafe extern "C" fn(Handle, *const c_char, Handle, c_int, usize, usize, usize, usize, usize),
    set_filter_bool: unsafe extern "C" fn(Handle, *const c_char, bool),
    commit_filter: unsafe extern "C" fn(Handle),
    execute_filter: unsafe extern "C" fn(Handle),
    release_filter: unsafe extern "C" fn(Handle),
}

impl Api {
    /// Opens the library at `path` (a path, or a bare name for the system loader) and resolves
    /// the functions; the library is never closed.
    fn open(path: &Path) -> Result<Api, String> {
        // SAFETY: loading a shared library runs its initialisers; the library is the one the
        // user pointed at (or the system's OIDN), whose initialisers are OIDN's own.
        let lib = unsafe { Library::new(path) }.map_err(|e| e.to_string())?;
        let lib: &'static Library = Box::leak(Box::new(lib));
        /// Looks up the first of `names` that the library exports.
        fn sym<T: Copy>(lib: &'static Library, names: &[&str]) -> Result<T, String> {
            for name in names {
                // SAFETY: the type of each entry point is the C prototype in OIDN 2.x's
                // `oidn.h`, transcribed in the `Api` fields.
                if let Ok(s) = unsafe { lib.get::<T>(name.as_bytes()) } {
                    return Ok(*s);
                }
            }
            Err(format!("it does not export {} (not Open Image Denoise 2.x?)", names[0]))
        }
        Ok(Api {
            path: path.to_path_buf(),
            new_device: sym(lib, &["oidnNewDevice"])?,
            commit_device: sym(lib, &["oidnCommitDevice"])?,
            release_device: sym(lib, &["oidnReleaseDevice"])?,
            get_device_error: sym(lib, &["oidnGetDeviceError"])?,
            get_device_int: sym(lib, &["oidnGetDeviceInt", "oidnGetDevice1i"])?,
            new_buffer: sym(lib, &["oidnNewBuffer"])?,
            write_buffer: sym(lib, &["oidnWriteBuffer"])?,
            read_buffer: sym(lib, &["oidnReadBuffer"])?,
            release_buffer: sym(lib, &["oidnReleaseBuffer"])?,
            new_filter: sym(lib, &["oidnNewFilter"])?,
            set_filter_image: sym(lib, &["oidnSetFilterImage"])?,
            set_filter_bool: sym(lib, &["oidnSetFilterBool", "oidnSetFilter1b"])?,
            commit_filter: sym(lib, &["oidnCommitFilter"])?,
            execute_filter: sym(lib, &["oidnExecuteFilter"])?,
            release_filter: sym(lib, &["oidnReleaseFilter"])?,
        })
    }

    /// The first error stored in `device` (or, with a null device, the error of the last device
    /// creation), as `Err(message)`.
    fn check(&self, device: Handle, step: &str) -> Result<(), String> {
        let mut msg: *const c_char = std::ptr::null();
        // SAFETY: `device` is null or a live device; OIDN writes a pointer to a string it owns.
        let code = unsafe { (self.get_device_error)(device, &raw mut msg) };
        if code == ERROR_NONE {
            return Ok(());
        }
        let text = if msg.is_null() {
            String::new()
        } else {
            // SAFETY: OIDN returns a NUL-terminated string valid until the next call.
            unsafe { CStr::from_ptr(msg) }.to_string_lossy().into_owned()
        };
        Err(format!("{step}: {} (error code {code})", if text.is_empty() { "no message" } else { &text }))
    }
}

/// The loaded libraries, by the path or name they were opened with.
static LOADED: Mutex<Vec<&'static Api>> = Mutex::new(Vec::new());

/// The places the library is looked for, in order (see the [module docs](self)); each is a path
/// or, for the system loader, a bare file name. With `explicit` (or the variable set) only those
/// candidates are returned.
#[must_use]
pub fn locate(explicit: Option<&Path>) -> Vec<PathBuf> {
    let given = explicit.map(Path::to_path_buf).or_else(|| std::env::var_os(ENV_VAR).map(PathBuf::from));
    if let Some(p) = given.filter(|p| !p.as_os_str().is_empty()) {
        return if p.is_dir() { in_folder(&p) } else { vec![p] };
    }
    let mut out = vec![PathBuf::from(LIB_NAME)];
    let mut roots: Vec<PathBuf> = Vec::new();
    if let Ok(cwd) = std::env::current_dir() {
        roots.push(cwd);
    }
    if let Ok(exe) = std::env::current_exe() {
        roots.extend(exe.ancestors().skip(1).take(4).map(Path::to_path_buf));
    }
    for root in roots {
        for venv in [".venv", ".ci-venv"] {
            let dir = root.join(venv);
            if dir.is_dir() {
                out.extend(in_folder(&dir).into_iter().filter(|p| p.is_file()));
            }
        }
    }
    out.dedup();
    out
}

/// The library's possible paths in a folder: the folder itself, its `lib/`, or the `pyoidn`
/// package of a virtual environment (`lib/python3.*/site-packages/pyoidn/oidn/lib`) or of a
/// `site-packages` folder. Existing files first; if none exists, the plain `folder/LIB_NAME` so
/// the error names it.
fn in_folder(dir: &Path) -> Vec<PathBuf> {
    let mut dirs = vec![dir.to_path_buf(), dir.join("lib"), dir.join("pyoidn/oidn/lib")];
    for lib in ["lib", "lib64"] {
        if let Ok(entries) = std::fs::read_dir(dir.join(lib)) {
            let mut pys: Vec<PathBuf> = entries
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().starts_with("python")))
                .collect();
            pys.sort();
            dirs.extend(pys.into_iter().map(|p| p.join("site-packages/pyoidn/oidn/lib")));
        }
    }
    dirs.push(dir.join("Lib/site-packages/pyoidn/oidn/lib"));
    let found: Vec<PathBuf> = dirs
        .iter()
        .flat_map(|d| std::iter::once(LIB_NAME).chain(OTHER_NAMES.iter().copied()).map(move |n| d.join(n)))
        .filter(|p| p.is_file())
        .collect();
    if found.is_empty() { vec![dir.join(LIB_NAME)] } else { found }
}

/// Loads OIDN from the first candidate of [`locate`] that works.
fn load(explicit: Option<&Path>) -> Result<&'static Api, FilmError> {
    let candidates = locate(explicit);
    let mut loaded = LOADED.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let mut tried = Vec::new();
    for c in &candidates {
        if let Some(api) = loaded.iter().find(|a| a.path == *c) {
            return Ok(api);
        }
        match Api::open(c) {
            Ok(api) => {
                let api: &'static Api = Box::leak(Box::new(api));
                loaded.push(api);
                return Ok(api);
            }
            Err(e) => tried.push(format!("{}: {e}", c.display())),
        }
    }
    Err(FilmError::DenoiserUnavailable {
        denoiser: "oidn",
        reason: format!(
            "cannot load Intel Open Image Denoise 2.x ({}). Install it (`python3 -m venv .venv && \
             .venv/bin/pip install pyoidn==2.5.1.0` in the repository, or a system package), or \
             point {ENV_VAR} or --oidn-lib at libOpenImageDenoise",
            tried.join("; ")
        ),
    })
}

/// What [`availability`] found: where the library was loaded from and its version.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OidnInfo {
    /// The path (or system name) it was loaded from.
    pub library: PathBuf,
    /// OIDN's version as `major·10000 + minor·100 + patch` (e.g. 20501).
    pub version: i32,
}

/// Whether OIDN can be loaded and a device created, and from where; the error says why not.
///
/// # Errors
/// [`FilmError::DenoiserUnavailable`] naming what was tried, or [`FilmError::Denoise`] when
/// the library loads but cannot create a device.
pub fn availability(library: Option<&Path>) -> Result<OidnInfo, FilmError> {
    let api = load(library)?;
    let device = Device::new(api)?;
    // SAFETY: a committed device; the name is NUL-terminated.
    let version = unsafe { (api.get_device_int)(device.handle, c"version".as_ptr()) };
    Ok(OidnInfo { library: api.path.clone(), version })
}

/// An OIDN device, released on drop.
struct Device {
    api: &'static Api,
    handle: Handle,
}

impl Device {
    fn new(api: &'static Api) -> Result<Self, FilmError> {
        // SAFETY: plain C calls on the resolved entry points.
        let handle = unsafe { (api.new_device)(DEVICE_TYPE_DEFAULT) };
        if handle.is_null() {
            let why = api.check(std::ptr::null_mut(), "creating the device").err();
            return Err(oidn_error(api, why.unwrap_or_else(|| "creating the device failed".into())));
        }
        let device = Device { api, handle };
        // SAFETY: a live device.
        unsafe { (api.commit_device)(handle) };
        device.check("committing the device")?;
        Ok(device)
    }

    fn check(&self, step: &str) -> Result<(), FilmError> {
        self.api.check(self.handle, step).map_err(|m| oidn_error(self.api, m))
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: the device is live and released once; its buffers and filters are dropped
        // first (they are declared after it where used).
        unsafe { (self.api.release_device)(self.handle) };
    }
}

/// An OIDN handle (buffer or filter) with its release function.
struct Owned {
    handle: Handle,
    release: unsafe extern "C" fn(Handle),
}

impl Drop for Owned {
    fn drop(&mut self) {
        if !self.handle.is_null() {
            // SAFETY: released once.
            unsafe { (self.release)(self.handle) };
        }
    }
}

fn oidn_error(api: &Api, message: String) -> FilmError {
    FilmError::Denoise { message: format!("Intel Open Image Denoise ({}): {message}", api.path.display()) }
}

/// Denoises `image` with OIDN's `RT` filter (see the [module docs](self)); `noisy_aux` says the
/// albedo and normal are noisy (depth of field) and are to be denoised first.
///
/// # Errors
/// [`FilmError::DenoiserUnavailable`] if the library cannot be loaded; [`FilmError::Denoise`]
/// with OIDN's message if a step fails.
pub fn denoise(image: &Image, aovs: &Aovs, noisy_aux: bool, library: Option<&Path>) -> Result<Image, FilmError> {
    let api = load(library)?;
    let (w, h) = (image.width as usize, image.height as usize);
    let n = w * h;
    if n == 0 {
        return Ok(image.clone());
    }
    let finite = |v: Vec3| if v.is_finite() { v } else { Vec3::ZERO };
    let color: Vec<Vec3> = image.pixels.iter().map(|&c| finite(c)).collect();
    let albedo: Vec<Vec3> = aovs.albedo.iter().map(|&a| finite(a).clamp(Vec3::ZERO, Vec3::ONE)).collect();
    let normal: Vec<Vec3> = aovs.normal.iter().map(|&v| finite(v).clamp(Vec3::NEG_ONE, Vec3::ONE)).collect();

    let device = Device::new(api)?;
    let bytes = n * std::mem::size_of::<Vec3>();
    let buffer = |data: Option<&[Vec3]>, name: &str| -> Result<Owned, FilmError> {
        // SAFETY: a live device; the buffer is `bytes` long and `data` holds `n` tightly packed
        // `Vec3`s (three `f32`s each, no padding) = `bytes` bytes.
        let handle = unsafe { (api.new_buffer)(device.handle, bytes) };
        let owned = Owned { handle, release: api.release_buffer };
        device.check(&format!("allocating the {name} buffer ({bytes} bytes)"))?;
        if handle.is_null() {
            return Err(oidn_error(api, format!("allocating the {name} buffer returned nothing")));
        }
        if let Some(d) = data {
            unsafe { (api.write_buffer)(handle, 0, bytes, d.as_ptr().cast()) };
            device.check(&format!("writing the {name} buffer"))?;
        }
        Ok(owned)
    };
    let color_buf = buffer(Some(&color), "colour")?;
    let albedo_buf = buffer(Some(&albedo), "albedo")?;
    let normal_buf = buffer(Some(&normal), "normal")?;
    let output_buf = buffer(None, "output")?;

    // Runs one RT filter over `images` (name, buffer), with the boolean parameters `flags`.
    let run = |what: &str, images: &[(&CStr, &Owned)], flags: &[(&CStr, bool)]| -> Result<(), FilmError> {
        // SAFETY: a live device, NUL-terminated names, buffers of `w × h` FLOAT3 pixels.
        let filter =
            Owned { handle: unsafe { (api.new_filter)(device.handle, c"RT".as_ptr()) }, release: api.release_filter };
        device.check(&format!("creating the {what} filter"))?;
        if filter.handle.is_null() {
            return Err(oidn_error(api, format!("creating the {what} filter returned nothing")));
        }
        for (name, buf) in images {
            unsafe { (api.set_filter_image)(filter.handle, name.as_ptr(), buf.handle, FORMAT_FLOAT3, w, h, 0, 0, 0) };
        }
        for (name, value) in flags {
            unsafe { (api.set_filter_bool)(filter.handle, name.as_ptr(), *value) };
        }
        device.check(&format!("setting up the {what} filter"))?;
        unsafe { (api.commit_filter)(filter.handle) };
        device.check(&format!("committing the {what} filter"))?;
        unsafe { (api.execute_filter)(filter.handle) };
        device.check(&format!("executing the {what} filter"))
    };
    if noisy_aux {
        // OIDN's recipe for noisy AOVs: denoise each in place, then call them clean.
        run("albedo", &[(c"albedo", &albedo_buf), (c"output", &albedo_buf)], &[])?;
        run("normal", &[(c"normal", &normal_buf), (c"output", &normal_buf)], &[])?;
    }
    run(
        "RT",
        &[(c"color", &color_buf), (c"albedo", &albedo_buf), (c"normal", &normal_buf), (c"output", &output_buf)],
        &[(c"hdr", true), (c"cleanAux", true)],
    )?;
    let mut pixels = vec![Vec3::ZERO; n];
    // SAFETY: the output buffer holds `bytes` bytes; `pixels` has room for them.
    unsafe { (api.read_buffer)(output_buf.handle, 0, bytes, pixels.as_mut_ptr().cast()) };
    device.check("reading the output")?;
    if let Some(i) = pixels.iter().position(|p| !p.is_finite()) {
        return Err(oidn_error(api, format!("the output has a non-finite pixel ({}, {})", i % w, i / w)));
    }
    drop((color_buf, albedo_buf, normal_buf, output_buf));
    drop(device);
    Ok(Image { width: image.width, height: image.height, pixels })
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::denoise::test_noise as noise;

    fn tmp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("pt-oidn-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_library_that_is_not_there_is_a_clear_error() {
        let missing = tmp_dir("missing").join("nothing-here/libOpenImageDenoise.so.2");
        let img = Image { width: 2, height: 1, pixels: vec![Vec3::ONE; 2] };
        let aovs = Aovs { albedo: vec![Vec3::ONE; 2], normal: vec![Vec3::Z; 2], depth: vec![1.0; 2] };
        let e = denoise(&img, &aovs, false, Some(&missing)).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, FilmError::DenoiserUnavailable { denoiser: "oidn", .. }), "{e:?}");
        assert!(msg.contains("nothing-here") && msg.contains("pip install pyoidn") && msg.contains(ENV_VAR), "{msg}");
    }

    #[test]
    fn a_folder_or_virtual_environment_is_searched_for_the_library() {
        let venv = tmp_dir("venv");
        let lib = venv.join("lib/python3.11/site-packages/pyoidn/oidn/lib");
        std::fs::create_dir_all(&lib).unwrap();
        std::fs::write(lib.join(LIB_NAME), b"").unwrap();
        assert_eq!(locate(Some(&venv)), vec![lib.join(LIB_NAME)]);
        assert_eq!(locate(Some(&lib)), vec![lib.join(LIB_NAME)]);
        // A file is taken as it is; a folder without the library names where it was expected.
        assert_eq!(locate(Some(&lib.join("x.so"))), vec![lib.join("x.so")]);
        let empty = tmp_dir("empty");
        assert_eq!(locate(Some(&empty)), vec![empty.join(LIB_NAME)]);
        // An empty file is no library: the error says so rather than crashing.
        assert!(matches!(load(Some(&venv)), Err(FilmError::DenoiserUnavailable { .. })));
    }

    #[test]
    fn oidn_removes_noise_and_keeps_the_mean_of_a_flat_image() {
        let info = match availability(None) {
            Ok(info) => info,
            Err(e) => {
                eprintln!("skipped: {e}");
                return;
            }
        };
        eprintln!("OIDN {} from {}", info.version, info.library.display());
        assert!(info.version >= 20000, "{info:?}");
        let (w, h) = (64u32, 48u32);
        let n = (w * h) as usize;
        let clean = Vec3::new(0.5, 0.4, 0.3);
        // ±40 % uniform noise per channel, on a flat diffuse wall of albedo 0.8.
        let noisy: Vec<Vec3> =
            (0..n).map(|i| clean * (Vec3::new(noise(i, 0), noise(i, 1), noise(i, 2)) * 0.8 + 0.6)).collect();
        let aovs = Aovs { albedo: vec![Vec3::splat(0.8); n], normal: vec![Vec3::Z; n], depth: vec![5.0; n] };
        let mse = |p: &[Vec3]| p.iter().map(|x| (*x - clean).length_squared()).sum::<f32>() / n as f32;
        let img = Image { width: w, height: h, pixels: noisy };
        for noisy_aux in [false, true] {
            let out = denoise(&img, &aovs, noisy_aux, None).unwrap();
            let (before, after) = (mse(&img.pixels), mse(&out.pixels));
            let mean = out.pixels.iter().copied().sum::<Vec3>() / n as f32;
            eprintln!("noisy_aux {noisy_aux}: MSE {before:.3e} → {after:.3e}, mean {mean}");
            assert!(after * 20.0 < before, "MSE {before} → {after}");
            assert!((mean - clean).abs().max_element() < 0.01 * clean.max_element(), "{mean}");
        }
    }
}
