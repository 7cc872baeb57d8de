//! `regolith serve`: a render server for closed-loop tests. One body per server (built once,
//! [`Simulator`]); HTTP/1.1 through `tiny_http`.
//!
//! Protocol (docs/closed-loop.md): `POST /render` with a JSON object (a [`PoseRequest`]'s
//! fields plus `outputs`, a list of [`Output`] names) answers 200 with an `.npz` body (one
//! `.npy` per array output, `limbs.csv` / `features.csv` / `stars.csv` as the run writes
//! them, and `meta.json`: the frames.csv row and the exposure); `GET /health` and
//! `GET /scenario` answer JSON; any bad request answers 4xx with `{"error": "..."}` naming
//! the field, and 503 when the queue is full.
//!
//! Requests are checked on the accepting thread and queued (bounded) to one render thread, so
//! frames are rendered one at a time in arrival order and a reply depends only on its request:
//! deterministic whatever the number of clients. A client that goes away mid-reply costs its
//! own reply only.

use std::io::{Cursor, Read, Write};
use std::sync::mpsc::{self, SyncSender, TrySendError};
use std::thread;

use tiny_http::{Header, Method, Request, Response, Server, StatusCode};

use crate::error::{Error, Result};
use crate::output::npy;
use crate::scenario::Resolved;
use crate::sequence::FrameData;
use crate::simulator::{self, Output, PoseRequest, Simulator};
use crate::trajectory::Trajectory;

/// How a server runs, beyond its scenario.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// HOST:PORT to listen on (port 0: any free port, printed).
    pub listen: String,
    /// Renderer worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Requests checked and waiting beyond the one being rendered; more get 503.
    pub queue: usize,
}

/// The largest request body read, bytes (a pose is ~200).
pub const MAX_BODY_BYTES: usize = 64 * 1024;

/// A checked request waiting for the render thread.
struct Job {
    request: Request,
    rows: Trajectory,
    outputs: Vec<Output>,
}

/// A bound server: its address is known before it serves.
pub struct RenderServer {
    http: Server,
    sim: Simulator,
    queue: usize,
    scenario_json: String,
}

impl RenderServer {
    /// Builds the body and binds the address.
    pub fn bind(resolved: &Resolved, opts: &ServeOptions) -> Result<Self> {
        let sim = Simulator::new(resolved, opts.threads)?;
        let http = Server::http(&opts.listen)
            .map_err(|e| Error::input("--listen", format!("cannot listen on {}: {e}", opts.listen)))?;
        let scenario_json = serde_json::json!({
            "scenario": sim.prepared.scenario,
            "exposure": sim.exposure,
            "width": sim.prepared.intrinsics.width,
            "height": sim.prepared.intrinsics.height,
            "outputs": Output::ALL.iter().map(|o| o.name()).collect::<Vec<_>>(),
        })
        .to_string();
        Ok(RenderServer { http, sim, queue: opts.queue, scenario_json })
    }

    /// The address bound (HOST:PORT).
    pub fn addr(&self) -> String {
        self.http.server_addr().to_string()
    }

    /// The simulator behind it.
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// Serves until the process ends.
    pub fn serve(self) -> Result<()> {
        let RenderServer { http, sim, queue, scenario_json } = self;
        let (tx, rx) = mpsc::sync_channel::<Job>(queue);
        thread::scope(|s| {
            let sim = &sim;
            s.spawn(move || {
                for job in rx {
                    let reply = render_reply(sim, &job);
                    // A client gone mid-reply loses its reply only.
                    let _ = job.request.respond(reply);
                }
            });
            for request in http.incoming_requests() {
                accept(sim, request, &tx, &scenario_json);
            }
        });
        Ok(())
    }
}

/// `regolith serve`: binds, says where on standard output, serves.
pub fn run(resolved: &Resolved, opts: &ServeOptions) -> Result<()> {
    let server = RenderServer::bind(resolved, opts)?;
    println!("regolith: serving on http://{}", server.addr());
    let _ = std::io::stdout().flush();
    server.serve()
}

type Reply = Response<Cursor<Vec<u8>>>;

fn json_reply(status: u16, body: String) -> Reply {
    let header = Header::from_bytes("Content-Type", "application/json").expect("a valid header");
    Response::from_data(body.into_bytes()).with_status_code(StatusCode(status)).with_header(header)
}

fn error_reply(status: u16, message: impl std::fmt::Display) -> Reply {
    json_reply(status, serde_json::json!({ "error": message.to_string() }).to_string())
}

/// Answers what needs no render at once; checks a render request and queues it.
fn accept(sim: &Simulator, mut request: Request, tx: &SyncSender<Job>, scenario_json: &str) {
    let path = request.url().split('?').next().unwrap_or("").to_string();
    let reply = match (request.method(), path.as_str()) {
        (Method::Get, "/health") => json_reply(200, r#"{"status": "ok"}"#.into()),
        (Method::Get, "/scenario") => json_reply(200, scenario_json.to_string()),
        (Method::Post, "/render") => match check(sim, &mut request) {
            Ok((rows, outputs)) => match tx.try_send(Job { request, rows, outputs }) {
                Ok(()) => return,
                Err(TrySendError::Full(job)) => {
                    let _ = job.request.respond(error_reply(503, "the render queue is full; retry later"));
                    return;
                }
                Err(TrySendError::Disconnected(job)) => {
                    let _ = job.request.respond(error_reply(500, "the render thread has stopped"));
                    return;
                }
            },
            Err((status, message)) => error_reply(status, message),
        },
        (_, "/health" | "/scenario" | "/render") => {
            error_reply(405, format!("{} is not allowed on {path}", request.method()))
        }
        _ => error_reply(404, format!("no such endpoint {path:?}; expected POST /render, GET /health, GET /scenario")),
    };
    let _ = request.respond(reply);
}

/// A render request's body read and checked: the pose as a one-row trajectory and the outputs.
fn check(sim: &Simulator, request: &mut Request) -> std::result::Result<(Trajectory, Vec<Output>), (u16, String)> {
    if request.body_length().is_some_and(|n| n > MAX_BODY_BYTES) {
        return Err((413, format!("request body over {MAX_BODY_BYTES} bytes")));
    }
    let mut body = Vec::new();
    request
        .as_reader()
        .take(MAX_BODY_BYTES as u64 + 1)
        .read_to_end(&mut body)
        .map_err(|e| (400, format!("cannot read the request body: {e}")))?;
    if body.len() > MAX_BODY_BYTES {
        return Err((413, format!("request body over {MAX_BODY_BYTES} bytes")));
    }
    parse(sim, &body).map_err(|e| (400, e))
}

/// The JSON object of a render request: a pose and `outputs` (default image and depth).
fn parse(sim: &Simulator, body: &[u8]) -> std::result::Result<(Trajectory, Vec<Output>), String> {
    let mut value: serde_json::Value =
        serde_json::from_slice(body).map_err(|e| format!("request: the body is not JSON: {e}"))?;
    let object = value.as_object_mut().ok_or("request: expected a JSON object {\"cam_km\": [x, y, z], ...}")?;
    let outputs = match object.remove("outputs") {
        None => vec![Output::Image, Output::Depth],
        Some(v) => {
            let names: Vec<String> = serde_json::from_value(v).map_err(|_| {
                "pose: outputs: expected a list of output names, e.g. [\"image\", \"depth\"]".to_string()
            })?;
            Output::parse_list(&names).map_err(|e| e.to_string())?
        }
    };
    if outputs.iter().any(|o| matches!(o, Output::Flow | Output::FlowBack)) {
        return Err("pose: outputs: flow needs a next or previous row; a single pose has none".into());
    }
    let pose: PoseRequest = serde_json::from_value(value).map_err(|e| format!("pose: {e}"))?;
    let rows = sim.row(&pose).map_err(|e| e.to_string())?;
    Ok((rows, outputs))
}

/// Renders a checked request into its `.npz` reply.
fn render_reply(sim: &Simulator, job: &Job) -> Reply {
    let frames = match sim.render_rows(&job.rows, Output::wanted(&job.outputs)) {
        Ok(f) => f,
        Err(e) => return error_reply(if e.is_input() { 400 } else { 500 }, e),
    };
    match npz(sim, &frames[0], &job.outputs) {
        Ok(bytes) => {
            let header = Header::from_bytes("Content-Type", "application/octet-stream").expect("a valid header");
            Response::from_data(bytes).with_header(header)
        }
        Err(e) => error_reply(500, e),
    }
}

/// The arrays `outputs` name, as `.npy` entries of a stored (uncompressed) zip, and `meta.json`.
pub fn npz(sim: &Simulator, f: &FrameData, outputs: &[Output]) -> Result<Vec<u8>> {
    let (w, h) = (f.width as usize, f.height as usize);
    let grid = [h, w];
    let vec3 = [h, w, 3];
    let flat3 = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
    let mut entries: Vec<(String, Vec<u8>)> = Vec::new();
    for &o in outputs {
        let entry = match o {
            Output::Image if f.bit_depth == 8 => {
                let px: Vec<u8> = f.dn.iter().map(|&d| d.min(255) as u8).collect();
                Some(("image.npy", npy::u8_array(&grid, &px)))
            }
            Output::Image => Some(("image.npy", npy::u16_array(&grid, &f.dn))),
            Output::Radiance => Some(("radiance.npy", npy::f32_array(&grid, f.radiance.iter().copied()))),
            Output::Depth => Some(("depth.npy", npy::f32_array(&grid, f.depth_km.iter().copied()))),
            Output::Normals => Some(("normals.npy", npy::f32_array(&vec3, flat3(&f.normal_cam).into_iter()))),
            Output::Mask => Some(("mask.npy", npy::u8_array(&grid, &f.mask))),
            Output::Shadow => Some(("shadow.npy", npy::u8_array(&grid, &f.shadow))),
            Output::Albedo => f.albedo.as_ref().map(|a| ("albedo.npy", npy::f32_array(&grid, a.iter().copied()))),
            Output::Limbs => f.limbs_csv.clone().map(|b| ("limbs.csv", b)),
            Output::Features => f.features_csv.clone().map(|b| ("features.csv", b)),
            Output::Stars => f.stars_csv.clone().map(|b| ("stars.csv", b)),
            Output::Flow => f.flow.as_ref().map(|v| ("flow.npy", npy::f32_array(&vec3, flat3(v).into_iter()))),
            Output::FlowBack => {
                f.flow_back.as_ref().map(|v| ("flow_back.npy", npy::f32_array(&vec3, flat3(v).into_iter())))
            }
        };
        if let Some((name, bytes)) = entry {
            entries.push((name.to_string(), bytes));
        }
    }
    let meta = serde_json::json!({ "frame": simulator::meta(f), "exposure": sim.exposure });
    entries.push(("meta.json".into(), meta.to_string().into_bytes()));
    zip_stored(&entries)
}

fn zip_stored(entries: &[(String, Vec<u8>)]) -> Result<Vec<u8>> {
    use zip::write::SimpleFileOptions;
    let fail = |e: zip::result::ZipError| Error::other(format!("npz encoding failed: {e}"));
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let options = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored).large_file(false);
    for (name, bytes) in entries {
        zip.start_file(name.as_str(), options).map_err(fail)?;
        zip.write_all(bytes).map_err(|e| Error::other(format!("npz encoding failed: {e}")))?;
    }
    Ok(zip.finish().map_err(fail)?.into_inner())
}
