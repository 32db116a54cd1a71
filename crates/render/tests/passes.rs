//! Progressive passes: any pass structure gives the film one pass gives, bit for bit; sample
//! ranges rendered apart merge into the whole; adaptive sampling keeps its per-pixel rule.
use pathtracer_film::FilmState;
use pathtracer_render::*;
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn cornell(w: u32, h: u32) -> (RenderScene, Camera) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/cornell.dae");
    let loaded = pathtracer_scene::load(&path).unwrap();
    let desc = loaded.camera;
    let scene = RenderScene::new(loaded, &Default::default());
    // The full 800×600 view at a smaller size (CS184's framing keeps the screen distance).
    let mut camera = Camera::cs184(desc.as_ref(), scene.camera_bounds(), 800, 600);
    camera.screen_dist *= f64::from(w) / 800.0;
    (camera.width, camera.height) = (w, h);
    (scene, camera)
}

/// Renders `ranges` = [(start, end), …] of sample indices as passes bringing the film to the
/// given cumulative counts.
fn passes(scene: &RenderScene, camera: &Camera, s: &RenderSettings, start: u32, targets: &[u32]) -> FilmState {
    let mut film = new_film(camera, s);
    film.open_range(start, start + s.spp);
    for &t in targets {
        let st = render_pass(scene, camera, s, &mut film, t, &|_| {}, &AtomicBool::new(false));
        assert!(!st.cancelled);
    }
    film
}

#[test]
fn pass_structure_and_threads_do_not_change_the_film() {
    let (scene, camera) = cornell(96, 72);
    let settings = RenderSettings { spp: 12, max_depth: 4, bounce_layers: true, aovs: true, ..Default::default() };
    let one = passes(&scene, &camera, &settings, 0, &[12]);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
    let many = pool.install(|| passes(&scene, &camera, &settings, 0, &[1, 2, 4, 8, 12]));
    assert_eq!(one.pixels, many.pixels, "same sums, counts and luminance sums bit for bit");
    assert_eq!(one.bounces, many.bounces);
    assert_eq!(one.aovs, many.aovs);
    assert!(one.is_complete() && one.pixels.iter().all(|p| p.count == 12));
    // A pass to a count beyond -s stops at -s.
    let capped = passes(&scene, &camera, &settings, 0, &[5, 100]);
    assert_eq!(capped.pixels, one.pixels);
}

#[test]
fn sample_ranges_merge_into_the_whole() {
    let (scene, camera) = cornell(64, 48);
    // Sobol needs nothing; the samplers whose pattern depends on the job's total are given it
    // in every part (here the default, cmj).
    for (sampler, sample_count) in [(SamplerKind::Sobol, None), (SamplerKind::Cmj, Some(16))] {
        let s = RenderSettings { max_depth: 3, sampler, sample_count, ..Default::default() };
        let whole = passes(&scene, &camera, &RenderSettings { spp: 16, ..s.clone() }, 0, &[16]);
        let part = |start| passes(&scene, &camera, &RenderSettings { spp: 8, ..s.clone() }, start, &[8]);
        let (mut a, b) = (part(0), part(8));
        assert_ne!(a.pixels, b.pixels, "the parts hold different samples");
        a.merge(&b).unwrap();
        assert_eq!(a.meta.ranges, vec![(0, 16)]);
        let (ia, iw) = (a.image(), whole.image());
        for (p, q) in ia.pixels.iter().zip(&iw.pixels) {
            let d = (*p - *q).abs().max_element();
            assert!(d <= 1e-5 * q.abs().max_element().max(1e-6), "{sampler:?}: {p} vs {q}");
        }
    }
}

#[test]
fn adaptive_passes_equal_one_pass_and_continue_where_they_stopped() {
    let (scene, camera) = cornell(80, 60);
    let adaptive = Some(Adaptive { batch: 4, tolerance: 0.05 });
    // Adaptive sampling's default sampler (see SamplerKind::default_for).
    let s = RenderSettings { spp: 32, max_depth: 3, adaptive, sampler: SamplerKind::Sobol, ..Default::default() };
    let one = passes(&scene, &camera, &s, 0, &[32]);
    let many = passes(&scene, &camera, &s, 0, &[1, 3, 4, 10, 17, 32]);
    assert_eq!(one.pixels, many.pixels);
    let counts: Vec<u32> = one.pixels.iter().map(|p| p.count).collect();
    assert!(counts.iter().any(|&c| c < 32) && counts.contains(&32), "some pixels stop early");
    // Continuing a film that stopped at -s 16 to -s 32 (the check at 16 happens on resume)
    // equals rendering -s 32 at once.
    let mut half = passes(&scene, &camera, &RenderSettings { spp: 16, ..s.clone() }, 0, &[16]);
    half.open_range(0, 32);
    render_pass(&scene, &camera, &s, &mut half, 32, &|_| {}, &AtomicBool::new(false));
    assert_eq!(half.pixels, one.pixels);
}

#[test]
fn cancel_keeps_whole_tiles() {
    let (scene, camera) = cornell(64, 64);
    let s = RenderSettings { spp: 4, max_depth: 2, ..Default::default() };
    let mut film = new_film(&camera, &s);
    film.open_range(0, 4);
    render_pass(&scene, &camera, &s, &mut film, 1, &|_| {}, &AtomicBool::new(false));
    let st = render_pass(&scene, &camera, &s, &mut film, 4, &|_| {}, &AtomicBool::new(true));
    assert!(st.cancelled && st.samples == 0);
    assert!(film.pixels.iter().all(|p| p.count == 1), "a cancelled pass leaves the earlier passes' samples");
}
