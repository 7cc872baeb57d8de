//! Dust jets against closed forms: a straight jet's column across its cone and its outline
//! (the 1/|x - p|^2 integral over the ray's chord of the cone, the chord from the ray-cone
//! quadratic), the spiral a spinning nucleus winds it into, the night switch, the jet mask,
//! and bad jet keys.
//!
//! Every jet here takes the whole production (share 1), so the coma's light is the jet's
//! alone: its angular density is K = 4 pi / (2 pi (1 - cos h)) in units of the jet-free coma,
//! whose I/F per km is Afrho Phi / (8 pi r^2). A factor wrong in the normalisation is off by
//! K (15: 30), a wrong-way spiral by twice its twist, an edge of the wrong cone by pixels.

mod common;

use std::f64::consts::PI;
use std::path::Path;

use common::*;
use glam::{DMat3, DVec3};
use regolith::geometry::frames::AU_KM;
use regolith::sequence::Prepared;

/// A 1 km sphere seen from `cam` (body frame, km), the image `half_width_km` across at the
/// distance of the centre, `size` px, the Sun at 1 au along `sun`, Afrho 1 mm (optical depth
/// ~1e-6), isotropic phase, one jet from latitude 0, longitude 0 (the source (1, 0, 0), axis
/// +x) of `half_deg` and `speed_m_s`, with `sets` after.
fn jetted(dir: &Path, cam: DVec3, sun: DVec3, half_width_km: f64, size: u32, jet: &str, sets: &[&str]) -> Prepared {
    let s = sun.normalize() * AU_KM;
    let csv = write_csv(
        dir,
        "jet.csv",
        &format!("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n{},{},{},{},{},{}\n", cam.x, cam.y, cam.z, s.x, s.y, s.z),
    );
    let mut all = vec![
        "model.shape=\"sphere\"".to_string(),
        "model.radius_km=1.0".into(),
        "model.subdivisions=6".into(),
        format!("trajectory.file=\"{}\"", csv.display()),
        format!("camera.width={size}"),
        format!("camera.height={size}"),
        format!("camera.fov_deg={}", 2.0 * (half_width_km / cam.length()).atan().to_degrees()),
        "render.spp=16".into(),
        "render.max_bounces=0".into(),
        "photometry.law=\"lambert\"".into(),
        "photometry.albedo=0.3".into(),
        "coma.enabled=true".into(),
        "coma.afrho_m=0.001".into(),
        "coma.single_scattering_albedo=1.0".into(),
        "coma.phase_function=\"isotropic\"".into(),
        format!("coma.jets=[{{ {jet} }}]"),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    prepared(&all)
}

/// Camera-to-body rotation and camera centre of row 0.
fn frame_of(p: &Prepared) -> (DMat3, DVec3) {
    let pose = p.trajectory.rows[0].pose();
    (DMat3::from_quat(pose.body_from_cam()), pose.cam_body_km)
}

/// The integral of ds / |c + s d - p|^2 over [a, b] (unit d), written out from the closest
/// approach to p.
fn line_integral(c: DVec3, d: DVec3, p: DVec3, a: f64, b: f64) -> f64 {
    let w = c - p;
    let sc = -w.dot(d);
    let rho = (w + d * sc).length();
    ((b - sc) / rho).atan() / rho - ((a - sc) / rho).atan() / rho
}

/// The chord of `c + s d` (unit d), s in [0, t_end], inside the straight cone of apex p, unit
/// axis a and half-angle h (the nappe along +a): the roots of ((x - p).a)^2 = cos^2 h |x - p|^2.
fn chord(c: DVec3, d: DVec3, p: DVec3, a: DVec3, h: f64, t_end: f64) -> Option<(f64, f64)> {
    let w = c - p;
    let k = h.cos().powi(2);
    let (da, wa) = (d.dot(a), w.dot(a));
    let (qa, qb, qc) = (da * da - k, 2.0 * (da * wa - k * d.dot(w)), wa * wa - k * w.length_squared());
    let disc = qb * qb - 4.0 * qa * qc;
    if disc <= 0.0 {
        return None;
    }
    let (r1, r2) = ((-qb - disc.sqrt()) / (2.0 * qa), (-qb + disc.sqrt()) / (2.0 * qa));
    let (s0, s1) = (r1.min(r2), r1.max(r2));
    // Seen across the axis (|d.a| < cos h) the quadratic is >= 0 between its roots; keep the
    // stretch on the +a nappe.
    let mid = c + d * (0.5 * (s0 + s1));
    if qa >= 0.0 || (mid - p).dot(a) <= 0.0 {
        return None;
    }
    let (a0, b0) = (s0.max(0.0), s1.min(t_end));
    (b0 > a0).then_some((a0, b0))
}

/// The ray through pixel (u, v)'s point (x, y) (px), body frame.
fn ray(p: &Prepared, body_from_cam: DMat3, x: f64, y: f64) -> DVec3 {
    (body_from_cam * p.intrinsics.ray_cam(x, y)).normalize()
}

#[test]
fn a_straight_jet_seen_side_on_has_the_closed_form_column_and_outline() {
    // Camera 200 km out on -y, a 24 km field (0.094 km/px), the Sun on +x (phase 90 deg; the
    // jet is sunward, so nothing shadows it). Half-angle 15 deg.
    let dir = scratch("jets-straight");
    let h = 15f64.to_radians();
    let p = jetted(
        &dir,
        DVec3::new(0.0, -200.0, 0.0),
        DVec3::X,
        12.0,
        256,
        "latitude_deg = 0.0, longitude_deg = 0.0, half_angle_deg = 15.0, speed_m_s = 100.0, share = 1.0",
        &[],
    );
    let f = film(&p, 0);
    let coma = f.coma.as_ref().unwrap();
    let mask = coma.jets.as_ref().expect("the jet mask");
    let (body_from_cam, cam) = frame_of(&p);
    let k = p.intrinsics;
    let (src, axis) = (DVec3::X, DVec3::X);
    // K = 4 pi / Omega_jet; the I/F per km Afrho / (8 pi) K / |x - p|^2, Afrho 1e-6 km.
    let kk = 4.0 * PI / (2.0 * PI * (1.0 - h.cos()));
    let beta = 1e-6 / (8.0 * PI) * kk;
    // The closed form at point (x, y) of the image: the chord's integral up to the sphere.
    let closed = |x: f64, y: f64| {
        let d = ray(&p, body_from_cam, x, y);
        let t_end = ray_sphere(cam, d, 1.0).unwrap_or(f64::INFINITY);
        chord(cam, d, src, axis, h, t_end).map_or(0.0, |(a, b)| beta * line_integral(cam, d, src, a, b))
    };
    let (mut inside, mut worst, mut mismatched_y, mut mismatched_mask, mut edge_px) = (0, 0.0f64, 0, 0, 0);
    let (mut got_sum, mut want_sum) = (0.0, 0.0);
    for v in 1..k.height - 1 {
        for u in 1..k.width - 1 {
            let (x, y) = (u as f64, v as f64);
            // Where the centre ray crosses the plane y = 0: past the nucleus, within the field.
            let d = ray(&p, body_from_cam, x, y);
            let at = cam + d * (-cam.y / d.y);
            if at.x < 2.5 || at.x > 11.0 {
                continue;
            }
            let i = (v * k.width + u) as usize;
            let got = coma.if_y[i] as f64;
            let centre_in = closed(x, y) > 0.0;
            // Within a pixel of the outline: a neighbour's centre on the other side.
            let near_edge =
                [(-1.0, 0.0), (1.0, 0.0), (0.0, -1.0), (0.0, 1.0), (-1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (1.0, -1.0)]
                    .iter()
                    .any(|(dx, dy)| (closed(x + dx, y + dy) > 0.0) != centre_in);
            edge_px += near_edge as u32;
            if (got > 0.0) != centre_in && !near_edge {
                mismatched_y += 1;
            }
            if (mask[i] == 1) != centre_in && !near_edge {
                mismatched_mask += 1;
            }
            assert!(mask[i] <= 1);
            if near_edge || !centre_in {
                continue;
            }
            // Inside: the pixel's mean of the closed form on 8 x 8 points (its box filter).
            let mut want = 0.0;
            for a in 0..8 {
                for b in 0..8 {
                    want += closed(x - 0.5 + (a as f64 + 0.5) / 8.0, y - 0.5 + (b as f64 + 0.5) / 8.0) / 64.0;
                }
            }
            worst = worst.max((got / want - 1.0).abs());
            got_sum += got;
            want_sum += want;
            inside += 1;
        }
    }
    eprintln!(
        "straight jet: {inside} pixels inside, worst relative error {worst:.2e}, summed {:.5}; {edge_px} pixels \
         within 1 px of the outline; off the outline {mismatched_y} (Y) and {mismatched_mask} (mask) disagree",
        got_sum / want_sum
    );
    assert!(inside > 1000, "{inside}");
    assert!(worst < 0.01, "{worst}");
    assert_eq!(mismatched_y, 0, "the jet's light ends where the cone's outline projects (1 px)");
    assert_eq!(mismatched_mask, 0, "the mask marks the cone's projected outline (1 px)");
}

#[test]
fn a_spinning_nucleus_winds_its_jet_into_a_spiral() {
    // Pole-on from +z, the jet at the equator (axis +x), 1 m/s and 67P's spin: the twist
    // Omega / v is 0.1407 rad/km, so at 4 and 9 km from the source the axis is turned by
    // -0.563 and -1.266 rad. Measured: the Y-weighted mean azimuth about the source on rings
    // of those radii (in the plane z = 0). Night activity 1: no switch; the Sun overhead.
    let dir = scratch("jets-spiral");
    let spin = 696.5326540f64;
    let twist = spin.to_radians() / 86_400.0 / 1e-3;
    let p = jetted(
        &dir,
        DVec3::new(0.0, 0.0, 300.0),
        DVec3::Z,
        12.0,
        256,
        "latitude_deg = 0.0, longitude_deg = 0.0, half_angle_deg = 10.0, speed_m_s = 1.0, share = 1.0",
        &[&format!("coma.spin_deg_per_day={spin}"), "coma.night_activity=1.0"],
    );
    let f = film(&p, 0);
    let coma = f.coma.as_ref().unwrap();
    let (body_from_cam, cam) = frame_of(&p);
    let k = p.intrinsics;
    let px_km = 300.0 / k.fx;
    for r in [4.0, 9.0] {
        let (mut sw, mut sa) = (0.0, 0.0);
        for v in 0..k.height {
            for u in 0..k.width {
                let d = ray(&p, body_from_cam, u as f64, v as f64);
                let at = cam + d * (-cam.z / d.z) - DVec3::X;
                if (at.truncate().length() - r).abs() > 0.5 * px_km {
                    continue;
                }
                let y = coma.if_y[(v * k.width + u) as usize] as f64;
                // Azimuth about the source, unwrapped about the expected one.
                let want = -twist * r;
                let mut az = at.y.atan2(at.x);
                while az - want > PI {
                    az -= 2.0 * PI;
                }
                while az - want < -PI {
                    az += 2.0 * PI;
                }
                sw += y;
                sa += y * az;
            }
        }
        let az = sa / sw;
        let want = -twist * r;
        eprintln!("spiral: at {r} km the jet's azimuth {az:.4} rad, expected -Omega r / v = {want:.4}");
        assert!(sw > 0.0);
        assert!((az / want - 1.0).abs() < 0.03, "{r} km: {az} vs {want}");
    }
}

#[test]
fn a_jet_from_the_night_side_switches_off_to_its_night_activity() {
    // Seen side-on from -y; the Sun at (+-0.5, 0, 0.866): the source's axis +x sees it in the
    // first and not in the second (phase 90 deg in both, isotropic). Compared beyond 3 km from
    // the centre, where the nucleus's shadow cannot reach the jet in either.
    let dir = scratch("jets-night");
    let jet = "latitude_deg = 0.0, longitude_deg = 0.0, half_angle_deg = 15.0, speed_m_s = 100.0, share = 1.0";
    let cam = DVec3::new(0.0, -200.0, 0.0);
    let sum = |sun: DVec3, night: f64| {
        let p = jetted(&dir, cam, sun, 12.0, 128, jet, &[&format!("coma.night_activity={night}")]);
        let f = film(&p, 0);
        let coma = f.coma.as_ref().unwrap();
        let (body_from_cam, cam) = frame_of(&p);
        let k = p.intrinsics;
        let (mut s, mut n) = (0.0, 0);
        for v in 0..k.height {
            for u in 0..k.width {
                let d = ray(&p, body_from_cam, u as f64, v as f64);
                let at = cam + d * (-cam.y / d.y);
                if at.x > 3.0 {
                    s += coma.if_y[(v * k.width + u) as usize] as f64;
                    n += 1;
                }
            }
        }
        (s, n)
    };
    let (day, n) = sum(DVec3::new(0.5, 0.0, 0.866), 0.3);
    let (night, _) = sum(DVec3::new(-0.5, 0.0, 0.866), 0.3);
    let (off, _) = sum(DVec3::new(-0.5, 0.0, 0.866), 0.0);
    eprintln!("night switch over {n} pixels: night / day = {:.5} (0.3), off {off:e}", night / day);
    assert!(day > 0.0);
    assert!((night / day / 0.3 - 1.0).abs() < 0.01, "{}", night / day);
    assert_eq!(off, 0.0, "no jet light from a dark source with night activity 0");
}

fn run(out: &Path, sets: &[&str]) -> std::process::Output {
    let out_s = out.to_str().unwrap();
    let mut args = vec!["render", "--out", out_s, "--width", "48", "--height", "48", "--spp", "4", "--quiet"];
    args.extend(["--set", "trajectory.frames=1", "--set", "coma.enabled=true", "--force"]);
    for s in sets {
        args.extend(["--set", s]);
    }
    regolith(&args)
}

#[test]
fn bad_jet_keys_exit_2_naming_the_key_and_a_jet_writes_its_mask() {
    let dir = scratch("jets-bad");
    let ok = "latitude_deg = 10.0, longitude_deg = 30.0, half_angle_deg = 20.0, speed_m_s = 50.0, share = 0.4";
    for (jets, key, expected) in [
        ("{ latitude_deg = 95.0 }", "coma.jets[0].latitude_deg", "[-90, 90]"),
        ("{ longitude_deg = nan }", "coma.jets[0].longitude_deg", "finite"),
        ("{ half_angle_deg = 0.0 }", "coma.jets[0].half_angle_deg", "(0, 90]"),
        ("{ half_angle_deg = 91.0 }", "coma.jets[0].half_angle_deg", "(0, 90]"),
        ("{ speed_m_s = -3.0 }", "coma.jets[0].speed_m_s", "> 0"),
        ("{ share = 1.5 }", "coma.jets[0].share", "(0, 1]"),
        (&format!("{{ {ok} }}, {{ share = 0.7 }}"), "coma.jets[1].share", "sum to at most 1"),
    ] {
        let o = run(&dir.join("out"), &[&format!("coma.jets=[{jets}]")]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{jets}: {err}");
        assert!(err.contains(key) && err.contains(expected), "{jets}: {err}");
    }
    for (set, key) in [("coma.night_activity=1.2", "coma.night_activity"), ("coma.speed_m_s=0.0", "coma.speed_m_s")] {
        let o = run(&dir.join("out"), &[set, &format!("coma.jets=[{{ {ok} }}]")]);
        assert_eq!(o.status.code(), Some(2), "{set}: {}", stderr(&o));
        assert!(stderr(&o).contains(key), "{set}: {}", stderr(&o));
    }
    // Without jets their keys do nothing, and are refused so.
    let o = run(&dir.join("out"), &["coma.spin_deg_per_day=10.0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("coma.spin_deg_per_day") && stderr(&o).contains("coma.jets"), "{}", stderr(&o));
    // A jet: its mask and its manifest line.
    let out = dir.join("good");
    let o = run(&out, &["coma.afrho_m=100.0", &format!("coma.jets=[{{ {ok} }}]")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("jets/000000.png").is_file());
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(manifest.contains("jets/NNNNNN.png"));
    // Without jets no mask.
    let plain = dir.join("plain");
    let o = run(&plain, &["coma.afrho_m=100.0"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!plain.join("jets").exists());
}
