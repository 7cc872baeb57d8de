//! Comet shine: the coma's scattered light lights the nucleus. A Lambertian sphere in the
//! isotropic 1/r^2 coma, seen from its night side, against the integral over the sky seen
//! from each surface point of the coma's radiance, computed here by quadrature (over the
//! hemisphere, and along each line of sight with the sphere's shadow cylinder cut out
//! exactly and the extinction both ways), a path independent of the renderer's one-sample
//! estimator. A sphere is convex: no bounce ray meets it again, so the night side's light is
//! comet shine alone.
//!
//! Each tolerance fails a wrong implementation: the shine left out is 100 % off, the phase
//! angle taken as the scattering angle (pi - alpha) puts Henyey-Greenstein g = 0.5 at 2.4 to
//! 27 where it should be 1 to 2.4, a missing 1/pi in L = F (I/F) / pi is a factor pi, and the
//! sphere's shadow left out roughly doubles the deep night side's light.

mod common;

use std::f64::consts::PI;
use std::path::Path;

use common::*;
use glam::{DMat3, DVec3};
use regolith::geometry::frames::AU_KM;
use regolith::render::Film;
use regolith::sequence::Prepared;

const R_KM: f64 = 1.0;
const ALBEDO: f64 = 0.3;
/// Afrho 5 m, single-scattering albedo 0.1: optical depth from the surface outwards ~0.01
/// (isotropic) and ~0.04 (Henyey-Greenstein g = 0.5, whose sphere mean is 4.5), included in
/// the reference.
const AFRHO_KM: f64 = 5e-3;
const OMEGA: f64 = 0.1;
/// The camera's phase angle: it sees mostly the night side, the anti-solar point 30 deg from
/// the sub-camera point.
const PHASE_DEG: f64 = 150.0;

/// Unit vector towards the Sun (body frame).
fn sun_dir() -> DVec3 {
    let ph = PHASE_DEG.to_radians();
    DVec3::new(ph.sin(), -ph.cos(), 0.0)
}

/// The 1 km sphere seen from 20 km on -y, with the coma on.
fn sphere(dir: &Path, size: u32, spp: u32, sets: &[&str]) -> Prepared {
    let sun = sun_dir() * AU_KM;
    let csv = write_csv(
        dir,
        "shine.csv",
        &format!("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0,-20,0,{},{},{}\n", sun.x, sun.y, sun.z),
    );
    let mut all = vec![
        "model.shape=\"sphere\"".to_string(),
        format!("model.radius_km={R_KM}"),
        "model.subdivisions=6".into(),
        format!("trajectory.file=\"{}\"", csv.display()),
        format!("camera.width={size}"),
        format!("camera.height={size}"),
        format!("camera.fov_deg={}", 2.0 * (1.15f64 / 20.0).atan().to_degrees()),
        format!("render.spp={spp}"),
        "render.max_bounces=1".into(),
        "photometry.law=\"lambert\"".into(),
        format!("photometry.albedo={ALBEDO}"),
        "coma.enabled=true".into(),
        format!("coma.afrho_m={}", AFRHO_KM * 1e3),
        format!("coma.single_scattering_albedo={OMEGA}"),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    prepared(&all)
}

/// The integral of ds / |c + s d|^2 over [a, b] (unit d; b may be infinite), written out
/// from the closest approach.
fn line_integral(c: DVec3, d: DVec3, a: f64, b: f64) -> f64 {
    let sc = -c.dot(d);
    let rho = (c + d * sc).length().max(1e-12);
    let at = |s: f64| if s.is_infinite() { 0.5 * PI } else { ((s - sc) / rho).atan() };
    (at(b) - at(a)) / rho
}

/// Gauss-Legendre nodes and weights on [-1, 1] (Newton on the Legendre recurrence).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            loop {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                let dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / dp;
                x -= dx;
                if dx.abs() < 1e-15 {
                    return (x, 2.0 / ((1.0 - x * x) * dp * dp));
                }
            }
        })
        .collect()
}

/// The dust's phase function, 1 at phase 0: isotropic (g None) or Henyey-Greenstein.
fn phi(g: Option<f64>, alpha: f64) -> f64 {
    match g {
        None => 1.0,
        Some(g) => (1.0 + g).powi(3) / (1.0 + g * g + 2.0 * g * alpha.cos()).powf(1.5),
    }
}

/// Its mean over the sphere: 1, (1 + g)^2 / (1 - g).
fn phi_mean(g: Option<f64>) -> f64 {
    g.map_or(1.0, |g| (1.0 + g).powi(2) / (1.0 - g))
}

/// The coma's I/F seen from the point `p` (outside the sphere or on it, night side) along
/// unit `w`: Afrho Phi(alpha) / (8 pi) times the integral of T / r^2 over the lit part of the
/// line p + s w, s > 0, the shadow being the cylinder of radius R behind the sphere (a point
/// Sun); T the transmittance from the Sun to the dust and from the dust to p.
fn coma_if_along(p: DVec3, w: DVec3, g: Option<f64>, nodes: &[(f64, f64)]) -> f64 {
    let sun = sun_dir();
    // Where the line leaves the shadow: the cylinder |x_perp| = R or the plane x . sun = 0.
    let perp = |v: DVec3| v - sun * v.dot(sun);
    let (pp, wp) = (perp(p), perp(w));
    let (a, b, c) = (wp.length_squared(), 2.0 * pp.dot(wp), pp.length_squared() - R_KM * R_KM);
    let in_shadow = p.dot(sun) < 0.0 && c <= 1e-12;
    let s_lit = if !in_shadow {
        0.0
    } else {
        let exit = if a > 1e-15 { (-b + (b * b - 4.0 * a * c).max(0.0).sqrt()) / (2.0 * a) } else { f64::INFINITY };
        let plane = if w.dot(sun) > 0.0 { -p.dot(sun) / w.dot(sun) } else { f64::INFINITY };
        exit.min(plane).max(0.0)
    };
    if s_lit.is_infinite() {
        return 0.0;
    }
    // s = s_c + rho tan t, ds / r^2 = dt / rho, t from the lit start to pi/2.
    let sc = -p.dot(w);
    let rho = (p + w * sc).length().max(1e-12);
    let (t0, t1) = (((s_lit - sc) / rho).atan(), 0.5 * PI);
    let k_ext = AFRHO_KM * phi_mean(g) / (2.0 * PI * OMEGA);
    let mut sum = 0.0;
    for &(x, wt) in nodes {
        let t = 0.5 * (t0 + t1) + 0.5 * (t1 - t0) * x;
        let s = sc + rho * t.tan();
        let dust = p + w * s;
        let tau = k_ext * (line_integral(p, w, 0.0, s) + line_integral(dust, sun, 0.0, f64::INFINITY));
        sum += wt * 0.5 * (t1 - t0) / rho * (-tau).exp();
    }
    let alpha = (-sun.dot(w)).clamp(-1.0, 1.0).acos();
    AFRHO_KM * phi(g, alpha) / (8.0 * PI) * sum
}

/// Comet shine's I/F at the night-side point of the sphere whose normal makes `psi` with the
/// anti-solar direction: (a / pi) times the integral over the hemisphere of the coma's I/F
/// times cos(theta), midpoint rule in (theta, phi).
fn shine_if(psi: f64, g: Option<f64>) -> f64 {
    let sun = sun_dir();
    let e2 = DVec3::Z; // the sun lies in the xy plane
    let e1 = sun.cross(e2);
    let n = -sun * psi.cos() + e1 * psi.sin();
    let (t1, t2) = (n.cross(e2).normalize(), e2);
    let p = n * R_KM;
    let nodes = gauss_legendre(24);
    let (nt, np) = (96, 192);
    let (ht, hp) = (0.5 * PI / nt as f64, 2.0 * PI / np as f64);
    let mut sum = 0.0;
    for i in 0..nt {
        let th = (i as f64 + 0.5) * ht;
        for j in 0..np {
            let ph = (j as f64 + 0.5) * hp;
            let w = n * th.cos() + (t1 * ph.cos() + t2 * ph.sin()) * th.sin();
            sum += coma_if_along(p, w, g, &nodes) * th.cos() * th.sin() * ht * hp;
        }
    }
    ALBEDO / PI * sum
}

/// The night side's rendered I/F (the `nucleus` channel) against the reference, in bands of
/// the angle from the anti-solar point: (band, pixels, rendered / reference, standard error).
fn compare(p: &Prepared, f: &Film, g: Option<f64>) -> Vec<(usize, usize, f64, f64)> {
    let coma = f.coma.as_ref().unwrap();
    let pose = p.trajectory.rows[0].pose();
    let (body_from_cam, cam) = (DMat3::from_quat(pose.body_from_cam()), pose.cam_body_km);
    let k = p.intrinsics;
    let sun = sun_dir();
    // The reference on a table of psi (it depends on nothing else: the coma and the shadow
    // are symmetric about the Sun's line), linear between entries.
    let psi_max = (0.25f64).acos(); // n . sun < -0.25
    let steps = 48;
    let table: Vec<f64> = (0..=steps).map(|i| shine_if(psi_max * i as f64 / steps as f64, g)).collect();
    let at = |psi: f64| {
        let x = (psi / psi_max * steps as f64).clamp(0.0, steps as f64 - 1e-9);
        let j = x as usize;
        table[j] + (x - j as f64) * (table[j + 1] - table[j])
    };
    let k_ext = AFRHO_KM * phi_mean(g) / (2.0 * PI * OMEGA);
    let bands = [0.0, 25f64.to_radians(), 50f64.to_radians(), psi_max];
    let mut ratios: Vec<Vec<(f64, f64)>> = vec![Vec::new(); bands.len() - 1];
    for v in 0..k.height {
        for u in 0..k.width {
            let d = (body_from_cam * k.ray_cam(u as f64, v as f64)).normalize();
            let Some(t) = ray_sphere(cam, d, R_KM) else { continue };
            let n = (cam + d * t).normalize();
            // Away from the limb (a pixel's samples there mix sky and surface) and the terminator
            // (a pixel near the limb spans 1 / mu times its width along the surface).
            if n.dot(sun) > -0.25 || -n.dot(d) < 0.3 {
                continue;
            }
            let psi = (-n.dot(sun)).clamp(-1.0, 1.0).acos();
            let Some(band) = (0..bands.len() - 1).find(|&b| psi >= bands[b] && psi < bands[b + 1]) else { continue };
            let want = at(psi) * (-k_ext * line_integral(cam, d, 0.0, t)).exp();
            ratios[band].push((coma.nucleus_if[(v * k.width + u) as usize] as f64, want));
        }
    }
    ratios
        .iter()
        .enumerate()
        .map(|(b, r)| {
            let (got, want): (f64, f64) = r.iter().fold((0.0, 0.0), |s, x| (s.0 + x.0, s.1 + x.1));
            // Standard error of the band's ratio from the pixels' own scatter.
            let mean = got / want;
            let var = r.iter().map(|x| (x.0 / x.1 - mean).powi(2)).sum::<f64>() / (r.len() as f64 - 1.0);
            (b, r.len(), mean, (var / r.len() as f64).sqrt())
        })
        .collect()
}

#[test]
fn the_reference_quadrature_is_converged_and_the_shadow_matters() {
    // The reference itself, against a closed form: without the shadow and the extinction the
    // isotropic coma's I/F along w from a surface point is Afrho / (8 pi) theta / (R sin theta),
    // so the shine is (a / pi) Afrho / (8 pi R) 2 pi (pi/2 - 1). The deep night side gets
    // less than half of it.
    let nodes = gauss_legendre(24);
    let p = DVec3::new(0.0, 0.0, R_KM); // the terminator's pole, lit half-space above
    let th: f64 = 0.7;
    let w = DVec3::new(th.sin(), 0.0, th.cos());
    // Far from the sphere along +z the point is out of the shadow: only the extinction differs.
    let open = AFRHO_KM / (8.0 * PI) * th / (R_KM * th.sin());
    let got = coma_if_along(p, w, None, &nodes);
    assert!(got < open && got > 0.95 * open, "{got} vs {open}");
    let unshadowed = ALBEDO / PI * AFRHO_KM / (8.0 * PI * R_KM) * 2.0 * PI * (0.5 * PI - 1.0);
    let deep = shine_if(0.0, None);
    eprintln!("shine at the anti-solar point: {deep:.4e}; unshadowed and unextinguished: {unshadowed:.4e}");
    assert!(deep > 0.1 * unshadowed && deep < 0.6 * unshadowed, "{deep} vs {unshadowed}");
}

#[test]
fn comet_shine_on_the_night_side_matches_the_sky_integral() {
    // Isotropic with the traced path (horizons off: every bounce ray is traced to its miss),
    // Henyey-Greenstein g = 0.5 with the horizons' shortcut (an escaping ray is known so
    // without a traversal): both of the integrator's escapes.
    let dir = scratch("coma-shine");
    for (g, sets) in [
        (None, vec!["coma.phase_function=\"isotropic\"", "render.horizons=\"off\""]),
        (Some(0.5), vec!["coma.phase_function=\"hg\"", "coma.g=0.5", "render.horizons=\"on\""]),
    ] {
        let mut sets = sets.clone();
        sets.push("render.first_bounce_rays=4");
        let p = sphere(&dir, 48, 64, &sets);
        let f = film(&p, 0);
        for (band, n, ratio, err) in compare(&p, &f, g) {
            eprintln!(
                "comet shine, g = {g:?}: band {band} ({n} pixels) rendered / reference = {ratio:.4} \
                 (Monte Carlo standard error {err:.4})"
            );
            assert!(n >= 30, "{n}");
            assert!((ratio - 1.0).abs() < 0.02, "g = {g:?}, band {band}: {ratio}");
        }
    }
}

#[test]
fn without_comet_shine_the_night_side_is_black_and_the_rest_unchanged() {
    // Regression test: `coma.comet_shine = false` leaves out only the shine. The night side's
    // nucleus light is exactly zero without it and positive with it; the coma's own light
    // (its sampler pairs untouched by the shine's) is the same bytes; every pixel of the
    // nucleus is at least as bright with the shine (the direct light is the same numbers).
    let dir = scratch("coma-shine-off");
    let sets = ["coma.phase_function=\"isotropic\""];
    let on = film(&sphere(&dir, 32, 8, &sets), 0);
    let off_p = sphere(&dir, 32, 8, &[sets[0], "coma.comet_shine=false"]);
    let off = film(&off_p, 0);
    let (con, coff) = (on.coma.as_ref().unwrap(), off.coma.as_ref().unwrap());
    assert_eq!(con.if_y, coff.if_y, "the coma's own light does not change");
    assert_eq!(con.tau, coff.tau);
    let pose = off_p.trajectory.rows[0].pose();
    let (body_from_cam, cam) = (DMat3::from_quat(pose.body_from_cam()), pose.cam_body_km);
    let k = off_p.intrinsics;
    let (mut night, mut lit_brighter) = (0, 0);
    for v in 0..k.height {
        for u in 0..k.width {
            let i = (v * k.width + u) as usize;
            assert!(con.nucleus_if[i] >= coff.nucleus_if[i], "pixel ({u}, {v})");
            let d = (body_from_cam * k.ray_cam(u as f64, v as f64)).normalize();
            let Some(t) = ray_sphere(cam, d, R_KM) else { continue };
            let n = (cam + d * t).normalize();
            if n.dot(sun_dir()) < -0.3 && -n.dot(d) > 0.3 {
                night += 1;
                assert_eq!(coff.nucleus_if[i], 0.0, "night pixel ({u}, {v}) without shine");
                assert!(con.nucleus_if[i] > 0.0, "night pixel ({u}, {v}) with shine");
            } else if n.dot(sun_dir()) > 0.2 {
                lit_brighter += (con.nucleus_if[i] > coff.nucleus_if[i]) as u32;
            }
        }
    }
    assert!(night > 100 && lit_brighter > 0, "{night} {lit_brighter}");
}

#[test]
fn the_light_the_coma_scatters_into_all_directions_is_omega_times_what_it_removes() {
    // Energy, rendered: a 10 m nucleus 10^4 km away in a thin coma (Afrho 1 cm), seen from
    // every phase angle. Over an annulus of the image (2 to 20 km from the nucleus, away from
    // its shadow and the singular centre) the dust seen is a cylinder about the line of sight
    // whose integral of 1 / r^2 is the same from any direction, so the power the annulus's
    // dust scatters into all directions, 2 pi F / pi times the integral over cos(alpha) of the
    // summed `Y` (the coma's I/F, the renderer's estimator), must be omega times the power it
    // removes from the sunlight, F times the summed `tau` (the optical depth the renderer
    // dims with; optically thin). Omega 0.5; Henyey-Greenstein g = 0.5 on 16 Gauss-Legendre
    // nodes in cos(alpha), and the Schleicher-Marcus table (linear between degrees) by the
    // midpoint rule at every half degree.
    let dir = scratch("coma-energy");
    let (d_km, half, size) = (1e4, 22.0, 96);
    for (law, nodes) in [
        ("hg", gauss_legendre(16).into_iter().map(|(mu, w)| (mu.acos(), w)).collect::<Vec<_>>()),
        (
            "schleicher-marcus",
            (0..180)
                .map(|i| {
                    let a = ((i as f64) + 0.5).to_radians();
                    (a, a.sin() * 1f64.to_radians())
                })
                .collect(),
        ),
    ] {
        let mut csv = String::from("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n");
        for (alpha, _) in &nodes {
            csv += &format!("{},{},0,0,{AU_KM},0\n", d_km * alpha.sin(), d_km * alpha.cos());
        }
        let csv = write_csv(&dir, "energy.csv", &csv);
        let p = prepared(&[
            "model.shape=\"sphere\"".to_string(),
            "model.radius_km=0.01".into(),
            "model.subdivisions=3".into(),
            format!("trajectory.file=\"{}\"", csv.display()),
            format!("camera.width={size}"),
            format!("camera.height={size}"),
            format!("camera.fov_deg={}", 2.0 * (half / d_km).atan().to_degrees()),
            "render.spp=4".into(),
            "render.max_bounces=0".into(),
            "photometry.law=\"lambert\"".into(),
            "coma.enabled=true".into(),
            "coma.afrho_m=0.01".into(),
            "coma.single_scattering_albedo=0.5".into(),
            format!("coma.phase_function=\"{law}\""),
            "coma.g=0.5".into(),
        ]);
        let k = p.intrinsics;
        let km_per_px = d_km / k.fx;
        // Each pixel's share of the annulus (16 x 16 points), the same for every frame.
        let weight: Vec<f64> = (0..k.height * k.width)
            .map(|i| {
                let (u, v) = ((i % k.width) as f64, (i / k.width) as f64);
                let mut inside = 0;
                for a in 0..16 {
                    for b in 0..16 {
                        let x = u - k.cx - 0.5 + (a as f64 + 0.5) / 16.0;
                        let y = v - k.cy - 0.5 + (b as f64 + 0.5) / 16.0;
                        inside += (2.0..=20.0).contains(&(x.hypot(y) * km_per_px)) as u32;
                    }
                }
                inside as f64 / 256.0
            })
            .collect();
        let (mut scattered, mut removed) = (0.0, 0.0);
        for (i, (_, w)) in nodes.iter().enumerate() {
            let f = film(&p, i);
            let coma = f.coma.as_ref().unwrap();
            let sum = |x: &[f32]| x.iter().zip(&weight).map(|(a, b)| *a as f64 * b).sum::<f64>();
            scattered += 2.0 * w * sum(&coma.if_y);
            removed += sum(&coma.tau) / nodes.len() as f64;
        }
        let ratio = scattered / removed;
        eprintln!("energy, {law}: scattered / removed = {ratio:.5} (omega 0.5)");
        assert!((ratio / 0.5 - 1.0).abs() < 0.01, "{law}: {ratio}");
    }
}

#[test]
fn comet_shine_set_without_a_coma_is_refused() {
    // Like every coma key, `coma.comet_shine` does nothing while `coma.enabled` is off.
    let dir = scratch("coma-shine-inert");
    let out = dir.join("out");
    let o = regolith(&[
        "render",
        "--out",
        out.to_str().unwrap(),
        "--width",
        "16",
        "--height",
        "16",
        "--spp",
        "1",
        "--quiet",
        "--set",
        "coma.comet_shine=false",
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("coma.comet_shine") && err.contains("coma.enabled"), "{err}");
}
