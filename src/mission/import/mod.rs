//! `regolith import FILE... -o CSV`: mission products to trajectory rows and a scenario
//! fragment.
//!
//! Each product becomes an [`Observation`] through the instrument the
//! [`registry`] finds for it (a label reads the data file it points to); a
//! SUMFILE and the image it describes are joined into one ([`join_companions`]). The body
//! attitude comes from the product's sub-spacecraft point and the pole of a rotation preset,
//! or from the preset's full rotation model (J2000 products), or is the product's own
//! (SUMFILEs are written in the body frame; an ISIS cube carries its BodyRotation). Rows are written in the body frame (W = body,
//! the contract's default) or, with `--frame j2000`, in J2000 with `q_body` per row.
//!
//! Outputs, all computed before any is written (a bad input writes nothing):
//! - `CSV`: the rows, with `x_source` and `x_attitude` columns;
//! - `CSV` with `.toml`: camera (size, K, distortion), sensor and photometric presets and the
//!   trajectory file: `regolith render CSV.toml --model M` renders the same view;
//! - `CSV` with `.import.json`: sources, attitude used, the redundant checks;
//! - `--image-out DIR`: each real frame in display order, as the render lays it out:
//!   `DIR/NNNNNN.png` (16-bit, linear: value = offset + scale * DN16, in `DIR/real.csv`) and
//!   `DIR/NNNNNN.exr` (float32 `Y`, the product's physical values, NaN where it has none).

mod record;
mod scenario_fragment;
pub mod surface;

use std::path::{Path, PathBuf};

use glam::{DMat3, DQuat};

use super::companions::join_companions;
use super::observation::{Camera, Check, Frame, Observation, RealImage, binned};
use super::pointing::angle_deg;
use super::registry;
use super::rotation::{self, RotationModel};
use crate::error::{Error, Result};
use crate::output::frame_writer::write_atomic;
use crate::trajectory::{TimeTag, Trajectory, TrajectoryRow, csv as traj_csv};

/// Which frame the rows are written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowFrame {
    /// W = the body-fixed frame (no q_body columns).
    Body,
    /// W = J2000, q_body per row (stars can then be drawn).
    J2000,
}

/// Where the body attitude of a J2000 product comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AttitudeChoice {
    /// The sub-spacecraft point where the product has one, else the rotation model.
    Auto,
    /// The rotation model: pole and W(t).
    Model,
    /// The product's sub-spacecraft point with the model's pole (W fitted per image).
    Ssp,
}

#[derive(Debug, Clone)]
pub struct ImportOptions {
    pub files: Vec<PathBuf>,
    pub out: PathBuf,
    pub frame: RowFrame,
    pub attitude: AttitudeChoice,
    /// A rotation preset name instead of the one the target's name picks.
    pub rotation: Option<String>,
    pub image_out: Option<PathBuf>,
    /// Bin the camera and the exported image n x n (1: as is).
    pub bin: u32,
    /// Instrument kernels (`--kernel`) for products whose camera is in one (ISIS cubes).
    pub kernels: Vec<PathBuf>,
    /// The target's shape model (body frame, km) for the checks a product states at the
    /// boresight's surface point.
    pub model: Option<PathBuf>,
    pub quiet: bool,
}

/// How a frame's body attitude was found.
#[derive(Debug, Clone, PartialEq)]
pub enum Attitude {
    /// The product is written in the body frame (SUMFILE).
    Product,
    /// A J2000 product's own body attitude (an ISIS cube's BodyRotation table).
    ProductRotation,
    /// The preset's rotation model at the frame's time.
    Model { preset: String, w_deg: f64 },
    /// The preset's pole and the product's sub-spacecraft longitude.
    SubSpacecraft { preset: String, w_deg: f64 },
}

impl Attitude {
    pub fn label(&self) -> String {
        match self {
            Attitude::Product => "product".into(),
            Attitude::ProductRotation => "product-rotation".into(),
            Attitude::Model { preset, .. } => format!("model:{preset}"),
            Attitude::SubSpacecraft { preset, .. } => format!("ssp:{preset}"),
        }
    }
}

/// One imported frame: the row and what it was made from.
#[derive(Debug, Clone)]
pub struct ImportedFrame {
    pub obs: Observation,
    pub attitude: Attitude,
    /// body_from_j2000 where known.
    pub body_from_j2000: Option<DMat3>,
    pub row: TrajectoryRow,
    pub camera: Camera,
}

/// Imports every file and builds the rows; nothing is written.
pub fn build(opts: &ImportOptions) -> Result<Vec<ImportedFrame>> {
    if opts.files.is_empty() {
        return Err(Error::input("regolith import", "expected at least one product file"));
    }
    if opts.bin == 0 {
        return Err(Error::input("--bin", "expected a bin size of at least 1"));
    }
    let mut observations = Vec::new();
    for f in &opts.files {
        observations.push(registry::read_product(f, &opts.kernels)?);
    }
    let observations = join_companions(observations);
    let model = opts.model.as_deref().map(surface::ShapeModel::load).transpose()?;
    let mut frames = Vec::new();
    for obs in observations {
        frames.push(to_frame(obs, opts, model.as_ref())?);
    }
    frames.sort_by(|a, b| a.obs.et_s.partial_cmp(&b.obs.et_s).unwrap_or(std::cmp::Ordering::Equal));
    for (i, f) in frames.iter_mut().enumerate() {
        f.row.frame = i as u64;
    }
    Ok(frames)
}

fn need<T: Copy>(v: Option<T>, o: &Observation, what: &str) -> Result<T> {
    v.ok_or_else(|| Error::input(o.sources.join(" + "), format!("has no {what}")))
}

/// The model for an observation: `--rotation`, else by target name.
fn rotation_for(o: &Observation, opts: &ImportOptions) -> Result<RotationModel> {
    if let Some(name) = &opts.rotation {
        return RotationModel::preset(name).ok_or_else(|| {
            Error::input(
                "--rotation",
                format!("unknown preset `{name}`; expected one of: {}", rotation::PRESETS.join(", ")),
            )
        });
    }
    let target = o.target.clone().unwrap_or_default();
    RotationModel::for_target(&target).ok_or_else(|| {
        Error::input(
            o.sources.join(" + "),
            format!("no rotation preset for target `{target}`; give --rotation {}", rotation::PRESETS.join("|")),
        )
    })
}

fn to_frame(mut obs: Observation, opts: &ImportOptions, model: Option<&surface::ShapeModel>) -> Result<ImportedFrame> {
    if obs.sc_to_target_km.is_none() && obs.target_dir_j2000.is_some() {
        return Err(Error::input(
            obs.sources.join(" + "),
            "keyword BENNURA/BENNUDEC: the header gives the direction to the target but no range; import it with its SUMFILE (or use regolith trajectory spice)",
        ));
    }
    let sc_target = need(obs.sc_to_target_km, &obs, "spacecraft-to-target vector")?;
    let sc_sun = need(obs.sc_to_sun_km, &obs, "Sun position")?;
    let cam_from_frame = need(obs.cam_from_frame, &obs, "camera attitude")?;
    let camera = need(obs.camera, &obs, "camera model")?;
    let (attitude, body_from_j2000) = match obs.frame {
        Frame::Body => {
            let b = if let Some(b) = obs.body_from_j2000 {
                Some(b)
            } else if opts.frame == RowFrame::J2000 || opts.rotation.is_some() {
                let m = rotation_for(&obs, opts)?;
                Some(m.body_from_j2000(need(obs.et_s, &obs, "time")?))
            } else {
                None
            };
            (Attitude::Product, b)
        }
        // The product's own rotation, unless a preset is asked for.
        Frame::J2000
            if obs.body_from_j2000.is_some() && opts.rotation.is_none() && opts.attitude == AttitudeChoice::Auto =>
        {
            (Attitude::ProductRotation, obs.body_from_j2000)
        }
        Frame::J2000 => {
            let model = rotation_for(&obs, opts)?;
            let use_ssp = match opts.attitude {
                AttitudeChoice::Auto => obs.ssp_deg.is_some() && obs.ssp_in_model_frame,
                AttitudeChoice::Ssp => true,
                AttitudeChoice::Model => false,
            };
            if use_ssp {
                let (lat, lon) = obs.ssp_deg.ok_or_else(|| {
                    Error::input(obs.sources.join(" + "), "has no sub-spacecraft point for --attitude ssp")
                })?;
                let (w, lat_implied) =
                    rotation::w_from_subspacecraft(model.pole_ra_deg, model.pole_dec_deg, -sc_target, lon);
                obs.checks.push(Check::new(
                    &format!("sub-spacecraft latitude from the {} pole", model.name),
                    lat,
                    lat_implied,
                    "deg",
                    1.0,
                    "checks the preset's pole against the product's attitude (the mission's own kernels)",
                ));
                let b = rotation::iau_body_from_j2000(model.pole_ra_deg, model.pole_dec_deg, w);
                (Attitude::SubSpacecraft { preset: model.name.clone(), w_deg: w }, Some(b))
            } else {
                let et = need(obs.et_s, &obs, "time (for the rotation model)")?;
                let b = model.body_from_j2000(et);
                if let Some((lat, lon)) = obs.ssp_deg {
                    let (clat, clon) = rotation::lat_lon_deg(b * -sc_target);
                    let note = "the rotation model's prediction against the product's own sub-spacecraft point";
                    obs.checks.push(Check::new("sub-spacecraft latitude (model)", lat, clat, "deg", 1.0, note));
                    obs.checks.push(Check::new("sub-spacecraft longitude (model)", lon, clon, "deg", 1.0, note));
                }
                (Attitude::Model { preset: model.name.clone(), w_deg: model.w_deg(et) }, Some(b))
            }
        }
    };
    let body_from_frame = match obs.frame {
        Frame::Body => DMat3::IDENTITY,
        Frame::J2000 => body_from_j2000.expect("J2000 products always get an attitude"),
    };
    let view = surface::BodyView {
        cam_km: body_from_frame * -sc_target,
        sun_km: body_from_frame * (sc_sun - sc_target),
        cam_from_body: cam_from_frame * body_from_frame.transpose(),
    };
    surface::check_surface(&mut obs, &view, model);
    let (cam_w, sun_w, cam_from_w, body_from_w) = match (obs.frame, opts.frame) {
        (Frame::J2000, RowFrame::J2000) => (-sc_target, sc_sun - sc_target, cam_from_frame, body_from_j2000),
        (Frame::J2000, RowFrame::Body) => {
            let b = body_from_j2000.expect("J2000 products always get an attitude");
            (b * -sc_target, b * (sc_sun - sc_target), cam_from_frame * b.transpose(), None)
        }
        (Frame::Body, RowFrame::Body) => (-sc_target, sc_sun - sc_target, cam_from_frame, None),
        (Frame::Body, RowFrame::J2000) => {
            let b = body_from_j2000.expect("set above for --frame j2000");
            let j = b.transpose();
            (j * -sc_target, j * (sc_sun - sc_target), cam_from_frame * b, Some(b))
        }
    };
    let camera = if opts.bin > 1 { binned(&camera, opts.bin) } else { camera };
    let time = match (&obs.time_utc, obs.et_s) {
        (Some(t), Some(_)) => Some(TimeTag::from_iso(t).map_err(|m| Error::input(obs.sources.join(" + "), m))?),
        (None, Some(et)) => Some(TimeTag::Et(et)),
        _ => None,
    };
    let quat = |m: DMat3| DQuat::from_mat3(&m).normalize();
    let row = TrajectoryRow {
        frame: 0,
        line: 0,
        time,
        cam_w_km: cam_w,
        sun_w_km: sun_w,
        cam_from_w: Some(quat(cam_from_w)),
        body_from_w: body_from_w.map(quat),
        exposure_s: obs.exposure_s,
        extras: vec![obs.sources.iter().map(|s| file_name(s)).collect::<Vec<_>>().join("+"), attitude.label()],
    };
    Ok(ImportedFrame { obs, attitude, body_from_j2000, row, camera })
}

fn file_name(s: &str) -> String {
    Path::new(s).file_name().map_or_else(|| s.to_string(), |n| n.to_string_lossy().into_owned())
}

/// Phase angle at the body centre, deg (Sun - body - camera).
pub fn phase_deg(f: &ImportedFrame) -> f64 {
    angle_deg(f.row.sun_w_km, f.row.cam_w_km)
}

/// Runs the import: builds everything, then writes the CSV, the fragment, the JSON record and
/// the images. Prints the checks unless quiet.
pub fn run(opts: &ImportOptions) -> Result<Vec<ImportedFrame>> {
    let frames = build(opts)?;
    let cameras: Vec<Camera> = frames.iter().map(|f| f.camera).collect();
    if cameras.windows(2).any(|w| w[0] != w[1]) {
        return Err(Error::input(
            "regolith import",
            "the products have different cameras (size or K): import each instrument into its own CSV",
        ));
    }
    let traj = Trajectory {
        source: "regolith import".into(),
        rows: frames.iter().map(|f| f.row.clone()).collect(),
        extra_columns: vec!["x_source".into(), "x_attitude".into()],
    };
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut csv =
        format!("# written by regolith {}: regolith {}\n", env!("CARGO_PKG_VERSION"), args.join(" ")).into_bytes();
    csv.extend(comment_lines(&frames, opts));
    traj_csv::write_csv(&traj, &mut csv).map_err(|e| Error::other(e.to_string()))?;
    let toml_path = opts.out.with_extension("toml");
    let json_path = opts.out.with_extension("import.json");
    let fragment = scenario_fragment::scenario_fragment(&frames, opts);
    let mut images = Vec::new();
    if opts.image_out.is_some() {
        for f in &frames {
            if let Some(img) = &f.obs.image {
                let img = if opts.bin > 1 { img.binned(opts.bin as usize) } else { img.clone() };
                images.push((f.row.frame, img));
            }
        }
        if images.is_empty() {
            return Err(Error::input("--image-out", "none of the products carries pixels"));
        }
    }
    let record = record::import_record(&frames, opts);

    write_atomic(&opts.out, &csv)?;
    write_atomic(&toml_path, fragment.as_bytes())?;
    write_atomic(&json_path, &record)?;
    if let Some(dir) = &opts.image_out {
        std::fs::create_dir_all(dir).map_err(|e| Error::write(dir, e))?;
        let mut table = String::from("frame,png,exr,unit,png_offset,png_scale,source\n");
        for (frame, img) in &images {
            let (png, offset, scale) = png16(img)?;
            let exr = crate::output::encode::exr_y(
                &img.data.iter().map(|&v| v as f32).collect::<Vec<_>>(),
                img.width as u32,
                img.height as u32,
            )?;
            let name = format!("{frame:06}");
            write_atomic(&dir.join(format!("{name}.png")), &png)?;
            write_atomic(&dir.join(format!("{name}.exr")), &exr)?;
            let source = &frames[*frame as usize].row.extras[0];
            table.push_str(&format!("{frame},{name}.png,{name}.exr,{},{offset:e},{scale:e},{source}\n", img.unit));
        }
        write_atomic(&dir.join("real.csv"), table.as_bytes())?;
    }
    if !opts.quiet {
        print_report(&frames, opts);
    }
    Ok(frames)
}

/// A 16-bit PNG of the image, linear between its finite minimum and maximum; NaN is 0.
fn png16(img: &RealImage) -> Result<(Vec<u8>, f64, f64)> {
    let finite = img.data.iter().copied().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let (lo, hi) = if lo.is_finite() { (lo, hi.max(lo + f64::MIN_POSITIVE)) } else { (0.0, 1.0) };
    let scale = (hi - lo) / 65535.0;
    let dn: Vec<u16> = img
        .data
        .iter()
        .map(|&v| if v.is_finite() { ((v - lo) / scale).round().clamp(0.0, 65535.0) as u16 } else { 0 })
        .collect();
    let png = crate::output::encode::png_grey(&dn, img.width as u32, img.height as u32, 16)?;
    Ok((png, lo, scale))
}

fn comment_lines(frames: &[ImportedFrame], opts: &ImportOptions) -> Vec<u8> {
    let mut s = String::new();
    match opts.frame {
        RowFrame::Body => s.push_str("# W = the body-fixed frame of the target (no q_body columns)\n"),
        RowFrame::J2000 => s.push_str("# W = J2000 (EME2000); q_body = body_from_j2000\n"),
    }
    for f in frames {
        s.push_str(&format!(
            "# frame {}: {} ({}), attitude {}\n",
            f.row.frame,
            f.row.extras[0],
            f.obs.instrument.name(),
            describe(&f.attitude)
        ));
    }
    s.into_bytes()
}

fn describe(a: &Attitude) -> String {
    match a {
        Attitude::Product => "from the product (body-frame geometry)".into(),
        Attitude::ProductRotation => "from the product (its own J2000 to body-fixed rotation)".into(),
        Attitude::Model { preset, w_deg } => format!("rotation model `{preset}`, W = {w_deg:.4} deg"),
        Attitude::SubSpacecraft { preset, w_deg } => {
            format!("pole of `{preset}` + the product's sub-spacecraft longitude, W = {w_deg:.4} deg")
        }
    }
}

fn print_report(frames: &[ImportedFrame], opts: &ImportOptions) {
    for f in frames {
        println!(
            "frame {}: {} ({}), {}, range {:.3} km, phase {:.3} deg, attitude {}",
            f.row.frame,
            f.row.extras[0],
            f.obs.instrument.name(),
            f.obs
                .time_utc
                .clone()
                .or_else(|| f.obs.et_s.map(|et| format!("et {et:.4} s")))
                .as_deref()
                .unwrap_or("no time"),
            f.row.cam_w_km.length(),
            phase_deg(f),
            describe(&f.attitude)
        );
        if let Some(g) = &f.obs.grid {
            println!("  grid: {}", grid_words(g, f, opts.bin));
        }
        for c in &f.obs.checks {
            println!(
                "  check {:<48} stated {:>14.6} computed {:>14.6} diff {:>+11.6} {} {}",
                c.name,
                c.stated,
                c.computed,
                c.difference(),
                c.unit,
                if c.passes() { "ok".to_string() } else { format!("OUTSIDE {} {}", c.tolerance, c.unit) }
            );
        }
    }
    println!(
        "wrote {} row(s) to {} and {}{}",
        frames.len(),
        opts.out.display(),
        opts.out.with_extension("toml").display(),
        opts.image_out.as_ref().map_or(String::new(), |d| format!(", real frames in {}", d.display()))
    );
}

/// The stored grid in words, and the import's own binning of it.
fn grid_words(g: &super::observation::StoredGrid, f: &ImportedFrame, bin: u32) -> String {
    let stored = f.obs.camera.map_or(String::new(), |c| format!("{} x {} px, ", c.width, c.height));
    let binned = if bin > 1 {
        format!("; imported binned {bin} x {bin} to {} x {}", f.camera.width, f.camera.height)
    } else {
        String::new()
    };
    format!("{stored}{} ({}){binned}", g.kind.describe(), g.evidence)
}

/// `regolith import` on the command line.
#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    /// Mission products: FITS (Rosetta NavCam), PDS3 labels (attached or detached), Gaskell
    /// SUMFILEs, PNGs with FITS text chunks (OSIRIS-REx MapCam), ISIS3 cubes (OSIRIS-REx
    /// TAGCAMS).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Trajectory CSV to write; the scenario fragment goes beside it (same name, .toml).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Frame of the rows: body (W = body-fixed, the default) or j2000 (with q_body per row).
    #[arg(long, value_parser = ["body", "j2000"], default_value = "body")]
    pub frame: String,
    /// Body attitude of J2000 products: auto (sub-spacecraft point if the product has one,
    /// else the rotation model), model, or ssp.
    #[arg(long, value_parser = ["auto", "model", "ssp"], default_value = "auto")]
    pub attitude: String,
    /// Rotation preset instead of the one the target name picks (67p, eros, bennu, ryugu, itokawa).
    #[arg(long)]
    pub rotation: Option<String>,
    /// Write each real frame here in the render's orientation (NNNNNN.png 16-bit, NNNNNN.exr
    /// float, real.csv).
    #[arg(long = "image-out")]
    pub image_out: Option<PathBuf>,
    /// Bin camera and exported frames n x n (quick looks, small tests).
    #[arg(long, default_value_t = 1)]
    pub bin: u32,
    /// A SPICE instrument kernel (.ti) for products whose camera is in one (ISIS cubes; by
    /// default the kernel the cube's label names is looked for beside it). Repeatable: later
    /// kernels override earlier ones.
    #[arg(long = "kernel")]
    pub kernels: Vec<PathBuf>,
    /// The target's shape model (OBJ or PLY, body frame, km): the checks a product states at
    /// the boresight's surface point (NEAR MSI's phase, incidence, emission, slant distance)
    /// are computed there; without it the phase is checked at the body centre.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

impl ImportArgs {
    pub fn run(&self) -> Result<()> {
        let opts = ImportOptions {
            files: self.files.clone(),
            out: self.out.clone(),
            frame: if self.frame == "j2000" { RowFrame::J2000 } else { RowFrame::Body },
            attitude: match self.attitude.as_str() {
                "model" => AttitudeChoice::Model,
                "ssp" => AttitudeChoice::Ssp,
                _ => AttitudeChoice::Auto,
            },
            rotation: self.rotation.clone(),
            image_out: self.image_out.clone(),
            bin: self.bin,
            kernels: self.kernels.clone(),
            model: self.model.clone(),
            quiet: self.quiet,
        };
        run(&opts).map(|_| ())
    }
}
