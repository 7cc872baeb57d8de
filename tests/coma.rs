//! The dust coma against closed forms: Afrho recovered by aperture photometry as observers
//! measure it, the 1/rho fall of surface brightness, the nucleus's shadow cast on the dust,
//! the coma's extinction of the nucleus's light, and a run without a coma unchanged.
//!
//! Each tolerance fails a wrong implementation: a factor 2 in the Afrho relation is 100 %
//! off, a phase function normalised over the sphere instead of at phase 0 is off by its mean
//! over the sphere (Schleicher-Marcus at 40 deg: a factor of several), a shadow of the wrong
//! width moves its edges by many pixels.

mod common;

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::Path;

use common::*;
use glam::{DMat3, DVec3};
use regolith::coma::phase::DustPhase;
use regolith::geometry::frames::AU_KM;
use regolith::sequence::Prepared;

/// A sphere nucleus of `radius_km` seen from `dist_km` on -y, the image `half_width_km` across
/// at the nucleus, the Sun at 1 au at `phase_deg` from the camera direction (about +z).
#[allow(clippy::too_many_arguments)]
fn comet(
    dir: &Path,
    radius_km: f64,
    dist_km: f64,
    half_width_km: f64,
    size: u32,
    spp: u32,
    phase_deg: f64,
    sets: &[&str],
) -> Prepared {
    let ph = phase_deg.to_radians();
    let sun = DVec3::new(ph.sin(), -ph.cos(), 0.0) * AU_KM;
    let csv = write_csv(
        dir,
        "comet.csv",
        &format!("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0,{},0,{},{},{}\n", -dist_km, sun.x, sun.y, sun.z),
    );
    let mut all = vec![
        "model.shape=\"sphere\"".to_string(),
        format!("model.radius_km={radius_km}"),
        "model.subdivisions=6".into(),
        format!("trajectory.file=\"{}\"", csv.display()),
        format!("camera.width={size}"),
        format!("camera.height={size}"),
        format!("camera.fov_deg={}", 2.0 * (half_width_km / dist_km).atan().to_degrees()),
        format!("render.spp={spp}"),
        "render.max_bounces=0".into(),
        "photometry.law=\"lambert\"".into(),
        "photometry.albedo=0.3".into(),
        "coma.enabled=true".into(),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    prepared(&all)
}

/// Camera-to-body rotation and camera centre of row 0.
fn frame_of(p: &Prepared) -> (DMat3, DVec3) {
    let pose = p.trajectory.rows[0].pose();
    (DMat3::from_quat(pose.body_from_cam()), pose.cam_body_km)
}

/// The integral of ds / |c + s d|^2 over [a, b] (unit d; b may be infinite), written out
/// here from the closest approach: [atan((s - s_c) / rho)] / rho.
fn line_integral(c: DVec3, d: DVec3, a: f64, b: f64) -> f64 {
    let sc = -c.dot(d);
    let rho = (c + d * sc).length();
    let at = |s: f64| if s.is_infinite() { 0.5 * PI } else { ((s - sc) / rho).atan() };
    (at(b) - at(a)) / rho
}

/// The share of pixel (u, v)'s area within `r` px of (cx, cy), on a 16 x 16 grid of points.
fn coverage(u: u32, v: u32, cx: f64, cy: f64, r: f64) -> f64 {
    let (du, dv) = (u as f64 - cx, v as f64 - cy);
    let near = (du.abs() - 0.71).max(0.0).hypot((dv.abs() - 0.71).max(0.0));
    let far = (du.abs() + 0.71).hypot(dv.abs() + 0.71);
    if far <= r {
        return 1.0;
    }
    if near >= r {
        return 0.0;
    }
    let n = 16;
    let mut inside = 0;
    for i in 0..n {
        for j in 0..n {
            let x = du - 0.5 + (i as f64 + 0.5) / n as f64;
            let y = dv - 0.5 + (j as f64 + 0.5) / n as f64;
            inside += (x.hypot(y) <= r) as u32;
        }
    }
    inside as f64 / (n * n) as f64
}

#[test]
fn aperture_photometry_recovers_afrho_from_1_to_20_km() {
    // A 10 m nucleus 10^4 km away in a 44 km field (0.086 km/px): what the aperture holds
    // is coma (the nucleus hides the dust behind it over 0.04 px^2). Afrho 1 cm, omega 1:
    // optical depth below 1e-4 at 1 km (at Afrho 1 m and the Schleicher-Marcus law, whose
    // mean over the sphere is 6.56, extinction alone would take 0.7 % at 1 km). Phase 0
    // (isotropic) and 40 deg (Schleicher-Marcus, where observers divide A(theta) f rho by
    // Phi(40 deg) = 0.3634).
    let dir = scratch("coma-afrho");
    let (d, half, size) = (1e4, 22.0, 512);
    for (phase_deg, law, phi) in [(0.0, "isotropic", 1.0), (40.0, "schleicher-marcus", 0.3634)] {
        let p = comet(
            &dir,
            0.01,
            d,
            half,
            size,
            64,
            phase_deg,
            &["coma.afrho_m=0.01", "coma.single_scattering_albedo=1.0", &format!("coma.phase_function=\"{law}\"")],
        );
        let f = film(&p, 0);
        let coma = f.coma.as_ref().expect("the coma's truth");
        let k = p.intrinsics;
        let km_per_px = d / k.fx;
        for rho_km in [1.0, 2.0, 5.0, 10.0, 20.0] {
            let r = rho_km / km_per_px;
            let (mut sum, mut area) = (0.0f64, 0.0f64);
            for v in 0..k.height {
                for u in 0..k.width {
                    let w = coverage(u, v, k.cx, k.cy, r);
                    if w > 0.0 {
                        sum += w * coma.if_y[(v * k.width + u) as usize] as f64;
                        area += w;
                    }
                }
            }
            let afrho_m = 4.0 * rho_km * (sum / area) * 1e3 / phi;
            eprintln!("phase {phase_deg} deg ({law}): Afrho in {rho_km} km = {afrho_m:.6} m (set 0.01 m)");
            assert!((afrho_m / 0.01 - 1.0).abs() < 0.02, "{rho_km} km: {afrho_m} m");
        }
    }
}

#[test]
fn surface_brightness_falls_as_one_over_rho() {
    // I/F(rho) = Afrho / (8 rho) at every pixel from 0.5 to 20 km off the nucleus. Isotropic:
    // from 10^4 km the lines of sight 20 km out are 0.11 deg off phase 0, where the
    // Schleicher-Marcus law has already fallen by 0.46 % (measured so, before this was set).
    let dir = scratch("coma-profile");
    let d = 1e4;
    let p = comet(
        &dir,
        0.01,
        d,
        22.0,
        256,
        16,
        0.0,
        &["coma.afrho_m=0.01", "coma.single_scattering_albedo=1.0", "coma.phase_function=\"isotropic\""],
    );
    let f = film(&p, 0);
    let coma = f.coma.as_ref().unwrap();
    let k = p.intrinsics;
    let km_per_px = d / k.fx;
    let (mut worst, mut n) = (0.0f64, 0);
    for v in 0..k.height {
        for u in 0..k.width {
            let rho = (u as f64 - k.cx).hypot(v as f64 - k.cy) * km_per_px;
            if !(0.5..=20.0).contains(&rho) {
                continue;
            }
            // The pixel's mean of Afrho / (8 rho) (its box filter), on 16 x 16 points.
            let mut want = 0.0;
            for i in 0..16 {
                for j in 0..16 {
                    let du = u as f64 - k.cx - 0.5 + (i as f64 + 0.5) / 16.0;
                    let dv = v as f64 - k.cy - 0.5 + (j as f64 + 0.5) / 16.0;
                    want += 1e-5 / (8.0 * du.hypot(dv) * km_per_px) / 256.0;
                }
            }
            let got = coma.if_y[(v * k.width + u) as usize] as f64;
            worst = worst.max((got / want - 1.0).abs());
            n += 1;
        }
    }
    eprintln!("1/rho profile: {n} pixels from 0.5 to 20 km, worst relative error {worst:.2e}");
    assert!(worst < 0.01, "{worst}");
}

#[test]
fn the_nucleus_shadow_on_the_dust_is_as_wide_as_the_nucleus() {
    // A 1 km sphere at 90 deg phase from 500 km: behind it (away from the Sun, +x) the dust
    // in the cylinder y^2 + z^2 < R^2 is dark. Seen across the cylinder, the band's edges
    // are the sphere's outline: pixels whose line of sight passes more than a pixel outside
    // R are untouched (no shadow ray can reach the body from there: exactly the closed form),
    // those passing more than a pixel inside are darker, and the dark band is 2R wide.
    let dir = scratch("coma-shadow");
    let (r_km, d, half, size) = (1.0, 500.0, 4.0, 128);
    let sets = ["coma.afrho_m=0.01", "coma.single_scattering_albedo=1.0", "coma.phase_function=\"isotropic\""];
    let p = comet(&dir, r_km, d, half, size, 256, 90.0, &sets);
    let f = film(&p, 0);
    let coma = f.coma.as_ref().unwrap();
    let (body_from_cam, cam) = frame_of(&p);
    let k = p.intrinsics;
    let px_km = d / k.fx;
    let beta = 1e-5 / (8.0 * PI);
    let (mut dark_half_width, mut inside_checked, mut outside_checked) = (0.0f64, 0, 0);
    let (mut shadowed_sum, mut closed_sum) = (0.0, 0.0);
    for v in 0..k.height {
        for u in 0..k.width {
            let dvec = (body_from_cam * k.ray_cam(u as f64, v as f64)).normalize();
            // Where the centre ray crosses the plane y = 0 behind the nucleus.
            let at = cam + dvec * (-cam.y / dvec.y);
            if !(-3.5..=-1.5).contains(&at.x) {
                continue;
            }
            let got = coma.if_y[(v * k.width + u) as usize] as f64;
            let open = beta * line_integral(cam, dvec, 0.0, f64::INFINITY);
            // The chord inside the cylinder (the line is nearly along y: z changes little).
            let (a, b, c) = (
                dvec.z * dvec.z + dvec.x * 0.0 + dvec.y * dvec.y,
                2.0 * (cam.y * dvec.y + cam.z * dvec.z),
                cam.y * cam.y + cam.z * cam.z - r_km * r_km,
            );
            let disc = b * b - 4.0 * a * c;
            let shadowed = if disc > 0.0 {
                let (s1, s2) = ((-b - disc.sqrt()) / (2.0 * a), (-b + disc.sqrt()) / (2.0 * a));
                beta * (line_integral(cam, dvec, 0.0, f64::INFINITY) - line_integral(cam, dvec, s1, s2))
            } else {
                open
            };
            let lateral = at.z.abs();
            if lateral > r_km + px_km {
                outside_checked += 1;
                assert!((got / open - 1.0).abs() < 1e-3, "outside the band at z = {}: {got} vs {open}", at.z);
            } else if lateral < r_km - px_km {
                inside_checked += 1;
                assert!(got < 0.99 * open, "inside the band at z = {}: {got} vs {open}", at.z);
                shadowed_sum += got;
                closed_sum += shadowed;
            }
            if got < 0.99 * open {
                dark_half_width = dark_half_width.max(lateral);
            }
        }
    }
    let width_px = 2.0 * dark_half_width / px_km;
    let depth = shadowed_sum / closed_sum;
    eprintln!(
        "shadow band: {inside_checked} pixels inside, {outside_checked} outside; dark band {width_px:.2} px wide \
         (the diameter: {:.2} px); inside, rendered / closed form = {depth:.4}",
        2.0 * r_km / px_km
    );
    assert!(inside_checked > 100 && outside_checked > 100);
    assert!((width_px - 2.0 * r_km / px_km).abs() <= 1.0, "{width_px} px");
    assert!((depth - 1.0).abs() < 0.01, "{depth}");
}

#[test]
fn the_coma_dims_the_nucleus_by_its_optical_depth_both_ways() {
    // Afrho 2 km, omega 0.5, isotropic: extinction coefficient Afrho / (2 pi omega r^2), so
    // the optical depth from the surface outwards is ~0.64 per way. The nucleus's own I/F
    // with the coma is the one without it times exp(-tau_sun - tau_camera), both taken in
    // closed form at the pixel-centre hit.
    let dir = scratch("coma-extinction");
    let (r_km, d) = (1.0, 20.0);
    let sets = ["coma.afrho_m=2000.0", "coma.single_scattering_albedo=0.5", "coma.phase_function=\"isotropic\""];
    let with = comet(&dir, r_km, d, 1.5, 64, 16, 60.0, &sets);
    let without = comet(&dir, r_km, d, 1.5, 64, 16, 60.0, &["coma.enabled=false"]);
    let (fw, fo) = (film(&with, 0), film(&without, 0));
    let coma = fw.coma.as_ref().unwrap();
    assert!(fo.coma.is_none());
    let (body_from_cam, cam) = frame_of(&with);
    let k = with.intrinsics;
    let sun = DVec3::new(60f64.to_radians().sin(), -60f64.to_radians().cos(), 0.0);
    let k_ext = 2.0 / (2.0 * PI * 0.5);
    let f_over_pi = with.scenario.sun.disk(sun * AU_KM).irradiance_w_m2() / PI;
    let (mut worst, mut n, mut worst_tau) = (0.0f64, 0, 0.0f64);
    for v in 0..k.height {
        for u in 0..k.width {
            let i = (v * k.width + u) as usize;
            let dvec = (body_from_cam * k.ray_cam(u as f64, v as f64)).normalize();
            let Some(t) = ray_sphere(cam, dvec, r_km) else { continue };
            let hit = cam + dvec * t;
            let tau_cam = k_ext * line_integral(cam, dvec, 0.0, t);
            worst_tau = worst_tau.max((coma.tau[i] as f64 / tau_cam - 1.0).abs());
            // Lit, away from the limb and the terminator (where a pixel's samples mix).
            if hit.normalize().dot(sun) < 0.2 || -hit.normalize().dot(dvec) < 0.3 {
                continue;
            }
            let tau_sun = k_ext * line_integral(hit, sun, 0.0, f64::INFINITY);
            let want = fo.radiance[i] as f64 / f_over_pi * (-tau_sun - tau_cam).exp();
            let got = coma.nucleus_if[i] as f64;
            worst = worst.max((got / want - 1.0).abs());
            n += 1;
        }
    }
    eprintln!("extinction: {n} lit pixels, worst relative error {worst:.2e}; centre-ray tau worst {worst_tau:.2e}");
    assert!(n > 500);
    assert!(worst < 0.01, "{worst}");
    assert!(worst_tau < 1e-3, "{worst_tau}");
    // The image holds both: nucleus plus coma.
    let i = (k.height / 2 * k.width + k.width / 2) as usize;
    let sum = (coma.nucleus_if[i] + coma.if_y[i]) as f64 * f_over_pi;
    assert!((fw.radiance[i] as f64 / sum - 1.0).abs() < 1e-4);
    // The phase function's mean over the sphere is what sets the extinction.
    assert_eq!(DustPhase::Isotropic.sphere_mean(), 1.0);
}

/// Every file under `dir` by relative path, with its bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let path = e.path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                if !rel.starts_with(".regolith") {
                    out.insert(rel, std::fs::read(&path).unwrap());
                }
            }
        }
    }
    out
}

fn run(out: &Path, sets: &[&str]) -> std::process::Output {
    let out_s = out.to_str().unwrap();
    let mut args = vec!["render", "--out", out_s, "--width", "48", "--height", "48", "--spp", "4", "--quiet"];
    args.extend(["--set", "trajectory.frames=2"]);
    for s in sets {
        args.extend(["--set", s]);
    }
    regolith(&args)
}

#[test]
fn a_run_without_a_coma_is_unchanged_and_one_with_it_writes_its_truth() {
    let dir = scratch("coma-off");
    let (a, b, c, on) = (dir.join("absent"), dir.join("off"), dir.join("off-set"), dir.join("on"));
    for (out, sets) in [
        (&a, vec![]),
        (&b, vec!["coma.enabled=false"]),
        (&c, vec!["coma.enabled=false", "coma.afrho_m=50.0", "coma.phase_function=\"hg\""]),
        (&on, vec!["coma.enabled=true", "coma.afrho_m=500.0", "truth.nucleus_only=true"]),
    ] {
        let o = run(out, &sets);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let (fa, fb, mut fc) = (files(&a), files(&b), files(&c));
    assert_eq!(fa, fb, "coma absent and coma.enabled = false give the same bytes");
    let mut fa_no_manifest = fa.clone();
    fa_no_manifest.remove("manifest.json");
    fc.remove("manifest.json");
    assert_eq!(fa_no_manifest, fc, "a coma switched off changes no output");
    assert!(!fa.keys().any(|k| k.starts_with("coma/") || k.starts_with("nucleus/")));
    let csv = String::from_utf8(fa["frames.csv"].clone()).unwrap();
    assert!(!csv.contains("coma"), "no coma columns without a coma");
    // With the coma: its files, its columns, a brighter sky.
    let fon = files(&on);
    assert!(fon.contains_key("coma/000000.exr") && fon.contains_key("nucleus/000000.exr"), "{:?}", fon.keys());
    let csv = String::from_utf8(fon["frames.csv"].clone()).unwrap();
    let head: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    let col = |name: &str| row[head.iter().position(|h| *h == name).unwrap()].parse::<f64>().unwrap();
    assert_eq!(col("coma_afrho_m"), 500.0);
    let share = col("coma_share_body");
    assert!(share > 0.0 && share < 1.0, "{share}");
    let manifest = String::from_utf8(fon["manifest.json"].clone()).unwrap();
    assert!(manifest.contains("coma/NNNNNN.exr") && manifest.contains("nucleus/NNNNNN.exr"));
    assert!(!String::from_utf8(fa["manifest.json"].clone()).unwrap().contains("coma/NNNNNN.exr"));
}

#[test]
fn bad_coma_values_exit_2_naming_the_key() {
    let dir = scratch("coma-bad");
    for (set, key, expected) in [
        ("coma.afrho_m=-1.0", "coma.afrho_m", "Afrho >= 0"),
        ("coma.g=1.0", "coma.g", "(-1, 1)"),
        ("coma.g=0.3", "coma.g", "has no effect with coma.phase_function = \"schleicher-marcus\""),
        ("coma.phase_function=\"mie\"", "coma.phase_function", "isotropic, hg or schleicher-marcus"),
        ("coma.single_scattering_albedo=1.5", "coma.single_scattering_albedo", "(0, 1]"),
    ] {
        let hg = if set == "coma.g=1.0" { "coma.phase_function=\"hg\"" } else { "coma.enabled=true" };
        let o = run(&dir.join("out"), &["coma.enabled=true", hg, set]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{set}: {err}");
        assert!(err.contains(key) && err.contains(expected), "{set}: {err}");
    }
}
