//! The command line: `render`, `body`, `trajectory`, `merge`, `bench`, `import`, `export`, `serve`. Options that set scenario keys
//! become [`Override`]s in the order given; run controls go to [`RunOptions`]. Exit status 0
//! on success, 2 on bad input (clap's own usage errors included), 1 otherwise.

use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand, ValueEnum};
use toml::Value;

use crate::error::{Error, Result};
use crate::scenario::layers::{Override, resolve};
use crate::sequence::{self, RunOptions, SetupCache};
use crate::trajectory::{csv as traj_csv, generate};

#[derive(Parser, Debug)]
#[command(
    name = "regolith",
    version,
    about = "Synthetic navigation-camera image sequences of small bodies, with exact ground truth"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a frame sequence with ground truth (no scenario: the built-in default into ./out).
    Render(RenderArgs),
    /// Build the refined body only: mesh, crater and boulder catalogues, rock library.
    Body(BodyArgs),
    /// Write a trajectory CSV (all generated trajectories point the camera at the body).
    Trajectory(TrajectoryArgs),
    /// Merge shard folders into one, byte for byte a single run's (refuses incomplete shards).
    Merge(crate::merge::MergeArgs),
    /// Print performance figures (what ran: scene, resolution, samples, threads).
    Bench(crate::bench::BenchArgs),
    /// Mission products (FITS, PDS3, SUMFILE, PNG with FITS text) to trajectory rows and a
    /// scenario fragment that renders the same view.
    Import(crate::mission::import::ImportArgs),
    /// Export a render folder as datasets other tools read: a COLMAP text model, EuRoC-style
    /// poses.csv, KITTI-style poses.txt.
    Export(ExportArgs),
    /// Serve frames over HTTP for closed-loop tests: POST /render with a JSON pose answers an
    /// .npz of the image and its truth (docs/closed-loop.md).
    Serve(ServeArgs),
    /// Print a body rotation preset (pole, prime meridian, rate, source) as JSON, for tools
    /// that need the numbers import uses.
    Rotation(RotationArgs),
}

#[derive(Args, Debug)]
pub struct RotationArgs {
    /// The preset: 67p, eros, bennu, ryugu or itokawa.
    pub name: String,
}

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The render folder (regolith render --out DIR).
    pub dir: PathBuf,
    /// colmap, euroc, kitti or all (comma separated).
    #[arg(long, default_value = "colmap")]
    pub format: String,
    /// Output folder (default DIR/export).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Inclusive range of frame ids, A..B.
    #[arg(long)]
    pub frames: Option<String>,
    /// Export shard I of N (1-based, frames taken round-robin in frames.csv order).
    #[arg(long)]
    pub shard: Option<String>,
    /// Length unit of the exported files.
    #[arg(long, value_parser = ["m", "km"], default_value = "m")]
    pub unit: String,
    /// COLMAP: leave out landmarks seen in fewer exported images.
    #[arg(long = "min-track", default_value_t = 2)]
    pub min_track: usize,
    /// COLMAP: leave out sightings with a lit fraction below this (0: every visible one).
    #[arg(long = "lit-min", default_value_t = 0.0)]
    pub lit_min: f64,
}

/// Options that override scenario keys (shared by the subcommands that read a scenario).
#[derive(Args, Debug, Clone, Default)]
pub struct ScenarioArgs {
    /// Scenario TOML file; absent: the built-in default.
    pub scenario: Option<PathBuf>,
    /// Trajectory CSV (trajectory.file).
    #[arg(long)]
    pub trajectory: Option<String>,
    /// Shape model, OBJ or PLY, km, body frame (model.file).
    #[arg(long)]
    pub model: Option<String>,
    /// Procedural family (body.family): none, rocky (Bennu-like) or comet (67P-like), the PoliMi
    /// recipes; or a body preset of literature populations and photometry: bennu, ryugu, eros, 67p.
    #[arg(long, value_parser = ["none", "rocky", "comet", "bennu", "ryugu", "eros", "67p"])]
    pub family: Option<String>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output folder (output.dir).
    #[arg(long)]
    pub out: Option<String>,
    #[arg(long)]
    pub width: Option<u32>,
    #[arg(long)]
    pub height: Option<u32>,
    /// Full horizontal field of view, deg (camera.fov_deg).
    #[arg(long = "fov-deg")]
    pub fov_deg: Option<f64>,
    /// Samples per pixel (render.spp).
    #[arg(long)]
    pub spp: Option<u32>,
    /// Photometric law (photometry.law).
    #[arg(long, value_enum)]
    pub photometry: Option<Law>,
    /// Albedo of the law (photometry.albedo; Hapke: photometry.w).
    #[arg(long)]
    pub albedo: Option<f64>,
    /// Set any scenario key by its dotted TOML path, e.g. --set render.max_bounces=4.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Law {
    Lambert,
    LommelSeeliger,
    Mcewen,
    Hapke,
}

impl Law {
    fn name(self) -> &'static str {
        match self {
            Law::Lambert => "lambert",
            Law::LommelSeeliger => "lommel-seeliger",
            Law::Mcewen => "mcewen",
            Law::Hapke => "hapke",
        }
    }
}

/// Where the set-up (today the per-face horizons) is cached between processes.
#[derive(Args, Debug, Clone, Default)]
pub struct CacheArgs {
    /// The content-addressed set-up cache folder (default: REGOLITH_CACHE, else
    /// $XDG_CACHE_HOME/regolith, else ~/.cache/regolith; REGOLITH_CACHE=off: none).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// Neither read nor write the set-up cache.
    #[arg(long = "no-cache", conflicts_with = "cache")]
    pub no_cache: bool,
}

impl CacheArgs {
    pub fn cache(&self) -> SetupCache {
        SetupCache::choose(self.cache.as_deref(), self.no_cache)
    }
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub cache: CacheArgs,
    /// Inclusive range of frame ids, A..B.
    #[arg(long)]
    pub frames: Option<String>,
    /// Render shard I of N (1-based, rows taken round-robin).
    #[arg(long)]
    pub shard: Option<String>,
    /// Take the shard from a Slurm job array (SLURM_ARRAY_TASK_ID, _COUNT, _MIN; or
    /// REGOLITH_SHARDS) or a Kubernetes Indexed Job (JOB_COMPLETION_INDEX, REGOLITH_SHARDS).
    #[arg(long = "shard-from-env", conflicts_with = "shard")]
    pub shard_from_env: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Start over in a non-empty output folder.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Keep the finished, verified frames of the output folder and render the rest.
    #[arg(long)]
    pub resume: bool,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct ServeArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// HOST:PORT to listen on, e.g. 127.0.0.1:8700 (port 0: any free port, printed).
    #[arg(long)]
    pub listen: String,
    /// Worker threads of the renderer (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Checked requests that may wait behind the one being rendered; more are answered 503.
    #[arg(long, default_value_t = 16)]
    pub queue: usize,
}

#[derive(Args, Debug)]
pub struct BodyArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    #[command(flatten)]
    pub cache: CacheArgs,
    /// Overwrite a non-empty output folder.
    #[arg(long)]
    pub force: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

#[derive(Args, Debug)]
pub struct TrajectoryArgs {
    #[arg(value_enum)]
    pub kind: TrajectoryKind,
    /// Output CSV (default: standard output).
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    #[arg(long, default_value_t = 36)]
    pub frames: usize,
    /// Phase angle, deg (orbit: at the first frame, its minimum; flyby: at closest approach).
    #[arg(long = "phase-deg", default_value_t = 30.0)]
    pub phase_deg: f64,
    #[arg(long = "sun-distance-au", default_value_t = 1.0)]
    pub sun_distance_au: f64,
    /// Seconds past J2000 TDB of the first frame (the `et` column).
    #[arg(long = "start-et-s", default_value_t = 0.0)]
    pub start_et_s: f64,
    /// Orbit, flyby and approach: the body turns at this rate about W's +z, deg/day (67P:
    /// 696.5326540, the `67p` rotation preset's W1): the rows get `q_body` columns, W becomes
    /// the inertial frame that is the body frame at the first row.
    #[arg(long = "spin-deg-per-day", default_value_t = 0.0)]
    pub spin_deg_per_day: f64,
    /// Orbit radius, km.
    #[arg(long = "radius-km", default_value_t = 2.0)]
    pub radius_km: f64,
    /// Orbit inclination from W's x-y plane, deg (ascending node on +x).
    #[arg(long = "inclination-deg", default_value_t = 0.0)]
    pub inclination_deg: f64,
    /// Orbit and spice: seconds between frames.
    #[arg(long = "step-s", default_value_t = 60.0)]
    pub step_s: f64,
    /// Flyby closest approach, km.
    #[arg(long = "closest-approach-km", default_value_t = 5.0)]
    pub closest_approach_km: f64,
    /// Flyby and approach speed, km/s.
    #[arg(long = "speed-km-s", default_value_t = 0.01)]
    pub speed_km_s: f64,
    /// Flyby duration, s (centred on closest approach).
    #[arg(long = "duration-s", default_value_t = 1000.0)]
    pub duration_s: f64,
    /// Approach: first and last range, km.
    #[arg(long = "from-km", default_value_t = 20.0)]
    pub from_km: f64,
    #[arg(long = "to-km", default_value_t = 3.0)]
    pub to_km: f64,
    /// Approach: range spacing.
    #[arg(long, value_enum, default_value_t = SpacingArg::Geometric)]
    pub spacing: SpacingArg,
    #[command(flatten)]
    pub spice: crate::mission::spice::SpiceArgs,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrajectoryKind {
    Orbit,
    Flyby,
    Approach,
    /// From SPICE kernels (--kernels, --observer, --target, --body-frame, --camera-frame,
    /// --start, --stop, --step-s).
    Spice,
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpacingArg {
    Geometric,
    Linear,
}

impl ScenarioArgs {
    /// The command-line layers of the scenario, in the order they apply.
    pub fn overrides(&self) -> Result<Vec<Override>> {
        let mut o = Vec::new();
        let s = |v: &str| Value::String(v.to_string());
        let mut push = |flag: &str, key: &str, v: Value| o.push(Override::option(flag, key, v));
        if let Some(v) = &self.trajectory {
            push("--trajectory", "trajectory.file", s(v));
        }
        if let Some(v) = &self.model {
            push("--model", "model.file", s(v));
        }
        if let Some(v) = &self.family {
            push("--family", "body.family", s(v));
        }
        if let Some(v) = self.seed {
            push("--seed", "seed", Value::Integer(v as i64));
        }
        if let Some(v) = &self.out {
            push("--out", "output.dir", s(v));
        }
        if let Some(v) = self.width {
            push("--width", "camera.width", Value::Integer(v as i64));
        }
        if let Some(v) = self.height {
            push("--height", "camera.height", Value::Integer(v as i64));
        }
        if let Some(v) = self.fov_deg {
            push("--fov-deg", "camera.fov_deg", Value::Float(v));
        }
        if let Some(v) = self.spp {
            push("--spp", "render.spp", Value::Integer(v as i64));
        }
        if let Some(v) = self.photometry {
            push("--photometry", "photometry.law", s(v.name()));
        }
        if let Some(v) = self.albedo {
            let hapke = self.photometry == Some(Law::Hapke);
            push("--albedo", if hapke { "photometry.w" } else { "photometry.albedo" }, Value::Float(v));
        }
        for arg in &self.set {
            o.push(Override::parse_set(arg)?);
        }
        Ok(o)
    }
}

/// `A..B`, inclusive.
fn parse_frames(arg: &str) -> Result<(u64, u64)> {
    let bad = || Error::input("--frames", format!("`{arg}`: expected A..B with frame ids A <= B, e.g. 0..9"));
    let (a, b) = arg.split_once("..").ok_or_else(bad)?;
    let (a, b) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
    if a > b {
        return Err(bad());
    }
    Ok((a, b))
}

/// `I/N`, 1 <= I <= N.
fn parse_shard(arg: &str) -> Result<(u32, u32)> {
    let bad = || Error::input("--shard", format!("`{arg}`: expected I/N with 1 <= I <= N, e.g. 1/4"));
    let (i, n) = arg.split_once('/').ok_or_else(bad)?;
    let (i, n): (u32, u32) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if i == 0 || n == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

fn with_threads<T: Send>(threads: Option<usize>, job: impl FnOnce() -> T + Send) -> Result<T> {
    match threads {
        None => Ok(job()),
        Some(0) => Err(Error::input("--threads", "expected at least 1 thread")),
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .map_err(|e| Error::other(format!("cannot start {n} threads: {e}")))?;
            Ok(pool.install(job))
        }
    }
}

pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render(args) => {
            let overrides = args.scenario.overrides()?;
            let opts = RunOptions {
                frames: args.frames.as_deref().map(parse_frames).transpose()?,
                shard: if args.shard_from_env {
                    Some(crate::cluster::shard_from_env(|k| std::env::var(k).ok())?)
                } else {
                    args.shard.as_deref().map(parse_shard).transpose()?
                },
                force: args.force,
                resume: args.resume,
                quiet: args.quiet,
                cache: args.cache.cache(),
            };
            let resolved = resolve(args.scenario.scenario.as_deref(), &overrides)?;
            with_threads(args.threads, || sequence::run(&resolved, &opts))??;
            Ok(())
        }
        Command::Body(args) => {
            let overrides = args.scenario.overrides()?;
            let resolved = resolve(args.scenario.scenario.as_deref(), &overrides)?;
            with_threads(args.threads, || sequence::write_body(&resolved, args.force, &args.cache.cache()))??;
            Ok(())
        }
        Command::Serve(args) => {
            let overrides = args.scenario.overrides()?;
            let resolved = resolve(args.scenario.scenario.as_deref(), &overrides)?;
            let opts = crate::serve::ServeOptions { listen: args.listen, threads: args.threads, queue: args.queue };
            crate::serve::run(&resolved, &opts)
        }
        Command::Trajectory(args) => write_trajectory(&args),
        Command::Merge(args) => crate::merge::run(&args),
        Command::Bench(args) => crate::bench::run(&args),
        Command::Import(args) => args.run(),
        Command::Rotation(args) => print_rotation(&args.name),
        Command::Export(args) => {
            let opts = crate::export::ExportOptions {
                formats: crate::export::Format::parse_list(&args.format)?,
                out: args.out.clone(),
                frames: args.frames.as_deref().map(parse_frames).transpose()?,
                shard: args.shard.as_deref().map(parse_shard).transpose()?,
                unit: if args.unit == "km" { crate::export::Unit::Kilometre } else { crate::export::Unit::Metre },
                min_track: args.min_track,
                lit_min: args.lit_min,
            };
            for path in crate::export::run(&args.dir, &opts)? {
                println!("{}", path.display());
            }
            Ok(())
        }
    }
}

fn write_trajectory(a: &TrajectoryArgs) -> Result<()> {
    let traj = match a.kind {
        TrajectoryKind::Orbit => generate::orbit(&generate::OrbitParams {
            radius_km: a.radius_km,
            inclination_deg: a.inclination_deg,
            phase_deg: a.phase_deg,
            frames: a.frames,
            sun_distance_au: a.sun_distance_au,
            start_et_s: a.start_et_s,
            step_s: a.step_s,
        }),
        TrajectoryKind::Flyby => generate::flyby(&generate::FlybyParams {
            closest_approach_km: a.closest_approach_km,
            speed_km_s: a.speed_km_s,
            duration_s: a.duration_s,
            frames: a.frames,
            phase_deg: a.phase_deg,
            sun_distance_au: a.sun_distance_au,
            start_et_s: a.start_et_s,
        }),
        TrajectoryKind::Approach => generate::approach(&generate::ApproachParams {
            from_km: a.from_km,
            to_km: a.to_km,
            frames: a.frames,
            phase_deg: a.phase_deg,
            speed_km_s: a.speed_km_s,
            spacing: match a.spacing {
                SpacingArg::Geometric => generate::Spacing::Geometric,
                SpacingArg::Linear => generate::Spacing::Linear,
            },
            sun_distance_au: a.sun_distance_au,
            start_et_s: a.start_et_s,
        }),
        TrajectoryKind::Spice if a.spin_deg_per_day != 0.0 => Err(Error::input_at(
            "trajectory spice",
            "--spin-deg-per-day",
            "expected no spin: the kernels give the body frame itself",
        )),
        TrajectoryKind::Spice => crate::mission::spice::trajectory(&a.spice, a.step_s),
    }
    .and_then(|t| generate::with_spin(t, a.spin_deg_per_day))?;
    // Provenance first: a comment line the reader skips.
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut bytes =
        format!("# written by regolith {}: regolith {}\n", env!("CARGO_PKG_VERSION"), args.join(" ")).into_bytes();
    traj_csv::write_csv(&traj, &mut bytes).map_err(|e| Error::other(e.to_string()))?;
    match &a.out {
        Some(path) => crate::output::frame_writer::write_atomic(path, &bytes),
        None => {
            use std::io::Write;
            std::io::stdout().write_all(&bytes).map_err(|e| Error::write(Path::new("<stdout>"), e))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_ranges_and_shards_parse_or_say_what_was_expected() {
        assert_eq!(parse_frames("3..7").unwrap(), (3, 7));
        assert_eq!(parse_frames("5..5").unwrap(), (5, 5));
        for bad in ["7..3", "3-7", "a..b", ""] {
            let e = parse_frames(bad).unwrap_err();
            assert!(e.is_input() && e.to_string().contains("A..B"), "{e}");
        }
        assert_eq!(parse_shard("2/4").unwrap(), (2, 4));
        for bad in ["0/4", "5/4", "1/0", "x"] {
            assert!(parse_shard(bad).unwrap_err().to_string().contains("I/N"));
        }
    }
}

/// `regolith rotation NAME`: the preset's numbers as one JSON object on standard output.
fn print_rotation(name: &str) -> Result<()> {
    use crate::mission::rotation::{PRESETS, RotationModel};
    let m = RotationModel::preset(name).ok_or_else(|| {
        Error::input("rotation", format!("unknown preset {name:?}: expected one of {}", PRESETS.join(", ")))
    })?;
    let json = serde_json::json!({
        "name": m.name, "pole_ra_deg": m.pole_ra_deg, "pole_dec_deg": m.pole_dec_deg,
        "w0_deg": m.w0_deg, "w1_deg_per_day": m.w1_deg_per_day, "w2_deg_per_day2": m.w2_deg_per_day2,
        "epoch_et_s": m.epoch_et_s, "source": m.source,
    });
    println!("{json}");
    Ok(())
}
