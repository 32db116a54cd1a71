//! The accumulation state of a render: what it takes to show, continue or merge it.
//!
//! A [`FilmState`] holds, per pixel, the sum of the radiance samples (in `f64`), their count,
//! and the sums of their luminance and squared luminance (the statistics of CS184's adaptive
//! sampling, and a pixel's standard error); optionally per-bounce sums and first-hit AOV sums.
//! Its [`FilmMeta`] records the job the samples belong to (a canonical list of the settings
//! that change the estimate, the scene's content hash) and the sample indices taken.
//!
//! # Sample indices
//! Every pixel takes the samples of its sample indices in order. A film covers the sorted,
//! disjoint ranges [`FilmMeta::ranges`]; every pixel of the rendered region holds all samples
//! of every range but the last, and of the last range its first `count − (earlier ranges'
//! lengths)` (fewer than all when the render was interrupted or adaptive sampling stopped the
//! pixel). So [`FilmState::next_index`] is where a pixel continues, and a film is *complete*
//! when every pixel of the region holds every sample of its ranges.
//!
//! # File form
//! [`write_film_exr`](FilmState::write_exr) writes one OpenEXR part: `R`, `G`, `B` the image
//! to show (the plain mean unless the caller passes a processed image, in which case the
//! mean is kept as `raw.R`, `raw.G`, `raw.B`), `film.count` (u32 samples per pixel),
//! `film.lum`, `film.lum2` (the luminance sums, each as an f32 pair `X`/`X_lo` whose sum keeps
//! 48 bits), `bounceK.*` layers, `albedo.*`/`normal.*`/`depth.*` AOV means, and the header
//! attribute `pathtracer.film` (`key=value` lines: `scene`, `samples`, `region`, and `job.NAME`
//! for each setting of the job). Reading it back ([`FilmState::read_exr`]) reconstructs the sums as
//! mean × count, which is exact to f32 rounding (relative 6e-8).
use crate::{Aovs, FilmError, Image};
use glam::{DVec3, Vec3};
use std::collections::BTreeMap;
use std::path::Path;

/// One pixel's accumulated samples.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PixelState {
    /// Σ radiance of the samples.
    pub sum: DVec3,
    /// Σ luminance of the samples.
    pub lum_sum: f64,
    /// Σ luminance² of the samples.
    pub lum_sq_sum: f64,
    /// Samples taken.
    pub count: u32,
}

impl PixelState {
    /// Adds one radiance sample with its luminance.
    #[inline]
    pub fn add(&mut self, l: Vec3, lum: f32) {
        self.sum += l.as_dvec3();
        let v = f64::from(lum);
        self.lum_sum += v;
        self.lum_sq_sum += v * v;
        self.count += 1;
    }

    /// The mean radiance (black without samples).
    #[must_use]
    pub fn mean(&self) -> Vec3 {
        if self.count == 0 { Vec3::ZERO } else { (self.sum / f64::from(self.count)).as_vec3() }
    }

    /// The standard error of the mean luminance, σ/√n (0 with fewer than two samples).
    #[must_use]
    pub fn std_error(&self) -> f64 {
        if self.count < 2 {
            return 0.0;
        }
        let n = f64::from(self.count);
        ((self.lum_sq_sum - self.lum_sum * self.lum_sum / n) / (n - 1.0)).max(0.0).sqrt() / n.sqrt()
    }
}

/// First-hit auxiliary sums of one pixel.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AovPixel {
    /// Σ albedo over the samples (0 for a sample that hit nothing).
    pub albedo: DVec3,
    /// Σ shading normal over the samples that hit.
    pub normal: DVec3,
    /// Σ hit distance over the samples that hit.
    pub depth: f64,
    /// Samples that hit something.
    pub hits: u32,
}

/// What a film belongs to and which samples it holds.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FilmMeta {
    /// The settings that change the estimate, by name (integrator, depth, seed, camera, …).
    /// Two films can be merged only if these are equal.
    pub job: BTreeMap<String, String>,
    /// A content hash of the scene (and the files it reads).
    pub scene_hash: String,
    /// Sorted, disjoint sample-index ranges `[start, end)`.
    pub ranges: Vec<(u32, u32)>,
    /// The pixels that take samples: x, y, width, height.
    pub region: [u32; 4],
}

impl FilmMeta {
    /// The samples per pixel of all ranges.
    #[must_use]
    pub fn total_samples(&self) -> u64 {
        self.ranges.iter().map(|&(a, b)| u64::from(b - a)).sum()
    }

    /// `"0..16, 32..48"`.
    #[must_use]
    pub fn ranges_text(&self) -> String {
        self.ranges.iter().map(|(a, b)| format!("{a}..{b}")).collect::<Vec<_>>().join(", ")
    }
}

/// Everything a render accumulated. See the [module docs](self).
#[derive(Clone, Debug)]
pub struct FilmState {
    width: u32,
    height: u32,
    /// Row-major pixels.
    pub pixels: Vec<PixelState>,
    /// Per-bounce radiance sums: `bounce_layers` values per pixel, row-major (empty when off).
    pub bounces: Vec<DVec3>,
    /// Bounce layers per pixel (0: none).
    pub bounce_layers: usize,
    /// First-hit AOV sums per pixel (empty when off).
    pub aovs: Vec<AovPixel>,
    /// The job and the sample ranges.
    pub meta: FilmMeta,
}

/// Why two films cannot be merged, or a film file cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MergeError {
    /// The films differ in size or region.
    #[error("the films differ in size or rendered region ({0} vs {1})")]
    Size(String, String),
    /// The films belong to different scenes.
    #[error("the films are of different scenes (content hashes {0} and {1})")]
    Scene(String, String),
    /// The films were rendered with different settings.
    #[error("the films were rendered with different settings: {0}")]
    Settings(String),
    /// The sample ranges overlap.
    #[error("the sample ranges overlap ({0} and {1})")]
    Overlap(String, String),
    /// A film does not hold every sample of its ranges.
    #[error("a film is incomplete (its pixels hold {min}..{max} of its {total} samples; resume it first)")]
    Incomplete {
        /// Fewest samples of a pixel.
        min: u32,
        /// Most samples of a pixel.
        max: u32,
        /// Samples its ranges name.
        total: u64,
    },
}

impl FilmState {
    /// An empty film for `region` (x, y, w, h) of a `width × height` image.
    #[must_use]
    pub fn new(width: u32, height: u32, region: [u32; 4], bounce_layers: usize, aovs: bool) -> Self {
        let n = width as usize * height as usize;
        Self {
            width,
            height,
            pixels: vec![PixelState::default(); n],
            bounces: vec![DVec3::ZERO; n * bounce_layers],
            bounce_layers,
            aovs: if aovs { vec![AovPixel::default(); n] } else { Vec::new() },
            meta: FilmMeta { region, ..FilmMeta::default() },
        }
    }

    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Index of pixel (x, y).
    #[inline]
    #[must_use]
    pub fn index(&self, x: u32, y: u32) -> usize {
        y as usize * self.width as usize + x as usize
    }

    /// Pixel indices of the region, row by row.
    pub fn region_pixels(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        let [x0, y0, w, h] = self.meta.region;
        (y0..y0 + h).flat_map(move |y| (x0..x0 + w).map(move |x| (x, y)))
    }

    /// Fewest and most samples of a pixel in the region.
    #[must_use]
    pub fn count_range(&self) -> (u32, u32) {
        self.region_pixels()
            .map(|(x, y)| self.pixels[self.index(x, y)].count)
            .fold((u32::MAX, 0), |(lo, hi), c| (lo.min(c), hi.max(c)))
    }

    /// Whether every pixel of the region holds every sample of the ranges.
    #[must_use]
    pub fn is_complete(&self) -> bool {
        let total = self.meta.total_samples();
        self.region_pixels().all(|(x, y)| u64::from(self.pixels[self.index(x, y)].count) == total)
    }

    /// The sample index at which pixel `i` continues (see the module docs).
    #[must_use]
    pub fn next_index(&self, i: usize) -> u32 {
        let Some(&(last_start, _)) = self.meta.ranges.last() else { return 0 };
        let before: u64 = self.meta.ranges[..self.meta.ranges.len() - 1].iter().map(|&(a, b)| u64::from(b - a)).sum();
        last_start + (u64::from(self.pixels[i].count).saturating_sub(before)) as u32
    }

    /// Starts (or extends) the last range so that pixels may take samples up to index `end`:
    /// a film without ranges gets `[start, end)`; otherwise the last range's end becomes `end`.
    ///
    /// # Panics
    /// If `end` is below the start of the last range.
    pub fn open_range(&mut self, start: u32, end: u32) {
        match self.meta.ranges.last_mut() {
            Some(last) => {
                assert!(end >= last.0, "a range cannot end before it starts");
                last.1 = last.1.max(end);
            }
            None => self.meta.ranges.push((start, end.max(start))),
        }
    }

    /// The mean image.
    #[must_use]
    pub fn image(&self) -> Image {
        Image { width: self.width, height: self.height, pixels: self.pixels.iter().map(PixelState::mean).collect() }
    }

    /// The mean of bounce layer `k`.
    #[must_use]
    pub fn bounce_image(&self, k: usize) -> Image {
        let n = self.bounce_layers;
        let pixels = self
            .pixels
            .iter()
            .enumerate()
            .map(
                |(i, p)| {
                    if p.count == 0 { Vec3::ZERO } else { (self.bounces[i * n + k] / f64::from(p.count)).as_vec3() }
                },
            )
            .collect();
        Image { width: self.width, height: self.height, pixels }
    }

    /// The AOVs of the sums (mean albedo, unit normal, mean depth — infinite where nothing was
    /// hit), when the film has AOVs.
    #[must_use]
    pub fn aov_means(&self) -> Option<Aovs> {
        if self.aovs.is_empty() {
            return None;
        }
        let each = |f: &dyn Fn(&PixelState, &AovPixel) -> Vec3| -> Vec<Vec3> {
            self.pixels.iter().zip(&self.aovs).map(|(p, a)| f(p, a)).collect()
        };
        Some(Aovs {
            albedo: each(&|p, a| if p.count == 0 { Vec3::ZERO } else { (a.albedo / f64::from(p.count)).as_vec3() }),
            normal: each(&|_, a| a.normal.as_vec3().normalize_or_zero()),
            depth: self
                .aovs
                .iter()
                .map(|a| if a.hits == 0 { f32::INFINITY } else { (a.depth / f64::from(a.hits)) as f32 })
                .collect(),
        })
    }

    /// Per-pixel sample counts, row-major.
    #[must_use]
    pub fn counts(&self) -> Vec<u32> {
        self.pixels.iter().map(|p| p.count).collect()
    }

    /// The film of the `w × h` pixels whose top-left pixel is (x, y), as a film of that size
    /// whose region is all of it (pixels outside the region keep no samples). The job gets the
    /// setting `crop` so that a cropped film merges only with films cropped the same way.
    ///
    /// # Panics
    /// If the rectangle is not inside the film.
    #[must_use]
    pub fn crop(&self, x: u32, y: u32, w: u32, h: u32) -> FilmState {
        assert!(x + w <= self.width && y + h <= self.height, "crop outside the film");
        let mut out = FilmState::new(w, h, [0, 0, w, h], self.bounce_layers, !self.aovs.is_empty());
        out.meta = FilmMeta { region: [0, 0, w, h], ..self.meta.clone() };
        out.meta.job.insert("crop".into(), format!("{x} {y} {w} {h}"));
        let n = self.bounce_layers;
        for yy in 0..h {
            for xx in 0..w {
                let (i, j) = (self.index(x + xx, y + yy), out.index(xx, yy));
                out.pixels[j] = self.pixels[i];
                out.bounces[j * n..(j + 1) * n].copy_from_slice(&self.bounces[i * n..(i + 1) * n]);
                if !self.aovs.is_empty() {
                    out.aovs[j] = self.aovs[i];
                }
            }
        }
        out
    }

    /// Adds the samples of `other` (another part of the same job with disjoint sample ranges).
    /// Both films must be complete. Bounce layers and AOVs are kept only if both have them.
    ///
    /// # Errors
    /// See [`MergeError`].
    pub fn merge(&mut self, other: &FilmState) -> Result<(), MergeError> {
        let size = |f: &FilmState| format!("{}×{} region {:?}", f.width, f.height, f.meta.region);
        if (self.width, self.height, self.meta.region) != (other.width, other.height, other.meta.region) {
            return Err(MergeError::Size(size(self), size(other)));
        }
        if self.meta.scene_hash != other.meta.scene_hash {
            return Err(MergeError::Scene(self.meta.scene_hash.clone(), other.meta.scene_hash.clone()));
        }
        let diff = job_differences(&self.meta.job, &other.meta.job);
        if !diff.is_empty() {
            return Err(MergeError::Settings(diff));
        }
        for f in [&*self, other] {
            if !f.is_complete() {
                let (min, max) = f.count_range();
                return Err(MergeError::Incomplete { min, max, total: f.meta.total_samples() });
            }
        }
        for &(a, b) in &self.meta.ranges {
            for &(c, d) in &other.meta.ranges {
                if a < d && c < b {
                    return Err(MergeError::Overlap(self.meta.ranges_text(), other.meta.ranges_text()));
                }
            }
        }
        for (p, q) in self.pixels.iter_mut().zip(&other.pixels) {
            p.sum += q.sum;
            p.lum_sum += q.lum_sum;
            p.lum_sq_sum += q.lum_sq_sum;
            p.count += q.count;
        }
        if self.bounce_layers == other.bounce_layers {
            self.bounces.iter_mut().zip(&other.bounces).for_each(|(a, b)| *a += *b);
        } else {
            self.bounces.clear();
            self.bounce_layers = 0;
        }
        if other.aovs.is_empty() {
            self.aovs.clear();
        }
        for (a, b) in self.aovs.iter_mut().zip(&other.aovs) {
            a.albedo += b.albedo;
            a.normal += b.normal;
            a.depth += b.depth;
            a.hits += b.hits;
        }
        let mut ranges: Vec<(u32, u32)> = self.meta.ranges.iter().chain(&other.meta.ranges).copied().collect();
        ranges.sort_unstable();
        let mut merged: Vec<(u32, u32)> = Vec::new();
        for r in ranges {
            match merged.last_mut() {
                Some(last) if last.1 == r.0 => last.1 = r.1,
                _ => merged.push(r),
            }
        }
        self.meta.ranges = merged;
        Ok(())
    }
}

/// The settings in which two job descriptions differ, as `name (a vs b)`, comma-separated;
/// empty when they agree.
#[must_use]
pub fn job_differences(a: &BTreeMap<String, String>, b: &BTreeMap<String, String>) -> String {
    let none = String::from("unset");
    let mut out = Vec::new();
    for key in a.keys().chain(b.keys().filter(|k| !a.contains_key(*k))) {
        let (x, y) = (a.get(key).unwrap_or(&none), b.get(key).unwrap_or(&none));
        if x != y {
            out.push(format!("{key} ({x} vs {y})"));
        }
    }
    out.join(", ")
}

/// The header attribute that holds the film's [`FilmMeta`] as `key=value` lines.
const ATTR_STATE: &str = "pathtracer.film";

/// Text safe for an EXR attribute (Latin-1): anything else is written as `\u{…}`.
fn exr_text(s: &str) -> exr::meta::attribute::Text {
    let escaped: String =
        s.chars().map(|c| if (c as u32) < 256 { c.to_string() } else { format!("\\u{{{:x}}}", c as u32) }).collect();
    exr::meta::attribute::Text::new_or_panic(escaped)
}

impl FilmState {
    /// Writes the film to `path` as an OpenEXR file with its state (see the module docs):
    /// the mean, the bounce layers and the AOVs it has. `shown` replaces the mean in `R`, `G`,
    /// `B` (a denoised or post-processed image); the mean is then kept as the `raw` layer.
    /// `extra` adds named RGB layers of the film's size. Written atomically: to a temporary file beside
    /// `path`, then renamed.
    ///
    /// # Errors
    /// See [`FilmError`].
    pub fn write_exr(&self, path: &Path, shown: Option<&Image>, extra: &[(&str, &Image)]) -> Result<(), FilmError> {
        use exr::prelude::{
            AnyChannel, AnyChannels, AttributeValue, FlatSamples, Layer, LayerAttributes, WritableImage,
        };
        let (w, h) = (self.width as usize, self.height as usize);
        let mean = self.image();
        let mut channels: Vec<AnyChannel<FlatSamples>> = Vec::new();
        let mut rgb = |name: &str, img: &Image| {
            assert_eq!((img.width as usize, img.height as usize), (w, h), "EXR layers must have one size");
            for (k, c) in ["R", "G", "B"].iter().enumerate() {
                let full = if name.is_empty() { (*c).to_string() } else { format!("{name}.{c}") };
                channels
                    .push(AnyChannel::new(full.as_str(), FlatSamples::F32(img.pixels.iter().map(|p| p[k]).collect())));
            }
        };
        match shown {
            Some(img) => {
                rgb("", img);
                rgb("raw", &mean);
            }
            None => rgb("", &mean),
        }
        for k in 0..self.bounce_layers {
            rgb(&format!("bounce{k}"), &self.bounce_image(k));
        }
        if let Some([albedo, normal, depth]) = self.aov_means().map(|a| a.images(self.width, self.height)) {
            rgb("albedo", &albedo);
            rgb("normal", &normal);
            rgb("depth", &depth);
        }
        for (name, img) in extra {
            rgb(name, img);
        }
        channels.push(AnyChannel::new("film.count", FlatSamples::U32(self.counts())));
        for (name, get) in [("film.lum", 0usize), ("film.lum2", 1)] {
            let v = |p: &PixelState| if get == 0 { p.lum_sum } else { p.lum_sq_sum };
            let hi: Vec<f32> = self.pixels.iter().map(|p| v(p) as f32).collect();
            let lo: Vec<f32> = self.pixels.iter().zip(&hi).map(|(p, &h)| (v(p) - f64::from(h)) as f32).collect();
            channels.push(AnyChannel::new(format!("{name}.X").as_str(), FlatSamples::F32(hi)));
            channels.push(AnyChannel::new(format!("{name}.X_lo").as_str(), FlatSamples::F32(lo)));
        }
        // One text attribute (the header's other attributes are written in hash order, so
        // several would make the bytes of equal films differ).
        let [rx, ry, rw, rh] = self.meta.region;
        let mut state = format!(
            "scene={}\nsamples={}\nregion={rx} {ry} {rw} {rh}\n",
            self.meta.scene_hash,
            self.meta.ranges_text()
        );
        for (k, v) in &self.meta.job {
            state.push_str(&format!("job.{k}={v}\n"));
        }
        let mut attrs = LayerAttributes::default();
        attrs.other.insert(exr_text(ATTR_STATE), AttributeValue::Text(exr_text(&state)));
        let layer = Layer::new((w, h), attrs, crate::output::EXR_ENCODING, AnyChannels::sort(channels.into()));
        let tmp = path.with_file_name(format!(
            ".{}.{}.tmp",
            path.file_name().map_or_else(|| "film".into(), |n| n.to_string_lossy().into_owned()),
            std::process::id()
        ));
        let io = |source| FilmError::Io { path: path.to_path_buf(), source };
        let result = exr::image::Image::from_layer(layer).write().to_file(&tmp).map_err(|e| match e {
            exr::error::Error::Io(source) => io(source),
            other => FilmError::Encode { path: path.to_path_buf(), message: other.to_string() },
        });
        if let Err(e) = result {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            io(e)
        })
    }

    /// Reads a film written by [`FilmState::write_exr`].
    ///
    /// # Errors
    /// [`FilmError::Read`] if the file cannot be read as OpenEXR, [`FilmError::NoFilmState`] if
    /// it lacks the film state (an EXR from another program, or a damaged one).
    pub fn read_exr(path: &Path) -> Result<FilmState, FilmError> {
        use exr::prelude::{AttributeValue, FlatSamples, read_all_flat_layers_from_file};
        let read_err = |message: String| FilmError::Read { path: path.to_path_buf(), message };
        let missing = |what: &str| FilmError::NoFilmState { path: path.to_path_buf(), missing: what.to_string() };
        let img = read_all_flat_layers_from_file(path).map_err(|e| match e {
            exr::error::Error::Io(source) => FilmError::Io { path: path.to_path_buf(), source },
            other => read_err(other.to_string()),
        })?;
        let layer = img.layer_data.first().ok_or_else(|| missing("an image layer"))?;
        let text = match layer.attributes.other.get(&exr_text(ATTR_STATE)) {
            Some(AttributeValue::Text(t)) => t.to_string(),
            _ => return Err(missing(&format!("the '{ATTR_STATE}' header attribute"))),
        };
        let mut fields: BTreeMap<&str, &str> = BTreeMap::new();
        let mut job = BTreeMap::new();
        for (k, v) in text.lines().filter_map(|l| l.split_once('=')) {
            match k.strip_prefix("job.") {
                Some(name) => {
                    job.insert(name.to_string(), v.to_string());
                }
                None => {
                    fields.insert(k, v);
                }
            }
        }
        let field =
            |name: &str| fields.get(name).copied().ok_or_else(|| missing(&format!("'{name}' in '{ATTR_STATE}'")));
        let scene_hash = field("scene")?.to_string();
        let bad = |what: &str, v: &str| read_err(format!("bad {what} '{v}' in the film state"));
        let samples = field("samples")?;
        let mut ranges = Vec::new();
        for part in samples.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (a, b) = part.split_once("..").ok_or_else(|| bad("sample range", part))?;
            let (a, b) = (a.parse::<u32>(), b.parse::<u32>());
            match (a, b) {
                (Ok(a), Ok(b)) if a <= b => ranges.push((a, b)),
                _ => return Err(bad("sample range", part)),
            }
        }
        let region_text = field("region")?;
        let region: Vec<u32> = region_text.split_whitespace().filter_map(|v| v.parse().ok()).collect();
        let (w, h) = (layer.size.width(), layer.size.height());
        let region: [u32; 4] = region.try_into().map_err(|_| bad("region", region_text))?;
        if u64::from(region[0]) + u64::from(region[2]) > w as u64
            || u64::from(region[1]) + u64::from(region[3]) > h as u64
        {
            return Err(bad("region", region_text));
        }
        let channel = |name: &str| layer.channel_data.list.iter().find(|c| c.name.to_string() == name);
        let f32s = |name: &str| -> Result<Vec<f32>, FilmError> {
            match channel(name).map(|c| &c.sample_data) {
                Some(FlatSamples::F32(v)) => Ok(v.clone()),
                Some(FlatSamples::F16(v)) => Ok(v.iter().map(|x| x.to_f32()).collect()),
                Some(FlatSamples::U32(v)) => Ok(v.iter().map(|&x| x as f32).collect()),
                None => Err(missing(&format!("the channel '{name}'"))),
            }
        };
        let rgb = |name: &str| -> Result<Vec<Vec3>, FilmError> {
            let pre = if name.is_empty() { String::new() } else { format!("{name}.") };
            let (r, g, b) = (f32s(&format!("{pre}R"))?, f32s(&format!("{pre}G"))?, f32s(&format!("{pre}B"))?);
            Ok(r.iter().zip(&g).zip(&b).map(|((&r, &g), &b)| Vec3::new(r, g, b)).collect())
        };
        let counts: Vec<u32> = match channel("film.count").map(|c| &c.sample_data) {
            Some(FlatSamples::U32(v)) => v.clone(),
            _ => return Err(missing("the channel 'film.count'")),
        };
        let mean = if channel("raw.R").is_some() { rgb("raw")? } else { rgb("")? };
        let pair = |name: &str| -> Result<Vec<f64>, FilmError> {
            let (hi, lo) = (f32s(&format!("{name}.X"))?, f32s(&format!("{name}.X_lo"))?);
            Ok(hi.iter().zip(&lo).map(|(&a, &b)| f64::from(a) + f64::from(b)).collect())
        };
        let (lum, lum2) = (pair("film.lum")?, pair("film.lum2")?);
        let mut film = FilmState::new(w as u32, h as u32, region, 0, false);
        film.meta = FilmMeta { job, scene_hash, ranges, region };
        for (i, p) in film.pixels.iter_mut().enumerate() {
            let n = counts[i];
            *p = PixelState { sum: mean[i].as_dvec3() * f64::from(n), lum_sum: lum[i], lum_sq_sum: lum2[i], count: n };
        }
        let mut k = 0;
        let mut bounces = Vec::new();
        while channel(&format!("bounce{k}.R")).is_some() {
            bounces.push(rgb(&format!("bounce{k}"))?);
            k += 1;
        }
        if k > 0 {
            film.bounce_layers = k;
            film.bounces = (0..film.pixels.len())
                .flat_map(|i| {
                    let n = f64::from(counts[i]);
                    bounces.iter().map(move |b| b[i].as_dvec3() * n).collect::<Vec<_>>()
                })
                .collect();
        }
        if channel("albedo.R").is_some() && channel("normal.R").is_some() && channel("depth.R").is_some() {
            let (albedo, normal, depth) = (rgb("albedo")?, rgb("normal")?, f32s("depth.R")?);
            film.aovs = (0..film.pixels.len())
                .map(|i| {
                    let n = counts[i];
                    let hit = depth[i].is_finite();
                    AovPixel {
                        albedo: albedo[i].as_dvec3() * f64::from(n),
                        normal: normal[i].as_dvec3() * f64::from(n),
                        depth: if hit { f64::from(depth[i]) * f64::from(n) } else { 0.0 },
                        hits: if hit { n } else { 0 },
                    }
                })
                .collect();
        }
        Ok(film)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn film(offset: u32, n: u32) -> FilmState {
        let mut f = FilmState::new(3, 2, [0, 0, 3, 2], 2, true);
        f.meta.job.insert("seed".into(), "1".into());
        f.meta.scene_hash = "abc".into();
        f.open_range(offset, offset + n);
        for (i, p) in f.pixels.iter_mut().enumerate() {
            for s in offset..offset + n {
                let v = (i as f32 + 1.0) * (s as f32 + 0.5);
                p.add(Vec3::new(v, 2.0 * v, 0.5), v);
                f.bounces[i * 2 + (s as usize % 2)] += DVec3::splat(f64::from(v));
                f.aovs[i].albedo += DVec3::splat(0.5);
                f.aovs[i].normal += DVec3::Z;
                f.aovs[i].depth += 2.0;
                f.aovs[i].hits += 1;
            }
        }
        f
    }

    fn tmp(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("pt-film-state-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn merge_of_disjoint_parts_equals_the_whole() {
        let whole = film(0, 8);
        let mut a = film(0, 4);
        a.merge(&film(4, 4)).unwrap();
        assert_eq!(a.meta.ranges, vec![(0, 8)]);
        for (p, q) in a.pixels.iter().zip(&whole.pixels) {
            assert_eq!(p.count, q.count);
            assert!((p.sum - q.sum).abs().max_element() <= 1e-9 * q.sum.abs().max_element());
        }
        // Ranges with a gap stay apart; next_index continues after the last one.
        let mut c = film(0, 2);
        c.merge(&film(10, 2)).unwrap();
        assert_eq!(c.meta.ranges, vec![(0, 2), (10, 12)]);
        assert_eq!(c.next_index(0), 12);
    }

    #[test]
    fn merge_refuses_overlaps_other_jobs_and_incomplete_films() {
        let mut a = film(0, 4);
        let e = a.merge(&film(2, 4)).unwrap_err();
        assert!(e.to_string().contains("overlap (0..4 and 2..6)"), "{e}");
        let mut b = film(8, 4);
        b.meta.job.insert("seed".into(), "2".into());
        let e = a.merge(&b).unwrap_err();
        assert!(e.to_string().contains("seed (1 vs 2)"), "{e}");
        let mut c = film(8, 4);
        c.meta.scene_hash = "def".into();
        assert!(matches!(a.merge(&c), Err(MergeError::Scene(..))));
        let mut d = film(8, 4);
        d.pixels[3].count -= 1;
        let e = a.merge(&d).unwrap_err();
        assert!(e.to_string().contains("incomplete"), "{e}");
        let e = a.merge(&FilmState::new(4, 2, [0, 0, 4, 2], 0, false)).unwrap_err();
        assert!(matches!(e, MergeError::Size(..)), "{e}");
    }

    #[test]
    fn exr_round_trip_keeps_the_state() {
        let f = film(3, 5);
        let p = tmp("state.exr");
        f.write_exr(&p, None, &[]).unwrap();
        let g = FilmState::read_exr(&p).unwrap();
        assert_eq!(g.meta, f.meta);
        assert_eq!(g.bounce_layers, 2);
        for (a, b) in g.pixels.iter().zip(&f.pixels) {
            assert_eq!(a.count, b.count);
            assert!((a.sum - b.sum).abs().max_element() <= 1e-6 * b.sum.abs().max_element());
            // The luminance sums survive to ~48 bits, so adaptive decisions resume exactly.
            assert!((a.lum_sum - b.lum_sum).abs() <= 1e-12 * b.lum_sum.abs());
            assert!((a.lum_sq_sum - b.lum_sq_sum).abs() <= 1e-12 * b.lum_sq_sum.abs());
        }
        assert_eq!(g.next_index(0), 8);
        // A processed image is shown, and the mean stays readable as the raw layer.
        let shown = Image { width: 3, height: 2, pixels: vec![Vec3::ONE; 6] };
        f.write_exr(&p, Some(&shown), &[]).unwrap();
        let g = FilmState::read_exr(&p).unwrap();
        assert!((g.pixels[4].mean() - f.pixels[4].mean()).abs().max_element() < 1e-6);
    }

    /// Every EXR writer stores its tiles in increasing order, so equal images give equal bytes:
    /// the header says so, and four writes of an image of 20 tiles are the same file (with the
    /// exr crate's default order, tiles compressed in parallel were stored as they finished).
    #[test]
    fn equal_images_give_equal_exr_files() {
        let (w, h) = (300, 200);
        let mut film = FilmState::new(w, h, [0, 0, w, h], 1, false);
        film.open_range(0, 1);
        for (i, p) in film.pixels.iter_mut().enumerate() {
            let v = (i % 97) as f32 * 0.25;
            p.add(Vec3::new(v, 1.0 - v, 0.5 * v), v);
        }
        let image = film.image();
        type Writer<'a> = &'a dyn Fn(&std::path::Path);
        let writers: [(&str, Writer); 3] = [
            ("state", &|p| film.write_exr(p, None, &[]).unwrap()),
            ("image", &|p| crate::write_image(&image, p).unwrap()),
            ("layers", &|p| crate::write_exr_layers(p, &[("", &image), ("extra", &image)]).unwrap()),
        ];
        for (name, write) in writers {
            let files: Vec<Vec<u8>> = (0..4)
                .map(|k| {
                    let p = tmp(&format!("equal-{name}-{k}.exr"));
                    write(&p);
                    let meta = exr::meta::MetaData::read_from_file(&p, false).unwrap();
                    assert_eq!(meta.headers[0].line_order, exr::meta::attribute::LineOrder::Increasing, "{name}");
                    std::fs::read(&p).unwrap()
                })
                .collect();
            assert!(files.iter().all(|f| f == &files[0]), "{name}: equal images, other bytes");
        }
    }

    #[test]
    fn exr_without_state_is_refused_by_name() {
        let p = tmp("plain.exr");
        crate::write_image(&Image { width: 2, height: 2, pixels: vec![Vec3::ONE; 4] }, &p).unwrap();
        let e = FilmState::read_exr(&p).unwrap_err();
        assert!(matches!(e, FilmError::NoFilmState { .. }), "{e}");
        assert!(e.to_string().contains("plain.exr") && e.to_string().contains("pathtracer.film"), "{e}");
        std::fs::write(&p, b"not an exr").unwrap();
        assert!(matches!(FilmState::read_exr(&p).unwrap_err(), FilmError::Read { .. }));
    }

    #[test]
    fn next_index_follows_the_last_range() {
        let mut f = FilmState::new(2, 1, [0, 0, 2, 1], 0, false);
        assert_eq!(f.next_index(0), 0);
        f.open_range(16, 20);
        f.pixels[1].count = 3;
        assert_eq!((f.next_index(0), f.next_index(1)), (16, 19));
        assert!(!f.is_complete());
        assert_eq!(f.count_range(), (0, 3));
    }
}
