//! `regolith export DIR`: a render folder as datasets other tools read without conversion: a
//! COLMAP text model (cameras, posed images, the landmarks as 3D points with their tracks),
//! EuRoC-style `poses.csv` and KITTI-style `poses.txt`.
//!
//! It reads only the folder (manifest.json, frames.csv, landmarks.csv, features/), so it works
//! on any finished or partial render, and `--frames` / `--shard` pick frames as `render` does
//! (shard I of N: the frames whose position in frames.csv is I-1 modulo N), each shard a
//! self-contained dataset. Lengths are written in `--unit` (metres by default: the unit of the
//! visual-odometry datasets); the world frame is the body-fixed frame.

pub mod colmap;
pub mod poses;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};

use crate::camera::Intrinsics;
use crate::error::{Error, Result};
use crate::geometry::frames::quat_from_wxyz;
use crate::output::frame_writer::write_atomic;
use crate::trajectory::parse_iso_utc;

/// One frame of frames.csv.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub frame: u64,
    /// Seconds past J2000 TDB (from the `time` column), None when the trajectory had no time.
    pub et_s: Option<f64>,
    /// Image path relative to the folder (`images/000000.png`).
    pub image: String,
    /// `v_cam = cam_from_body * v_body` (OpenCV camera axes).
    pub cam_from_body: DQuat,
    /// Camera centre, body frame, km.
    pub cam_body_km: DVec3,
}

/// A landmark sighting in one frame: id, (u, v) px, lit fraction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    pub id: u32,
    pub u: f64,
    pub v: f64,
    pub lit_fraction: f64,
}

/// What an export needs of a render folder.
pub struct Folder {
    pub dir: PathBuf,
    /// The camera as manifest.json gives it (pixel centre of the top-left pixel at (0, 0)).
    pub camera: Intrinsics,
    pub frames: Vec<Frame>,
}

/// Which datasets to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Format {
    /// `colmap/cameras.txt`, `images.txt`, `points3D.txt`.
    Colmap,
    /// `poses.csv`: EuRoC ground-truth layout, camera to world.
    Euroc,
    /// `poses.txt` (3 x 4 camera-to-world, row major) and `times.txt`.
    Kitti,
}

impl Format {
    /// `colmap`, `euroc`, `kitti` or `all`, comma separated.
    pub fn parse_list(text: &str) -> Result<Vec<Format>> {
        let mut out = Vec::new();
        for name in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            match name {
                "colmap" => out.push(Format::Colmap),
                "euroc" => out.push(Format::Euroc),
                "kitti" => out.push(Format::Kitti),
                "all" => out.extend([Format::Colmap, Format::Euroc, Format::Kitti]),
                other => {
                    return Err(Error::input("--format", format!("`{other}`: expected colmap, euroc, kitti or all")));
                }
            }
        }
        if out.is_empty() {
            return Err(Error::input("--format", "expected colmap, euroc, kitti or all"));
        }
        out.sort();
        out.dedup();
        Ok(out)
    }
}

/// Length unit of the exported files.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Unit {
    Metre,
    Kilometre,
}

impl Unit {
    /// Factor from km.
    pub fn per_km(self) -> f64 {
        match self {
            Unit::Metre => 1000.0,
            Unit::Kilometre => 1.0,
        }
    }

    pub fn symbol(self) -> &'static str {
        match self {
            Unit::Metre => "m",
            Unit::Kilometre => "km",
        }
    }
}

/// How an export goes.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    pub formats: Vec<Format>,
    /// Output folder (default DIR/export).
    pub out: Option<PathBuf>,
    /// Inclusive frame ids.
    pub frames: Option<(u64, u64)>,
    /// Shard I of N (1-based), over the selected frames in frames.csv order.
    pub shard: Option<(u32, u32)>,
    pub unit: Unit,
    /// COLMAP: landmarks seen in fewer exported images are left out.
    pub min_track: usize,
    /// COLMAP: sightings with a lit fraction below this are left out (0: every visible one).
    pub lit_min: f64,
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => {
            Error::input(path.display().to_string(), "not found (is this a regolith render folder?)")
        }
        _ => Error::read(path, e),
    })
}

/// A CSV's rows as maps from column name to cell, checking that `required` columns exist.
fn read_table(path: &Path, required: &[&str]) -> Result<Vec<(usize, BTreeMap<String, String>)>> {
    let text = read_text(path)?;
    let source = path.display().to_string();
    let mut r = csv::ReaderBuilder::new().from_reader(text.as_bytes());
    let header: Vec<String> = r
        .headers()
        .map_err(|e| Error::input_at(&source, "line 1", format!("unreadable header: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    let missing: Vec<&str> = required.iter().copied().filter(|c| !header.iter().any(|h| h == c)).collect();
    if !missing.is_empty() {
        return Err(Error::input_at(&source, "line 1", format!("missing columns {}", missing.join(", "))));
    }
    let mut rows = Vec::new();
    for (i, rec) in r.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| Error::input_at(&source, format!("line {line}"), e.to_string()))?;
        rows.push((line, header.iter().cloned().zip(rec.iter().map(str::to_string)).collect()));
    }
    Ok(rows)
}

fn number(source: &Path, line: usize, row: &BTreeMap<String, String>, col: &str) -> Result<f64> {
    let cell = row.get(col).map(String::as_str).unwrap_or("");
    cell.trim().parse::<f64>().map_err(|_| {
        Error::input_at(
            source.display().to_string(),
            format!("line {line}, column {col}"),
            format!("expected a number, got `{cell}`"),
        )
    })
}

impl Folder {
    /// Reads manifest.json and frames.csv of a render folder.
    pub fn open(dir: &Path) -> Result<Folder> {
        let manifest_path = dir.join("manifest.json");
        let manifest: serde_json::Value = serde_json::from_str(&read_text(&manifest_path)?)
            .map_err(|e| Error::input(manifest_path.display().to_string(), format!("not JSON: {e}")))?;
        let cam = &manifest["camera"];
        let bad = |what: &str| {
            Error::input(manifest_path.display().to_string(), format!("camera.{what} missing or not a number"))
        };
        let k = |r: usize, c: usize| cam["K"][r][c].as_f64().ok_or_else(|| bad("K"));
        let mut distortion = [0.0; 5];
        if let Some(list) = cam["distortion"]["coefficients_k1_k2_p1_p2_k3"].as_array() {
            for (d, v) in distortion.iter_mut().zip(list) {
                *d = v.as_f64().ok_or_else(|| bad("distortion"))?;
            }
        }
        let camera = Intrinsics {
            width: cam["width"].as_u64().ok_or_else(|| bad("width"))? as u32,
            height: cam["height"].as_u64().ok_or_else(|| bad("height"))? as u32,
            fx: k(0, 0)?,
            fy: k(1, 1)?,
            cx: k(0, 2)?,
            cy: k(1, 2)?,
            distortion,
        };
        let frames_path = dir.join("frames.csv");
        let cols =
            ["q_cam_body_w", "q_cam_body_x", "q_cam_body_y", "q_cam_body_z", "cam_body_x", "cam_body_y", "cam_body_z"];
        let mut required = vec!["frame", "time", "image"];
        required.extend(cols);
        let mut frames = Vec::new();
        for (line, row) in read_table(&frames_path, &required)? {
            let v: Vec<f64> = cols.iter().map(|c| number(&frames_path, line, &row, c)).collect::<Result<_>>()?;
            let time = row["time"].trim();
            let et_s = if time.is_empty() {
                None
            } else {
                Some(time.parse::<f64>().or_else(|_| parse_iso_utc(time)).map_err(|e| {
                    Error::input_at(
                        frames_path.display().to_string(),
                        format!("line {line}, column time"),
                        e.to_string(),
                    )
                })?)
            };
            frames.push(Frame {
                frame: number(&frames_path, line, &row, "frame")? as u64,
                et_s,
                image: row["image"].clone(),
                cam_from_body: quat_from_wxyz([v[0], v[1], v[2], v[3]]).normalize(),
                cam_body_km: DVec3::new(v[4], v[5], v[6]),
            });
        }
        Ok(Folder { dir: dir.to_path_buf(), camera, frames })
    }

    /// The landmark catalogue: id -> body-frame position, km.
    pub fn landmarks(&self) -> Result<BTreeMap<u32, DVec3>> {
        let path = self.dir.join("landmarks.csv");
        if !path.exists() {
            return Err(Error::input(
                path.display().to_string(),
                "not found: render with truth.features = true and truth.landmarks > 0 for a COLMAP model",
            ));
        }
        let mut out = BTreeMap::new();
        for (line, row) in read_table(&path, &["id", "x", "y", "z"])? {
            let p = DVec3::new(
                number(&path, line, &row, "x")?,
                number(&path, line, &row, "y")?,
                number(&path, line, &row, "z")?,
            );
            out.insert(number(&path, line, &row, "id")? as u32, p);
        }
        Ok(out)
    }

    /// The landmarks visible in `frame` (features/NNNNNN.csv rows of kind `landmark` with
    /// `in_view` and `visible` set).
    pub fn sightings(&self, frame: u64) -> Result<Vec<Sighting>> {
        let path = self.dir.join("features").join(format!("{frame:06}.csv"));
        if !path.exists() {
            return Err(Error::input(path.display().to_string(), "not found: render with truth.features = true"));
        }
        let cols = ["id", "kind", "u", "v", "in_view", "visible", "lit_fraction"];
        let mut out = Vec::new();
        for (line, row) in read_table(&path, &cols)? {
            if row["kind"] != "landmark" || row["in_view"] != "1" || row["visible"] != "1" {
                continue;
            }
            out.push(Sighting {
                id: number(&path, line, &row, "id")? as u32,
                u: number(&path, line, &row, "u")?,
                v: number(&path, line, &row, "v")?,
                lit_fraction: number(&path, line, &row, "lit_fraction").unwrap_or(f64::NAN),
            });
        }
        Ok(out)
    }

    /// The frames an export takes: `--frames` then `--shard`, in frames.csv order.
    pub fn select(&self, opts: &ExportOptions) -> Result<Vec<&Frame>> {
        let mut chosen: Vec<&Frame> = self.frames.iter().collect();
        if let Some((a, b)) = opts.frames {
            chosen.retain(|f| (a..=b).contains(&f.frame));
        }
        if let Some((i, n)) = opts.shard {
            chosen = chosen
                .into_iter()
                .enumerate()
                .filter(|(k, _)| k % n as usize == (i - 1) as usize)
                .map(|(_, f)| f)
                .collect();
        }
        if chosen.is_empty() {
            return Err(Error::input(
                self.dir.join("frames.csv").display().to_string(),
                "the selection holds no frame",
            ));
        }
        Ok(chosen)
    }
}

/// `regolith export`: writes the datasets asked for; returns the files written.
pub fn run(dir: &Path, opts: &ExportOptions) -> Result<Vec<PathBuf>> {
    let folder = Folder::open(dir)?;
    let frames = folder.select(opts)?;
    let out = opts.out.clone().unwrap_or_else(|| dir.join("export"));
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    for format in &opts.formats {
        match format {
            Format::Colmap => {
                let model = colmap::Model::build(&folder, &frames, opts)?;
                files.push((out.join("colmap").join("cameras.txt"), model.cameras_txt()));
                files.push((out.join("colmap").join("images.txt"), model.images_txt()));
                files.push((out.join("colmap").join("points3D.txt"), model.points3d_txt()));
            }
            Format::Euroc => files.push((out.join("poses.csv"), poses::euroc_csv(&frames, opts.unit))),
            Format::Kitti => {
                files.push((out.join("poses.txt"), poses::kitti_txt(&frames, opts.unit)));
                files.push((out.join("times.txt"), poses::times_txt(&frames)));
            }
        }
    }
    for (path, bytes) in &files {
        write_atomic(path, bytes)?;
    }
    Ok(files.into_iter().map(|(p, _)| p).collect())
}

/// Shortest round-trip text of a float (-0 written as 0).
pub(crate) fn num(x: f64) -> String {
    format!("{}", x + 0.0)
}
