//! Frames on demand: the body built once, then any pose rendered in memory through the one
//! frame function the batch run uses ([`crate::sequence::render_frame_data`]), so a frame
//! equals the run's files for the same scenario and row byte for byte. The Python package
//! (`python/`) and the render server (`regolith serve`) are thin wrappers of [`Simulator`].
//!
//! A pose ([`PoseRequest`]) is a trajectory row: camera and Sun positions relative to the body
//! centre in km, in the body frame unless `q_body` (`body_from_w`) is given, and then in W;
//! quaternions scalar first (`w, x, y, z`), as in the trajectory CSV.

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::imaging::ExposureInfo;
use crate::scenario::Resolved;
use crate::sequence::{self, FrameData, Prepared, Rows, SetupCache, TruthWanted};
use crate::trajectory::{self, TimeTag, Trajectory, TrajectoryRow, motion};

/// One pose to render, as a caller states it (a Python call's arguments, a request's JSON).
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PoseRequest {
    /// Camera centre relative to the body centre, km (body frame, or W with `q_body`).
    pub cam_km: [f64; 3],
    /// Sun centre relative to the body centre, km (same frame as `cam_km`).
    pub sun_km: [f64; 3],
    /// `cam_from_w`, scalar first; absent: the camera looks at the body centre.
    #[serde(default)]
    pub q_cam: Option<[f64; 4]>,
    /// `body_from_w`, scalar first; absent: W is the body frame.
    #[serde(default)]
    pub q_body: Option<[f64; 4]>,
    /// ISO-8601 UTC text or seconds past J2000 TDB (frames.csv's `time`).
    #[serde(default)]
    pub time: Option<TimeValue>,
    /// This frame's exposure time, s (camera models; as a row's `exposure_s`).
    #[serde(default)]
    pub exposure_s: Option<f64>,
    /// Frame id: seeds the sampler and names the image in the meta (default 0).
    #[serde(default)]
    pub frame: Option<u64>,
}

/// A pose's time, as text or as a number.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum TimeValue {
    Iso(String),
    Et(f64),
}

/// The body built once and the exposure in force.
pub struct Simulator {
    pub prepared: Prepared,
    /// The exposure every frame is taken with: the scenario's (fixed, or auto over its own
    /// trajectory, as the run chooses it), until [`Simulator::set_exposure`] changes it.
    pub exposure: ExposureInfo,
    pool: Option<rayon::ThreadPool>,
}

/// Where a caller's errors are blamed (the Python call, the request body).
const SOURCE: &str = "pose";

impl Simulator {
    /// Builds the body, trees and horizons of `resolved` and fixes the exposure as `regolith
    /// render` would. `threads`: the renderer's worker threads (None: all cores).
    /// The set-up cache is the command line's default ([`SetupCache::from_env`]).
    pub fn new(resolved: &Resolved, threads: Option<usize>) -> Result<Self> {
        Self::with_cache(resolved, threads, &SetupCache::from_env())
    }

    /// [`Self::new`] with the set-up read from and stored in `cache`.
    pub fn with_cache(resolved: &Resolved, threads: Option<usize>, cache: &SetupCache) -> Result<Self> {
        let pool = match threads {
            None => None,
            Some(0) => return Err(Error::input("threads", "expected at least 1 thread")),
            Some(n) => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .map_err(|e| Error::other(format!("cannot start {n} threads: {e}")))?,
            ),
        };
        let run = || -> Result<(Prepared, ExposureInfo)> {
            let prepared = sequence::prepare_with(resolved, cache)?;
            let exposure = prepared.choose_exposure()?;
            Ok((prepared, exposure))
        };
        let (prepared, exposure) = match &pool {
            Some(p) => p.install(run)?,
            None => run()?,
        };
        Ok(Simulator { prepared, exposure, pool })
    }

    fn install<T: Send>(&self, job: impl FnOnce() -> T + Send) -> T {
        match &self.pool {
            Some(p) => p.install(job),
            None => job(),
        }
    }

    /// A pose as a one-row trajectory, checked as a CSV row is (finite positions away from the
    /// centre, unit quaternions, a positive exposure) and against the body (camera outside it,
    /// Sun far away). Errors name the field.
    pub fn row(&self, pose: &PoseRequest) -> Result<Trajectory> {
        let bad = |field: &str, m: String| Error::input_at(SOURCE, field, m);
        let vec = |field: &str, v: [f64; 3], what: &str| {
            if v.iter().any(|x| !x.is_finite()) {
                return Err(bad(field, format!("expected three finite numbers (km), got {v:?}")));
            }
            let v = glam::DVec3::from_array(v);
            if v == glam::DVec3::ZERO {
                return Err(bad(field, format!("{what} is at the body centre (0, 0, 0 km)")));
            }
            Ok(v)
        };
        let cam_w_km = vec("cam_km", pose.cam_km, "the camera")?;
        let sun_w_km = vec("sun_km", pose.sun_km, "the Sun")?;
        trajectory::check_positions(cam_w_km, sun_w_km).map_err(|(which, m)| {
            let field = match which {
                trajectory::Positions::Camera => "cam_km",
                trajectory::Positions::Sun => "sun_km",
                trajectory::Positions::Both => "cam_km, sun_km",
            };
            bad(field, m)
        })?;
        let quat = |field: &str, q: Option<[f64; 4]>| {
            q.map(|q| trajectory::unit_quaternion(q).map_err(|m| bad(field, m))).transpose()
        };
        let time = match &pose.time {
            None => None,
            Some(TimeValue::Iso(t)) => Some(TimeTag::from_iso(t).map_err(|m| bad("time", m))?),
            Some(TimeValue::Et(t)) if t.is_finite() => Some(TimeTag::Et(*t)),
            Some(TimeValue::Et(t)) => return Err(bad("time", format!("expected a finite et (s), got {t}"))),
        };
        if let Some(t) = pose.exposure_s
            && !(t.is_finite() && t > 0.0)
        {
            return Err(bad("exposure_s", format!("expected an exposure > 0 s, got {t}")));
        }
        let row = TrajectoryRow {
            frame: pose.frame.unwrap_or(0),
            line: 0,
            time,
            cam_w_km,
            sun_w_km,
            cam_from_w: quat("q_cam", pose.q_cam)?,
            body_from_w: quat("q_body", pose.q_body)?,
            exposure_s: pose.exposure_s,
            extras: Vec::new(),
        };
        let traj = Trajectory { source: SOURCE.into(), rows: vec![row], extra_columns: Vec::new() };
        self.check(&traj)?;
        Ok(traj)
    }

    /// Rows checked against the body; motion blur needs a sequence with times.
    fn check(&self, traj: &Trajectory) -> Result<()> {
        sequence::check_against_body(traj, &self.prepared.scene, &self.prepared.scenario)?;
        if self.prepared.scenario.motion.enabled && (traj.rows.len() < 2 || motion::row_times(traj).is_none()) {
            return Err(Error::input_at(
                "scenario",
                "motion.enabled",
                "motion blur needs a sequence of rows with a time or et column (render_rows); a single pose has no motion",
            ));
        }
        Ok(())
    }

    /// Renders one pose in memory.
    pub fn render(&self, pose: &PoseRequest, wanted: TruthWanted) -> Result<FrameData> {
        let traj = self.row(pose)?;
        Ok(self.render_at(&traj, 0, wanted))
    }

    /// Renders every row of a trajectory (checked against the body first), with the flow
    /// between its rows as the scenario asks.
    pub fn render_rows(&self, traj: &Trajectory, wanted: TruthWanted) -> Result<Vec<FrameData>> {
        self.check(traj)?;
        Ok((0..traj.rows.len()).map(|i| self.render_at(traj, i, wanted)).collect())
    }

    fn render_at(&self, traj: &Trajectory, i: usize, wanted: TruthWanted) -> FrameData {
        let p = &self.prepared;
        let times = if p.scenario.motion.enabled { motion::row_times(traj) } else { None };
        let rows = Rows { trajectory: traj, times: times.as_deref() };
        self.install(|| sequence::render_frame_data(p, &rows, i, &self.exposure, wanted, &|_| {}))
    }

    /// Sets the exposure: `Fixed` (the full-scale radiance of the ideal detector, W m^-2 sr^-1,
    /// or a camera model's exposure time, s), or `Preview` (auto exposure over the given rows,
    /// with the scenario's `exposure` table). Returns the exposure now in force.
    pub fn set_exposure(&mut self, how: ExposureChoice) -> Result<&ExposureInfo> {
        let p = &self.prepared;
        let mut scenario = p.scenario.clone();
        let traj = match how {
            ExposureChoice::Fixed(v) => {
                if !(v.is_finite() && v > 0.0) {
                    return Err(Error::input_at("exposure", "fixed", format!("expected a value > 0, got {v}")));
                }
                scenario.exposure.mode = "fixed".into();
                if p.imaging.detector.is_some() {
                    scenario.sensor.exposure_s = v;
                } else {
                    scenario.exposure.full_scale_radiance = v;
                }
                p.trajectory.clone()
            }
            ExposureChoice::Preview(traj) => {
                self.check(&traj)?;
                scenario.exposure.mode = "auto".into();
                traj
            }
        };
        let info = self.install(|| p.choose_exposure_over(&scenario, &traj))?;
        self.exposure = info;
        Ok(&self.exposure)
    }
}

/// How [`Simulator::set_exposure`] sets the exposure.
pub enum ExposureChoice {
    Fixed(f64),
    Preview(Trajectory),
}

/// What a caller can ask of a frame, by the names the Python package and the server use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    Image,
    Radiance,
    Depth,
    Normals,
    Mask,
    Shadow,
    Albedo,
    Limbs,
    Features,
    Stars,
    Flow,
    FlowBack,
}

impl Output {
    pub const ALL: [Output; 12] = [
        Output::Image,
        Output::Radiance,
        Output::Depth,
        Output::Normals,
        Output::Mask,
        Output::Shadow,
        Output::Albedo,
        Output::Limbs,
        Output::Features,
        Output::Stars,
        Output::Flow,
        Output::FlowBack,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Output::Image => "image",
            Output::Radiance => "radiance",
            Output::Depth => "depth",
            Output::Normals => "normals",
            Output::Mask => "mask",
            Output::Shadow => "shadow",
            Output::Albedo => "albedo",
            Output::Limbs => "limbs",
            Output::Features => "features",
            Output::Stars => "stars",
            Output::Flow => "flow",
            Output::FlowBack => "flow_back",
        }
    }

    /// The outputs named in `names`; Err names the first unknown one and lists the known.
    pub fn parse_list<S: AsRef<str>>(names: &[S]) -> Result<Vec<Output>> {
        names
            .iter()
            .map(|n| {
                let n = n.as_ref();
                Output::ALL.into_iter().find(|o| o.name() == n).ok_or_else(|| {
                    let known: Vec<&str> = Output::ALL.iter().map(|o| o.name()).collect();
                    Error::input_at(
                        SOURCE,
                        "outputs",
                        format!("unknown output {n:?}; expected some of {}", known.join(", ")),
                    )
                })
            })
            .collect()
    }

    /// The truth beyond the per-pixel maps that `outputs` need.
    pub fn wanted(outputs: &[Output]) -> TruthWanted {
        TruthWanted {
            limbs: outputs.contains(&Output::Limbs),
            features: outputs.contains(&Output::Features),
            flow: outputs.contains(&Output::Flow) || outputs.contains(&Output::FlowBack),
        }
    }
}

/// frames.csv's row of a frame as a JSON object: each cell a number where it reads as a
/// finite one (`frame` an integer), else its text (`nan`, the time, the image's path).
pub fn meta(frame: &FrameData) -> serde_json::Map<String, serde_json::Value> {
    use serde_json::Value;
    frame
        .header
        .iter()
        .zip(&frame.cells)
        .map(|(k, c)| {
            let v = if k == "frame" {
                c.parse::<u64>().map(Value::from).unwrap_or_else(|_| Value::from(c.as_str()))
            } else if k == "time" || k == "image" || k.starts_with("x_") {
                Value::from(c.as_str())
            } else {
                match c.parse::<f64>() {
                    Ok(x) if x.is_finite() => Value::from(x),
                    _ => Value::from(c.as_str()),
                }
            };
            (k.clone(), v)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_json_refuses_unknown_fields_and_nan_naming_them() {
        let e =
            serde_json::from_str::<PoseRequest>(r#"{"cam_km": [1, 2, 3], "sun_km": [1, 2, 3], "fov": 3}"#).unwrap_err();
        assert!(e.to_string().contains("unknown field `fov`"), "{e}");
        assert!(serde_json::from_str::<PoseRequest>(r#"{"cam_km": [NaN, 2, 3], "sun_km": [1, 2, 3]}"#).is_err());
        let ok: PoseRequest =
            serde_json::from_str(r#"{"cam_km": [1, 2, 3], "sun_km": [4, 5, 6], "time": 12.5}"#).unwrap();
        assert_eq!(ok.time, Some(TimeValue::Et(12.5)));
    }
}
