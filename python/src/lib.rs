//! `regolith._regolith`: the Python classes over [`regolith::simulator::Simulator`]. No logic
//! of its own beyond turning arguments into a pose and frames into numpy arrays; errors are
//! `regolith.InputError` (a bad input, the CLI's exit 2, with the CLI's message) or
//! `regolith.RegolithError` (anything else).

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use toml::Value;

use regolith::error::Error;
use regolith::scenario::layers::{Override, resolve, resolve_json};
use regolith::sequence::FrameData;
use regolith::simulator::{self, ExposureChoice, Output, PoseRequest, TimeValue};
use regolith::trajectory::csv as traj_csv;

create_exception!(
    regolith,
    InputError,
    PyValueError,
    "A bad input: the message names the file or field, as the CLI's."
);
create_exception!(regolith, RegolithError, PyRuntimeError, "A failure that is not the input's (the CLI's exit 1).");

fn py_err(e: Error) -> PyErr {
    match e {
        Error::Input(_) => InputError::new_err(e.to_string()),
        Error::Other(_) => RegolithError::new_err(e.to_string()),
    }
}

fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// The body built once (model, refinement, features, trees, horizons) and the exposure in
/// force; renders any pose in memory, equal byte for byte to `regolith render`'s files.
#[pyclass(module = "regolith")]
struct Simulator {
    inner: simulator::Simulator,
}

#[pymethods]
impl Simulator {
    /// Simulator(scenario=None, model=None, family=None, threads=None, set=None)
    ///
    /// scenario: a TOML or JSON file's path, a dict (a scenario as the file would hold it),
    /// or None (the built-in default). model, family: as --model and --family; set: a list of
    /// "KEY=VALUE" strings, as --set. threads: the renderer's threads (None: all cores).
    #[new]
    #[pyo3(signature = (scenario=None, model=None, family=None, threads=None, set=None))]
    fn new(
        py: Python<'_>,
        scenario: Option<Bound<'_, PyAny>>,
        model: Option<PathBuf>,
        family: Option<String>,
        threads: Option<usize>,
        set: Option<Vec<String>>,
    ) -> PyResult<Self> {
        let mut overrides = Vec::new();
        if let Some(m) = model {
            overrides.push(Override::option("--model", "model.file", Value::String(m.display().to_string())));
        }
        if let Some(f) = family {
            overrides.push(Override::option("--family", "body.family", Value::String(f)));
        }
        for s in set.unwrap_or_default() {
            overrides.push(Override::parse_set(&s).map_err(py_err)?);
        }
        let resolved = match scenario {
            None => resolve(None, &overrides),
            Some(s) if s.is_instance_of::<PyDict>() => {
                let text: String = py.import("json")?.call_method1("dumps", (s,))?.extract()?;
                resolve_json(&text, "scenario dict", &overrides)
            }
            Some(s) => {
                let path: PathBuf = s.extract()?;
                resolve(Some(&path), &overrides)
            }
        }
        .map_err(py_err)?;
        let inner = py.detach(|| simulator::Simulator::new(&resolved, threads)).map_err(py_err)?;
        Ok(Simulator { inner })
    }

    /// render(cam_km, sun_km, q_cam=None, q_body=None, time=None, exposure_s=None, truth=None, frame=None)
    ///
    /// One frame from a pose: cam_km and sun_km are the camera and Sun relative to the body
    /// centre (km, the body frame; W when q_body, `body_from_w`, is given); q_cam is
    /// `cam_from_w` (None: look at the body centre); quaternions scalar first (w, x, y, z), as
    /// in the trajectory CSV. time: ISO-8601 UTC text or et seconds; exposure_s: this frame's
    /// exposure (camera models); frame: the id that seeds the sampler (default 0). truth: the
    /// truth to compute beyond the per-pixel maps ("limbs", "features"; None: all the
    /// scenario has). Returns a Frame.
    #[pyo3(signature = (cam_km, sun_km, q_cam=None, q_body=None, time=None, exposure_s=None, truth=None, frame=None))]
    #[allow(clippy::too_many_arguments)]
    fn render(
        &self,
        py: Python<'_>,
        cam_km: [f64; 3],
        sun_km: [f64; 3],
        q_cam: Option<[f64; 4]>,
        q_body: Option<[f64; 4]>,
        time: Option<Bound<'_, PyAny>>,
        exposure_s: Option<f64>,
        truth: Option<Vec<String>>,
        frame: Option<u64>,
    ) -> PyResult<Frame> {
        let time = match time {
            None => None,
            Some(t) => Some(match t.extract::<String>() {
                Ok(s) => TimeValue::Iso(s),
                Err(_) => TimeValue::Et(t.extract::<f64>()?),
            }),
        };
        let pose = PoseRequest { cam_km, sun_km, q_cam, q_body, time, exposure_s, frame };
        let wanted = wanted(truth)?;
        let sim = &self.inner;
        let data = py.detach(|| sim.render(&pose, wanted)).map_err(py_err)?;
        Frame::new(py, data)
    }

    /// render_rows(rows, truth=None)
    ///
    /// Every row of a trajectory (a CSV file's path, or a pandas DataFrame with the CSV's
    /// columns), with the flow between rows as the scenario asks. Returns a list of Frames.
    #[pyo3(signature = (rows, truth=None))]
    fn render_rows(&self, py: Python<'_>, rows: Bound<'_, PyAny>, truth: Option<Vec<String>>) -> PyResult<Vec<Frame>> {
        let traj = trajectory(&rows)?;
        let wanted = wanted(truth)?;
        let sim = &self.inner;
        let frames = py.detach(|| sim.render_rows(&traj, wanted)).map_err(py_err)?;
        frames.into_iter().map(|f| Frame::new(py, f)).collect()
    }

    /// The exposure in force, as manifest.json records it (mode, full scale, exposure time).
    #[getter]
    fn exposure<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_loads(py, &serde_json::to_string(&self.inner.exposure).expect("serialises"))
    }

    /// set_exposure(fixed=None, rows=None)
    ///
    /// fixed: the full-scale radiance (ideal detector, W m^-2 sr^-1) or the exposure time (a
    /// camera model, s); rows: auto exposure from a preview over these rows (a CSV path or a
    /// DataFrame). Returns the exposure now in force.
    #[pyo3(signature = (fixed=None, rows=None))]
    fn set_exposure<'py>(
        &mut self,
        py: Python<'py>,
        fixed: Option<f64>,
        rows: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let how = match (fixed, rows) {
            (Some(v), None) => ExposureChoice::Fixed(v),
            (None, Some(r)) => ExposureChoice::Preview(trajectory(&r)?),
            _ => return Err(InputError::new_err("set_exposure: give exactly one of fixed= and rows=")),
        };
        let sim = &mut self.inner;
        py.detach(|| sim.set_exposure(how).map(|_| ())).map_err(py_err)?;
        self.exposure(py)
    }

    /// The resolved scenario, as a dict.
    #[getter]
    fn scenario<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_loads(py, &serde_json::to_string(&self.inner.prepared.scenario).expect("serialises"))
    }

    /// (width, height) of the images, px.
    #[getter]
    fn size(&self) -> (u32, u32) {
        let k = &self.inner.prepared.intrinsics;
        (k.width, k.height)
    }
}

fn wanted(truth: Option<Vec<String>>) -> PyResult<regolith::sequence::TruthWanted> {
    Ok(match truth {
        None => regolith::sequence::TruthWanted::ALL,
        Some(names) => Output::wanted(&Output::parse_list(&names).map_err(py_err)?),
    })
}

/// A trajectory from a CSV path or anything with pandas' `to_csv`.
fn trajectory(rows: &Bound<'_, PyAny>) -> PyResult<regolith::trajectory::Trajectory> {
    if rows.hasattr("to_csv")? {
        let kwargs = PyDict::new(rows.py());
        kwargs.set_item("index", false)?;
        let text: String = rows.call_method("to_csv", (), Some(&kwargs))?.extract()?;
        return traj_csv::parse_csv(&text, "dataframe").map_err(py_err);
    }
    let path: PathBuf = rows.extract()?;
    traj_csv::read_csv(&path).map_err(py_err)
}

/// One rendered frame: image (the PNG's DN: uint8 or uint16, (h, w)), radiance (float32 W
/// m^-2 sr^-1 at the detector), depth (float32 km, NaN sky), normals (float32 (h, w, 3),
/// camera axes), mask (uint8: 0 sky, 1 body, 2 boulder), shadow (uint8), albedo, flow and
/// flow_back (float32 (h, w, 3)) or None, limbs / features / stars (the CSV text the run
/// writes) or None, and meta (the frames.csv row as a dict).
#[pyclass(module = "regolith")]
struct Frame {
    #[pyo3(get)]
    image: Py<PyAny>,
    #[pyo3(get)]
    radiance: Py<PyAny>,
    #[pyo3(get)]
    depth: Py<PyAny>,
    #[pyo3(get)]
    normals: Py<PyAny>,
    #[pyo3(get)]
    mask: Py<PyAny>,
    #[pyo3(get)]
    shadow: Py<PyAny>,
    #[pyo3(get)]
    albedo: Option<Py<PyAny>>,
    #[pyo3(get)]
    flow: Option<Py<PyAny>>,
    #[pyo3(get)]
    flow_back: Option<Py<PyAny>>,
    #[pyo3(get)]
    limbs: Option<String>,
    #[pyo3(get)]
    features: Option<String>,
    #[pyo3(get)]
    stars: Option<String>,
    #[pyo3(get)]
    meta: Py<PyAny>,
    data: FrameData,
}

impl Frame {
    fn new(py: Python<'_>, f: FrameData) -> PyResult<Frame> {
        let (h, w) = (f.height as usize, f.width as usize);
        let grid = |v: Bound<'_, PyArray1<f32>>| -> PyResult<Py<PyAny>> { Ok(v.reshape([h, w])?.into_any().unbind()) };
        let vec3 = |v: &[[f32; 3]]| -> PyResult<Py<PyAny>> {
            let flat: Vec<f32> = v.iter().flatten().copied().collect();
            Ok(PyArray1::from_vec(py, flat).reshape([h, w, 3])?.into_any().unbind())
        };
        let image = if f.bit_depth == 8 {
            let px: Vec<u8> = f.dn.iter().map(|&d| d.min(255) as u8).collect();
            PyArray1::from_vec(py, px).reshape([h, w])?.into_any().unbind()
        } else {
            PyArray1::from_slice(py, &f.dn).reshape([h, w])?.into_any().unbind()
        };
        let text = |b: &Option<Vec<u8>>| b.as_ref().map(|b| String::from_utf8_lossy(b).into_owned());
        let meta = json_loads(py, &serde_json::Value::Object(simulator::meta(&f)).to_string())?.unbind();
        Ok(Frame {
            image,
            radiance: grid(PyArray1::from_slice(py, &f.radiance))?,
            depth: grid(PyArray1::from_slice(py, &f.depth_km))?,
            normals: vec3(&f.normal_cam)?,
            mask: PyArray1::from_slice(py, &f.mask).reshape([h, w])?.into_any().unbind(),
            shadow: PyArray1::from_slice(py, &f.shadow).reshape([h, w])?.into_any().unbind(),
            albedo: f.albedo.as_ref().map(|a| grid(PyArray1::from_slice(py, a))).transpose()?,
            flow: f.flow.as_deref().map(vec3).transpose()?,
            flow_back: f.flow_back.as_deref().map(vec3).transpose()?,
            limbs: text(&f.limbs_csv),
            features: text(&f.features_csv),
            stars: text(&f.stars_csv),
            meta,
            data: f,
        })
    }
}

#[pymethods]
impl Frame {
    /// The frame's files as `regolith render` writes them: {relative path: bytes} (images/,
    /// depth/, normals/, masks/, shadow/, limbs/, ... named by the frame id).
    fn files<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for (path, bytes) in self.data.files().map_err(py_err)? {
            out.set_item(path, PyBytes::new(py, &bytes))?;
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!("<regolith.Frame {:06} {}x{}>", self.data.frame, self.data.width, self.data.height)
    }
}

#[pymodule]
fn _regolith(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Simulator>()?;
    m.add_class::<Frame>()?;
    m.add("InputError", m.py().get_type::<InputError>())?;
    m.add("RegolithError", m.py().get_type::<RegolithError>())?;
    Ok(())
}
