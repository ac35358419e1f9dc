//! Throughput of `observe` (`sgdor bench observe`): views per second at the D405's 1280×720 on
//! generated scenes (a generator preset's plant config, seeds 1..=scenes), with the default `aisle` view set
//! and noise, `gt` segmentation. Timed on a private one-thread rayon pool and on a pool with
//! every thread; "render" is the rasteriser alone, "observe" the whole scene pipeline (render,
//! noise, back-projection, voxel fusion, segmentation; no files). Scene generation and cloud
//! sampling are not timed.
//!
//! On a shared machine wall time depends on the load, so each figure also comes as views per
//! CPU-second of this process (Linux `/proc/self/stat` user + system time at 100 ticks/s; absent
//! elsewhere), with the load average at the start.

use crate::cloud::{CloudConfig, sample_scene};
use crate::dataset::Preset;
use crate::observe::camera::CameraPreset;
use crate::observe::noise::NoiseConfig;
use crate::observe::render::{RenderScene, render};
use crate::observe::run::{OBSERVATION_FORMAT, ObserveSettings, observe_scene};
use crate::observe::segment::Segmentation;
use crate::observe::views::{AisleParams, ViewSet, aisle_views};
use crate::plant::generate_scene;
use anyhow::Result;
use std::fmt;
use std::time::Instant;

/// What to measure.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Generated scenes (seeds 1..=scenes).
    pub scenes: u64,
    /// Generator preset of the scenes.
    pub preset: Preset,
}

/// Measured throughput.
#[derive(Clone, Debug)]
pub struct BenchReport {
    /// Scenes observed.
    pub scenes: u64,
    /// Generator preset of the scenes.
    pub preset: Preset,
    /// Views over all scenes.
    pub views: usize,
    /// Pixels per view.
    pub pixels_per_view: usize,
    /// Threads of the all-threads pool.
    pub threads: usize,
    /// Render only, one thread: seconds.
    pub render_one: f64,
    /// Whole pipeline, one thread: seconds.
    pub observe_one: f64,
    /// Whole pipeline, all threads: seconds.
    pub observe_all: f64,
    /// CPU seconds of the three runs, where the platform tells.
    pub cpu: Option<[f64; 3]>,
    /// 1-minute load average at the start (Linux).
    pub load: Option<f64>,
}

/// User + system CPU seconds of this process so far (Linux; `None` elsewhere).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which may hold spaces) start at field 3; utime, stime are 14, 15.
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg").ok()?.split_whitespace().next()?.parse().ok()
}

impl fmt::Display for BenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.views as f64;
        write!(
            f,
            "observe: {} {} scenes, {} aisle views (d405, {} px each)",
            self.scenes, self.preset, self.views, self.pixels_per_view
        )?;
        if let Some(l) = self.load {
            write!(f, "; load average {l:.1} at the start")?;
        }
        let runs = [
            ("render only, 1 thread", self.render_one),
            ("observe, 1 thread", self.observe_one),
            (&*format!("observe, {} threads", self.threads), self.observe_all),
        ];
        for (i, (name, secs)) in runs.iter().enumerate() {
            write!(f, "\n  {name:<24} {:>6.1} views/s ({:.1} ms/view)", v / secs, 1e3 * secs / v)?;
            if let Some(c) = self.cpu {
                write!(f, "; {:.1} views per CPU-second", v / c[i])?;
            }
        }
        Ok(())
    }
}

/// Runs the benchmark.
pub fn run(opts: &BenchOptions) -> Result<BenchReport> {
    let camera = CameraPreset::D405;
    let settings = ObserveSettings {
        format: OBSERVATION_FORMAT.to_string(),
        camera,
        views: ViewSet { aisle: Some(AisleParams::default()), ..ViewSet::default() },
        noise: NoiseConfig::default(),
        segmentation: Segmentation::Gt,
        voxel_size: CloudConfig::default().voxel_size,
        images: false,
    };
    let cfg = opts.preset.config().plant;
    let scenes: Vec<_> = (1..=opts.scenes)
        .map(|seed| {
            let scene = generate_scene(&cfg, seed);
            let cloud = sample_scene(&scene, &CloudConfig::default());
            let views = aisle_views(&AisleParams::default(), &scene, camera);
            (scene, cloud, views)
        })
        .collect();
    let views: usize = scenes.iter().map(|s| s.2.len()).sum();
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let threads = rayon::current_num_threads();
    let all = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let load = load_average();
    let c0 = cpu_seconds();
    let t = Instant::now();
    one.install(|| -> Result<()> {
        for (scene, _, views) in &scenes {
            let rs = RenderScene::new(scene)?;
            for v in views {
                std::hint::black_box(render(&rs, v));
            }
        }
        Ok(())
    })?;
    let render_one = t.elapsed().as_secs_f64();
    let c1 = cpu_seconds();
    let timed = |pool: &rayon::ThreadPool| -> Result<f64> {
        let t = Instant::now();
        pool.install(|| -> Result<()> {
            for (scene, cloud, views) in &scenes {
                std::hint::black_box(observe_scene(scene, cloud, views.clone(), &settings)?);
            }
            Ok(())
        })?;
        Ok(t.elapsed().as_secs_f64())
    };
    let observe_one = timed(&one)?;
    let c2 = cpu_seconds();
    let observe_all = timed(&all)?;
    let c3 = cpu_seconds();
    let cpu = match (c0, c1, c2, c3) {
        (Some(a), Some(b), Some(c), Some(d)) => Some([b - a, c - b, d - c]),
        _ => None,
    };
    Ok(BenchReport {
        scenes: opts.scenes,
        preset: opts.preset,
        views,
        pixels_per_view: camera.sensor().intrinsics.pixels(),
        threads,
        render_one,
        observe_one,
        observe_all,
        cpu,
        load,
    })
}
