//! Measures what the samplers cost, two ways that a busy or virtualised machine does not
//! disturb:
//!
//! - `sampler_cost count SCENE SAMPLER [SPP] [X Y W H]` renders once with the pass schedule of
//!   a normal run (1, 1, 2, 4, … samples per pixel; the renderer sizes its passes by time,
//!   which a profiler stretches), for instruction counts:
//!   `valgrind --tool=callgrind --toggle-collect='*FnMut*call_mut*' target/release/examples/sampler_cost count …`
//!   (the toggle keeps loading the scene and building the BVH out of the count);
//! - `sampler_cost time SCENE SAMPLER_A SAMPLER_B [SPP] [ROUNDS]` renders the whole image with
//!   both samplers in strips of 15 rows, pass by pass, taking turns (A then B on each strip,
//!   B then A in the next round), and prints the render time of each and their ratio: drifts
//!   in the machine's speed hit both alike.
//!
//! Both use 480 × 360, `-l 1 -m 5`, seed 0, and rayon's global pool (one thread per core the
//! process may run on: `taskset -c 0` for one).
use pathtracer_pipeline::{Job, JobDesc};
use pathtracer_render::{SamplerKind, new_film, render_pass};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

fn job(scene: &str, sampler: &str, spp: u32, cell: Option<[u32; 4]>) -> Result<Job, Box<dyn std::error::Error>> {
    let sampler = SamplerKind::from_name(sampler).ok_or_else(|| format!("unknown sampler {sampler}"))?;
    Ok(Job::prepare(JobDesc {
        scene: scene.into(),
        spp: Some(spp),
        max_depth: Some(5),
        light_samples: Some(1),
        resolution: Some([480, 360]),
        sampler: Some(sampler),
        cell,
        ..JobDesc::default()
    })?)
}

/// The levels a normal run's passes end at: 1, 2, 4, …, `spp`.
fn levels(spp: u32) -> impl Iterator<Item = u32> {
    std::iter::successors(Some(1u32.min(spp)), move |&l| (l < spp).then(|| (l * 2).min(spp)))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize| args.get(i).map(String::as_str);
    let cancel = AtomicBool::new(false);
    match (arg(0), arg(1), arg(2)) {
        (Some("count"), Some(scene), Some(sampler)) => {
            let spp: u32 = arg(3).map(str::parse).transpose()?.unwrap_or(64);
            let cell = if args.len() >= 8 {
                let v: Vec<u32> = args[4..8].iter().map(|s| s.parse()).collect::<Result<_, _>>()?;
                Some([v[0], v[1], v[2], v[3]])
            } else {
                None
            };
            let mut job = job(scene, sampler, spp, cell)?;
            let mut samples = 0;
            for level in levels(spp) {
                samples +=
                    render_pass(&job.scene, &job.camera, &job.settings, &mut job.film, level, &|_| {}, &cancel).samples;
            }
            println!("{samples} samples");
        }
        (Some("time"), Some(scene), Some(a)) => {
            let b = arg(3).ok_or("two samplers")?;
            let spp: u32 = arg(4).map(str::parse).transpose()?.unwrap_or(64);
            let rounds: u32 = arg(5).map(str::parse).transpose()?.unwrap_or(2);
            // The image in strips of 15 rows, each a job per sampler, so that A and B take
            // turns every fraction of a second.
            let strips: Vec<[u32; 4]> = (0..360 / 15).map(|k| [0, k * 15, 480, 15]).collect();
            let mut jobs = Vec::new();
            for &cell in &strips {
                jobs.push([job(scene, a, spp, Some(cell))?, job(scene, b, spp, Some(cell))?]);
            }
            let mut time = [Duration::ZERO; 2];
            for round in 0..rounds {
                for j in jobs.iter_mut().flatten() {
                    j.film = new_film(&j.camera, &j.settings);
                }
                for level in levels(spp) {
                    for pair in &mut jobs {
                        for k in [0, 1] {
                            let k = if round % 2 == 0 { k } else { 1 - k };
                            let j = &mut pair[k];
                            let start = Instant::now();
                            render_pass(&j.scene, &j.camera, &j.settings, &mut j.film, level, &|_| {}, &cancel);
                            time[k] += start.elapsed();
                        }
                    }
                }
                eprintln!(
                    "round {}: {a} {:.2} s, {b} {:.2} s",
                    round + 1,
                    time[0].as_secs_f64(),
                    time[1].as_secs_f64()
                );
            }
            println!(
                "{a} {:.2} s, {b} {:.2} s: {a} / {b} = {:.4}",
                time[0].as_secs_f64(),
                time[1].as_secs_f64(),
                time[0].as_secs_f64() / time[1].as_secs_f64()
            );
        }
        _ => {
            eprintln!(
                "usage: sampler_cost count SCENE SAMPLER [SPP] [X Y W H]\n       sampler_cost time SCENE SAMPLER_A SAMPLER_B [SPP] [ROUNDS]"
            );
            std::process::exit(2);
        }
    }
    Ok(())
}
