//! The render job as a library: settings precedence, the camera rule, validation messages,
//! and a job's film and outputs.
use pathtracer_pipeline::{Job, JobDesc, OutputDesc, PipelineError, Setting};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes").join(name)
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pt-pipeline-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn desc(scene_name: &str, out: &str) -> JobDesc {
    JobDesc {
        scene: scene(scene_name),
        output: OutputDesc { path: Some(tmp(out)), ..OutputDesc::default() },
        ..JobDesc::default()
    }
}

#[test]
fn the_scenes_render_hints_apply_unless_the_job_sets_them() {
    // scenes/example.toml asks for 64 spp, max depth 6, 4 light samples, 640×480, seed 1.
    let job = Job::prepare(desc("example.toml", "hints.exr")).unwrap();
    let s = &job.settings;
    assert_eq!((s.spp, s.max_depth, s.light_samples, s.seed), (64, 6, 4, 1));
    assert_eq!((job.camera.width, job.camera.height), (640, 480));
    let job = Job::prepare(JobDesc {
        spp: Some(2),
        max_depth: Some(1),
        resolution: Some([32, 24]),
        ..desc("example.toml", "hints2.exr")
    })
    .unwrap();
    let s = &job.settings;
    assert_eq!((s.spp, s.max_depth, s.light_samples, s.seed), (2, 1, 4, 1));
    assert_eq!((job.camera.width, job.camera.height), (32, 24));
}

#[test]
fn the_camera_rule_comes_from_the_scene_not_the_file_name() {
    // The native scene keeps its placed camera; the CS184 COLLADA file is framed as CS184 does.
    let placed = Job::prepare(JobDesc { resolution: Some([64, 48]), ..desc("example.toml", "cam1.exr") }).unwrap();
    assert!((placed.camera.eye - pathtracer_math::Vec3::new(0.0, 1.6, 5.5)).length() < 1e-4, "{:?}", placed.camera.eye);
    let framed = Job::prepare(JobDesc { resolution: Some([64, 48]), ..desc("cornell.dae", "cam2.exr") }).unwrap();
    let loaded = pathtracer_scene::load(&scene("cornell.dae")).unwrap();
    let want = pathtracer_render::Camera::cs184(loaded.camera.as_ref(), framed.scene.camera_bounds(), 64, 48);
    assert_eq!(framed.camera.eye, want.eye);
}

#[test]
fn bad_settings_name_the_setting_not_a_flag() {
    let cases: Vec<(JobDesc, Setting, &str)> = vec![
        (JobDesc { spp: Some(0), ..desc("cornell.dae", "bad.exr") }, Setting::Spp, "spp 0: at least one sample"),
        (JobDesc { resolution: Some([0, 4]), ..desc("cornell.dae", "bad.exr") }, Setting::Resolution, "resolution 0 4"),
        (JobDesc { threads: Some(0), ..desc("cornell.dae", "bad.exr") }, Setting::Threads, "threads 0"),
        (JobDesc { lens_radius: Some(-1.0), ..desc("cornell.dae", "bad.exr") }, Setting::LensRadius, "lens radius -1"),
        (JobDesc { aovs: true, ..desc("cornell.dae", "bad.png") }, Setting::Aovs, "needs an .exr output"),
        (JobDesc { clamp: Some(0.0), ..desc("cornell.dae", "bad.exr") }, Setting::Clamp, "clamp 0: the bound must be"),
        (JobDesc { clamp: Some(f32::NAN), ..desc("cornell.dae", "bad.exr") }, Setting::Clamp, "clamp NaN"),
    ];
    for (d, setting, text) in cases {
        match Job::prepare(d) {
            Err(e @ PipelineError::InvalidSetting { .. }) => {
                let PipelineError::InvalidSetting { setting: got, .. } = &e else { unreachable!() };
                assert_eq!(*got, setting);
                let msg = e.to_string();
                assert!(msg.contains(text) && !msg.starts_with('-') && !msg.contains("--"), "{msg}");
            }
            Err(other) => panic!("{setting:?}: {other}"),
            Ok(_) => panic!("{setting:?} accepted"),
        }
    }
    // A scene that does not load is a load error naming the file.
    let e = Job::prepare(desc("no-such-scene.dae", "x.exr")).err().expect("refused");
    assert!(matches!(e, PipelineError::Load(_)) && e.to_string().contains("no-such-scene.dae"), "{e}");
}

#[test]
fn a_job_runs_writes_its_film_and_resumes_from_it() {
    let out = tmp("job.exr");
    // The default sampler (cmj) lays out its pattern for the job's total: the job that is to be
    // resumed to 8 samples is laid out for 8 from the start.
    let d = JobDesc {
        spp: Some(4),
        sample_count: Some(8),
        max_depth: Some(2),
        resolution: Some([40, 30]),
        ..desc("cornell.dae", "job.exr")
    };
    let mut job = Job::prepare(d.clone()).unwrap();
    let progress = std::sync::Mutex::new(Vec::new());
    let stats = job.run(&|p| progress.lock().unwrap().push(p.samples_done), &AtomicBool::new(false)).unwrap();
    assert!(!stats.cancelled && stats.samples == 40 * 30 * 4 && stats.passes >= 1);
    let seen = progress.into_inner().unwrap();
    assert!(seen.windows(2).all(|w| w[0] <= w[1]) && seen.last() == Some(&(40 * 30 * 4)), "{seen:?}");
    let written = job.write().unwrap();
    assert_eq!(written.state.as_deref(), Some(out.as_path()));
    // Resuming to 8 samples equals a job of 8 from the start.
    let mut more = Job::prepare(JobDesc { spp: Some(8), resume: Some(out.clone()), ..d.clone() }).unwrap();
    more.run(&|_| {}, &AtomicBool::new(false)).unwrap();
    let mut whole = Job::prepare(JobDesc {
        spp: Some(8),
        output: OutputDesc { path: Some(tmp("whole.exr")), ..OutputDesc::default() },
        ..d.clone()
    })
    .unwrap();
    whole.run(&|_| {}, &AtomicBool::new(false)).unwrap();
    for (a, b) in more.film.image().pixels.iter().zip(&whole.film.image().pixels) {
        assert!((*a - *b).abs().max_element() <= 1e-5 * b.abs().max_element().max(1e-6), "{a} vs {b}");
    }
    // Another sampler is another job.
    let e = Job::prepare(JobDesc {
        spp: Some(8),
        resume: Some(out.clone()),
        sampler: Some(pathtracer_render::SamplerKind::Independent),
        ..d.clone()
    })
    .err()
    .expect("refused");
    assert!(e.to_string().contains("sampler (cmj vs independent)"), "{e}");
    // So is a clamped one: clamped and unclamped samples never mix, nor two bounds.
    let e = Job::prepare(JobDesc { spp: Some(8), resume: Some(out.clone()), clamp: Some(4.0), ..d.clone() })
        .err()
        .expect("refused");
    assert!(e.to_string().contains("clamp (unset vs 4)"), "{e}");
    let clamped = |l: f32| Job::prepare(JobDesc { clamp: Some(l), ..d.clone() }).unwrap().film.meta.job;
    assert_eq!(clamped(4.0).get("clamp").map(String::as_str), Some("4"));
    assert_ne!(clamped(4.0), clamped(2.5));
}
