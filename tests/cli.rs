//! The command line end to end: bad inputs, determinism across threads and shards, an
//! interrupted run resumed, and trajectories written then read back.

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::*;

/// Small but real: the built-in body and orbit, 64 x 64 px, 8 spp.
const SMALL: &[&str] = &["--width", "64", "--height", "64", "--spp", "8", "--set", "trajectory.frames=6", "--quiet"];

fn render(out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["render", "--out", out.to_str().unwrap()];
    args.extend_from_slice(SMALL);
    args.extend_from_slice(extra);
    regolith(&args)
}

fn ok(o: &std::process::Output) {
    assert!(o.status.success(), "exit {:?}: {}", o.status.code(), stderr(o));
}

/// Every frame file of a folder (relative path -> bytes), without the bookkeeping.
fn frame_files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for sub in ["images", "depth", "normals", "masks", "shadow"] {
        for e in std::fs::read_dir(dir.join(sub)).into_iter().flatten().flatten() {
            out.insert(format!("{sub}/{}", e.file_name().to_string_lossy()), std::fs::read(e.path()).unwrap());
        }
    }
    out
}

fn csv_rows(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("frames.csv")).unwrap().lines().skip(1).map(String::from).collect()
}

#[test]
fn the_same_scenario_gives_the_same_bytes_for_any_thread_count_and_sharding() {
    let root = scratch("determinism");
    let (one, two) = (root.join("t1"), root.join("t2"));
    ok(&render(&one, &["--threads", "1"]));
    ok(&render(&two, &["--threads", "2"]));
    let manifest = std::fs::read(one.join("manifest.json")).unwrap();
    assert_eq!(manifest, std::fs::read(two.join("manifest.json")).unwrap(), "manifests (with every SHA-256) differ");
    assert_eq!(frame_files(&one).len(), 30);

    // Two shards in their own folders hold exactly the files of the single run.
    let (s1, s2) = (root.join("s1"), root.join("s2"));
    ok(&render(&s1, &["--shard", "1/2"]));
    ok(&render(&s2, &["--shard", "2/2", "--threads", "1"]));
    let mut merged = frame_files(&s1);
    merged.extend(frame_files(&s2));
    assert_eq!(merged, frame_files(&one));
    let mut rows = [csv_rows(&s1), csv_rows(&s2)].concat();
    rows.sort_by_key(|r| r.split(',').next().unwrap().parse::<u64>().unwrap());
    assert_eq!(rows, csv_rows(&one));

    // Shards run one after the other into one folder give the single run's manifest.
    let both = root.join("both");
    ok(&render(&both, &["--shard", "1/2"]));
    ok(&render(&both, &["--shard", "2/2", "--resume"]));
    assert_eq!(std::fs::read(both.join("manifest.json")).unwrap(), manifest);

    // Split first bounces draw from their own stratified set: still the same bytes for any
    // thread count, and a different (less noisy) image than one bounce ray per sample.
    let (k1, k2) = (root.join("k1"), root.join("k2"));
    ok(&render(&k1, &["--threads", "1", "--set", "render.first_bounce_rays=3"]));
    ok(&render(&k2, &["--threads", "2", "--set", "render.first_bounce_rays=3"]));
    assert_eq!(std::fs::read(k1.join("manifest.json")).unwrap(), std::fs::read(k2.join("manifest.json")).unwrap());
    assert_ne!(frame_files(&k1)["images/000000.png"], frame_files(&one)["images/000000.png"]);

    // A different seed is a different image.
    let other = root.join("seed");
    ok(&render(&other, &["--seed", "7"]));
    assert_ne!(frame_files(&other)["images/000000.png"], frame_files(&one)["images/000000.png"]);
}

#[test]
fn a_killed_run_resumed_gives_the_files_of_an_uninterrupted_run() {
    let root = scratch("resume");
    let args = [
        "--width",
        "96",
        "--height",
        "96",
        "--spp",
        "64",
        "--set",
        "trajectory.frames=10",
        "--quiet",
        "--threads",
        "1",
    ];
    let full = root.join("full");
    let mut a = vec!["render", "--out", full.to_str().unwrap()];
    a.extend_from_slice(&args);
    ok(&regolith(&a));

    let cut = root.join("cut");
    let mut child = Command::new(env!("CARGO_BIN_EXE_regolith"))
        .args(["render", "--out", cut.to_str().unwrap()])
        .args(args)
        .env("REGOLITH_CACHE", "off")
        .spawn()
        .unwrap();
    let marker = cut.join(".regolith/frames/000002.json");
    let start = Instant::now();
    while !marker.exists() && start.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(marker.exists(), "the run never finished frame 2");
    let finished: Vec<_> = (0..10).filter(|f| cut.join(format!(".regolith/frames/{f:06}.json")).exists()).collect();
    assert!(finished.len() < 10, "the run finished before it was killed; nothing to resume");
    let before: Vec<_> = finished
        .iter()
        .map(|f| std::fs::metadata(cut.join(format!("images/{f:06}.png"))).unwrap().modified().unwrap())
        .collect();

    // Without --resume or --force a non-empty folder is refused.
    let mut again = vec!["render", "--out", cut.to_str().unwrap()];
    again.extend_from_slice(&args);
    let refused = regolith(&again);
    assert_eq!(refused.status.code(), Some(2));
    assert!(stderr(&refused).contains("--resume"), "{}", stderr(&refused));

    again.push("--resume");
    ok(&regolith(&again));
    assert_eq!(std::fs::read(cut.join("manifest.json")).unwrap(), std::fs::read(full.join("manifest.json")).unwrap());
    assert_eq!(frame_files(&cut), frame_files(&full));
    // Finished frames were not rendered again.
    for (f, t) in finished.iter().zip(before) {
        assert_eq!(std::fs::metadata(cut.join(format!("images/{f:06}.png"))).unwrap().modified().unwrap(), t);
    }
    // No temporary left behind.
    assert!(
        std::fs::read_dir(cut.join("images"))
            .unwrap()
            .flatten()
            .all(|e| !e.file_name().to_string_lossy().starts_with('.'))
    );
}

#[test]
fn generated_trajectories_are_read_back_unchanged() {
    let root = scratch("trajectory");
    let csv = root.join("orbit.csv");
    let o = regolith(&[
        "trajectory",
        "orbit",
        "--radius-km",
        "3.5",
        "--inclination-deg",
        "40",
        "--phase-deg",
        "25",
        "--frames",
        "3",
        "--out",
        csv.to_str().unwrap(),
    ]);
    ok(&o);
    let out = root.join("out");
    ok(&regolith(&[
        "render",
        "--trajectory",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--width",
        "32",
        "--height",
        "32",
        "--spp",
        "2",
        "--quiet",
    ]));
    let written: Vec<Vec<String>> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    let header = &written[0];
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let frames = std::fs::read_to_string(out.join("frames.csv")).unwrap();
    let rows: Vec<Vec<&str>> = frames.lines().map(|l| l.split(',').collect()).collect();
    let fcol = |name: &str| rows[0].iter().position(|h| *h == name).unwrap();
    assert_eq!(rows.len(), 4);
    for (w, r) in written[1..].iter().zip(&rows[1..]) {
        // W is the body frame here: the camera position comes back bit for bit.
        for axis in ["x", "y", "z"] {
            let a: f64 = w[col(&format!("cam_{axis}"))].parse().unwrap();
            let b: f64 = r[fcol(&format!("cam_body_{axis}"))].parse().unwrap();
            assert_eq!(a.to_bits(), b.to_bits(), "cam_{axis}");
        }
        assert_eq!(w[col("et")], r[fcol("time")]);
    }
    let phase: f64 = rows[1][fcol("phase_deg")].parse().unwrap();
    assert!((phase - 25.0).abs() < 1e-9, "{phase}");
}

/// A bad input: exit status 2, the message names `needles`, and nothing is written.
fn refused(out: &Path, args: &[&str], needles: &[&str]) {
    let mut a =
        vec!["render", "--out", out.to_str().unwrap(), "--width", "16", "--height", "16", "--spp", "1", "--quiet"];
    a.extend_from_slice(args);
    let o = regolith(&a);
    let msg = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {msg}");
    for n in needles {
        assert!(msg.contains(n), "{args:?}: message lacks `{n}`: {msg}");
    }
    assert!(!msg.contains("panicked"), "{msg}");
    assert!(!out.exists(), "{args:?} wrote {}", out.display());
}

#[test]
fn bad_inputs_exit_2_name_the_place_and_write_nothing() {
    let root = scratch("bad");
    let out = root.join("out");
    let good = "cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n";
    let far = "149597870.7,0,0";
    let t = |name: &str, text: &str| write_csv(&root, name, text).display().to_string();

    let malformed = t("malformed.csv", &format!("# a comment\n{good}0,-3,0,{far}\n0,-3,{far}\n"));
    refused(&out, &["--trajectory", &malformed], &["malformed.csv", "line 4"]);
    let missing = t("missing.csv", &format!("cam_x,cam_y,sun_x,sun_y,sun_z\n0,-3,{far}\n"));
    refused(&out, &["--trajectory", &missing], &["missing.csv", "cam_z"]);
    let nan = t("nan.csv", &format!("{good}0,nan,0,{far}\n"));
    refused(&out, &["--trajectory", &nan], &["nan.csv", "line 2", "cam_y"]);
    let quat = t(
        "quat.csv",
        &format!("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z,q_cam_w,q_cam_x,q_cam_y,q_cam_z\n0,-3,0,{far},1,0.1,0,0\n"),
    );
    refused(&out, &["--trajectory", &quat], &["quat.csv", "line 2", "q_cam_w"]);
    let inside = t("inside.csv", &format!("{good}0,-3,0,{far}\n0,0.01,0,{far}\n"));
    refused(&out, &["--trajectory", &inside], &["inside.csv", "line 3", "inside the body"]);
    let sun = t("sun.csv", &format!("{good}0,-3,0,1000,0,0\n"));
    refused(&out, &["--trajectory", &sun], &["sun.csv", "line 2", "Sun"]);
    // The bound itself: twice the solar radius (2 x 695,700 km; 100 body radii is less for this
    // body): just inside is refused, just outside renders.
    let near = t("near.csv", &format!("{good}0,-3,0,1391000,0,0\n"));
    refused(&out, &["--trajectory", &near], &["near.csv", "line 2", "Sun", "1391400"]);
    let grazing = t("grazing.csv", &format!("{good}0,-3,0,1392000,0,0\n"));
    let o = regolith(&[
        "render",
        "--out",
        root.join("grazing").to_str().unwrap(),
        "--width",
        "16",
        "--height",
        "16",
        "--spp",
        "1",
        "--quiet",
        "--trajectory",
        &grazing,
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));

    let nowhere = root.join("nowhere.ply").display().to_string();
    refused(&out, &["--model", &nowhere], &["nowhere.ply", "cannot read"]);
    let bennu = std::fs::read(shipped_model("bennu.ply")).unwrap();
    let truncated = root.join("half.ply");
    std::fs::write(&truncated, &bennu[..bennu.len() / 2]).unwrap();
    refused(&out, &["--model", truncated.to_str().unwrap()], &["half.ply", "truncated"]);

    let toml = root.join("bad.toml");
    std::fs::write(&toml, "[camera]\nwidth = 16\nfov_degrees = 3\n").unwrap();
    refused(&out, &[toml.to_str().unwrap()], &["bad.toml", "line 3", "fov_degrees"]);
    // A removed key (`render.horizon_bands`) is refused as unknown, like any other.
    std::fs::write(&toml, "[render]\nspp = 1\nhorizon_bands = true\n").unwrap();
    refused(&out, &[toml.to_str().unwrap()], &["bad.toml", "line 3", "horizon_bands"]);
    refused(&out, &["--set", "render.spp=-4"], &["--set render.spp=-4"]);
    refused(&out, &["--set", "render.sp=4"], &["render.sp", "unknown field"]);
    refused(&out, &["--frames", "9..2"], &["--frames"]);
    refused(&out, &["--frames", "50..60"], &["--frames", "selects no frame"]);
    refused(&out, &["--shard", "3/2"], &["--shard"]);
    refused(&out, &["--photometry", "phong"], &["phong"]);
}

fn png_values(path: &Path) -> Vec<u16> {
    image::open(path).unwrap().into_luma16().into_raw()
}

#[test]
fn auto_exposure_puts_the_brightest_body_pixel_near_the_top_for_the_whole_sequence() {
    let root = scratch("auto-exposure");
    let out = root.join("out");
    ok(&regolith(&[
        "render",
        "--out",
        out.to_str().unwrap(),
        "--width",
        "96",
        "--height",
        "96",
        "--spp",
        "32",
        "--set",
        "trajectory.frames=6",
        "--set",
        "trajectory.phase_deg=70",
        "--quiet",
    ]));
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    // The built-in default body as the README's first section states it.
    let body = &manifest["body"];
    assert_eq!(
        (body["family"].as_str(), body["craters"].as_u64(), body["boulders"].as_u64()),
        (Some("rocky"), Some(1540), Some(10801))
    );
    assert!((body["bounding_radius_km"].as_f64().unwrap() - 0.68).abs() < 0.005, "{body}");
    assert_eq!(manifest["scenario"]["photometry"]["preset"], "bennu");
    let e = &manifest["exposure"];
    assert_eq!(e["mode"], "auto");
    assert_eq!(e["preview_frames"].as_array().unwrap().len(), 6);
    let full_scale = e["full_scale_radiance_w_m2_sr"].as_f64().unwrap();
    // 8-bit PNGs read as 16-bit are scaled by 257.
    let peaks: Vec<u16> =
        (0..6).map(|f| *png_values(&out.join(format!("images/{f:06}.png"))).iter().max().unwrap() / 257).collect();
    let top = *peaks.iter().max().unwrap();
    assert!((200..255).contains(&top), "brightest DN of the sequence {top} (peaks {peaks:?})");
    // One exposure for all frames: at 70 deg phase and orbiting, frames differ in brightness.
    assert!(peaks.iter().min().unwrap() < &top);
    assert!(full_scale > 0.0);
}

#[test]
fn fixed_exposure_inverts_to_radiance_and_i_over_f() {
    let root = scratch("fixed-exposure");
    let csv = write_csv(&root, "plate.csv", "cam_x,cam_y,cam_z,sun_x,sun_y,sun_z,x_note\n0,0,1,0,0,2.5e8,plate\n");
    let out = root.join("out");
    ok(&regolith(&[
        "render",
        "--out",
        out.to_str().unwrap(),
        "--trajectory",
        csv.to_str().unwrap(),
        "--width",
        "16",
        "--height",
        "16",
        "--spp",
        "8",
        "--set",
        "model.shape=square",
        "--set",
        "model.radius_km=10",
        "--set",
        "photometry.albedo=0.4",
        "--set",
        "exposure.mode=fixed",
        "--set",
        "exposure.full_scale_radiance=100",
        "--set",
        "sensor.bit_depth=16",
        "--quiet",
    ]));
    let frames = std::fs::read_to_string(out.join("frames.csv")).unwrap();
    let rows: Vec<Vec<&str>> = frames.lines().map(|l| l.split(',').collect()).collect();
    let col = |n: &str| rows[0].iter().position(|h| *h == n).unwrap();
    let irradiance: f64 = rows[1][col("solar_irradiance_w_m2")].parse().unwrap();
    let au = regolith::geometry::frames::AU_KM;
    assert!((irradiance / (1361.0 * (au / 2.5e8).powi(2)) - 1.0).abs() < 1e-6, "{irradiance}");
    assert_eq!(rows[1][col("x_note")], "plate");
    // DN -> radiance -> I/F: a Lambert plate facing the Sun has I/F = A.
    for dn in png_values(&out.join("images/000000.png")) {
        let radiance = dn as f64 * 100.0 / 65535.0;
        let i_over_f = std::f64::consts::PI * radiance / irradiance;
        assert!((i_over_f / 0.4 - 1.0).abs() < 0.005, "I/F {i_over_f}");
    }
}

#[test]
fn a_manifest_is_a_scenario_that_renders_the_same_frames_again() {
    let root = scratch("rerender");
    let first = root.join("first");
    ok(&render(&first, &["--set", "photometry.law=mcewen"]));
    let again = root.join("again");
    let o = regolith(&[
        "render",
        first.join("manifest.json").to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
        "--quiet",
    ]);
    ok(&o);
    assert_eq!(frame_files(&first), frame_files(&again));
    assert_eq!(
        std::fs::read(first.join("manifest.json")).unwrap(),
        std::fs::read(again.join("manifest.json")).unwrap()
    );
}
