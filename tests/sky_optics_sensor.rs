//! Stars, optics, the detector and motion blur, end to end: where stars land and how bright
//! they are, the PSF's energy and width in a rendered frame, sensor statistics through the
//! whole pipeline, motion blur's smear, and bad values.

mod common;

use common::*;
use glam::DVec3;
use regolith::geometry::frames::{AU_KM, look_at_cam_from_w, quat_to_wxyz};
use regolith::light::stars::{hipparcos, irradiance_w_m2};

fn radec(ra_deg: f64, dec_deg: f64) -> DVec3 {
    let (ra, de) = (ra_deg.to_radians(), dec_deg.to_radians());
    DVec3::new(de.cos() * ra.cos(), de.cos() * ra.sin(), de.sin())
}

/// A camera 10 km from the body looking along `dir` (J2000 = W), the body behind it.
fn looking_at(dir_: &std::path::Path, dir: DVec3) -> (String, glam::DQuat) {
    let q = look_at_cam_from_w(-dir);
    let [w, x, y, z] = quat_to_wxyz(q);
    let cam = dir * 10.0;
    let text = format!(
        "cam_x,cam_y,cam_z,sun_x,sun_y,sun_z,q_cam_w,q_cam_x,q_cam_y,q_cam_z\n{},{},{},{},0,0,{w},{x},{y},{z}\n",
        cam.x, cam.y, cam.z, AU_KM
    );
    (write_csv(dir_, "stars.csv", &text).display().to_string(), q)
}

/// A window's DN sum and centroid (u, v) around (u0, v0), background 0.
fn blob(img: &[f32], w: usize, u0: f64, v0: f64, r: i64) -> (f64, f64, f64) {
    let (mut s, mut su, mut sv) = (0.0, 0.0, 0.0);
    let h = img.len() / w;
    for dv in -r..=r {
        for du in -r..=r {
            let (u, v) = (u0.round() as i64 + du, v0.round() as i64 + dv);
            if u < 0 || v < 0 || u >= w as i64 || v >= h as i64 {
                continue;
            }
            let x = img[v as usize * w + u as usize] as f64;
            s += x;
            su += x * u as f64;
            sv += x * v as f64;
        }
    }
    (s, su / s, sv / s)
}

#[test]
fn orions_belt_lands_where_the_catalogue_says_with_fluxes_in_ratio() {
    let dir = scratch("orion");
    let (csv, q) = looking_at(&dir, radec(84.0534, -1.2019)); // Alnilam
    let p = prepared(&[
        format!("trajectory.file=\"{csv}\""),
        "camera.width=256".into(),
        "camera.height=256".into(),
        "camera.fov_deg=12".into(),
        "render.spp=1".into(),
        "stars.enabled=true".into(),
        "stars.magnitude_limit=3.5".into(),
        "optics.psf_sigma_px=1.2".into(),
    ]);
    let f = film(&p, 0);
    let view = regolith::sequence::view(&p, 0);
    let (radiance, drawn) = p.imaging.radiance(&p.scene, &view, &f);
    let k = p.intrinsics;
    // Alnitak, Alnilam, Mintaka: the belt, from the catalogue directly.
    let belt = [26727u32, 26311, 25930];
    let mut fluxes = Vec::new();
    for hip in belt {
        let star = hipparcos().iter().find(|s| s.hip == hip).unwrap();
        let (u, v) = k.project(q * star.dir).expect("in front");
        assert!(drawn.iter().any(|d| d.hip == hip), "HIP {hip} not drawn");
        let (sum, cu, cv) = blob(&radiance, k.width as usize, u, v, 6);
        assert!((cu - u).hypot(cv - v) < 1.0, "HIP {hip}: centroid ({cu:.2}, {cv:.2}) vs catalogue ({u:.2}, {v:.2})");
        fluxes.push((star.v_mag as f64, sum));
    }
    // Brighter stars give more flux, in the ratio 10^(-0.4 dm) (20 %).
    for i in 0..3 {
        for j in 0..3 {
            if i != j {
                let want = 10f64.powf(-0.4 * (fluxes[i].0 - fluxes[j].0));
                let got = fluxes[i].1 / fluxes[j].1;
                assert!((got / want - 1.0).abs() < 0.2, "flux ratio {got} vs {want}");
            }
        }
    }
    // On the renderer's scale: a blob sums to E / Omega_px.
    let e = irradiance_w_m2(fluxes[1].0, 1361.0);
    assert!((fluxes[1].1 / (e * k.fx * k.fy) - 1.0).abs() < 0.01);
}

#[test]
fn the_psf_keeps_a_stars_energy_and_has_the_set_width() {
    let dir = scratch("psf");
    let (csv, _) = looking_at(&dir, radec(101.287, -16.716)); // Sirius
    let sums: Vec<(f64, f64)> = [0.0, 2.0]
        .iter()
        .map(|&sigma| {
            let p = prepared(&[
                format!("trajectory.file=\"{csv}\""),
                "camera.width=128".into(),
                "camera.height=128".into(),
                "camera.fov_deg=4".into(),
                "render.spp=1".into(),
                "stars.enabled=true".into(),
                "stars.magnitude_limit=2".into(),
                format!("optics.psf_sigma_px={sigma}"),
            ]);
            let f = film(&p, 0);
            let (radiance, drawn) = p.imaging.radiance(&p.scene, &regolith::sequence::view(&p, 0), &f);
            let s = drawn.iter().find(|d| d.hip == 32349).expect("Sirius drawn");
            let (sum, cu, cv) = blob(&radiance, 128, s.u, s.v, 14);
            // Second moment along u, less the pixel box's own 1/12.
            let mut m2 = 0.0;
            for v in 0..128 {
                for u in 0..128 {
                    let x = radiance[v * 128 + u] as f64;
                    if (u as f64 - cu).abs() <= 14.0 && (v as f64 - cv).abs() <= 14.0 {
                        m2 += x * (u as f64 - cu).powi(2);
                    }
                }
            }
            (sum, (m2 / sum - 1.0 / 12.0).max(0.0).sqrt())
        })
        .collect();
    assert!((sums[1].0 / sums[0].0 - 1.0).abs() < 1e-3, "energy {} -> {}", sums[0].0, sums[1].0);
    assert!((sums[1].1 / 2.0 - 1.0).abs() < 0.1, "measured sigma {}", sums[1].1);
}

#[test]
fn a_dark_frame_through_the_pipeline_has_the_bias_dark_current_and_read_noise() {
    let dir = scratch("dark");
    let (csv, _) = looking_at(&dir, radec(0.0, -89.0)); // near the south pole: few bright stars
    let p = prepared(&[
        format!("trajectory.file=\"{csv}\""),
        "camera.width=200".into(),
        "camera.height=200".into(),
        "render.spp=1".into(),
        "sensor.model=\"ccd\"".into(),
        "sensor.bit_depth=16".into(),
        "sensor.gain_e_per_dn=2".into(),
        "sensor.read_noise_e=8".into(),
        "sensor.bias_dn=100".into(),
        "sensor.dark_current_e_per_s=50".into(),
        "sensor.exposure_s=2".into(),
        "sensor.prnu=0".into(),
        "sensor.dsnu_e_per_s=0".into(),
        "sensor.hot_pixel_fraction=0".into(),
        "sensor.dead_pixel_fraction=0".into(),
        "exposure.mode=\"fixed\"".into(),
        "camera.focal_length_mm=50".into(),
        "camera.pixel_pitch_um=10".into(),
    ]);
    let f = film(&p, 0);
    let (radiance, _) = p.imaging.radiance(&p.scene, &regolith::sequence::view(&p, 0), &f);
    let exposure = p.choose_exposure();
    assert_eq!(exposure.exposure_s, Some(2.0));
    let dn = p.imaging.expose(&radiance, &exposure, None, 0);
    let n = dn.len() as f64;
    let mean = dn.iter().map(|&d| d as f64).sum::<f64>() / n;
    let var = dn.iter().map(|&d| (d as f64 - mean).powi(2)).sum::<f64>() / n;
    // bias + dark * t / gain = 100 + 100 / 2; sigma = sqrt(read^2 + dark shot) / gain.
    assert!((mean / 150.0 - 1.0).abs() < 0.05, "mean {mean}");
    let sigma_want = (64.0f64 + 100.0).sqrt() / 2.0;
    assert!((var.sqrt() / sigma_want - 1.0).abs() < 0.05, "sigma {} vs {sigma_want}", var.sqrt());
    // noise = false: the same frame twice, bit for bit, and flat.
    let mut quiet = p.scenario.clone();
    quiet.sensor.noise = false;
    let im = regolith::imaging::Imaging::new(&quiet, &p.intrinsics).unwrap();
    let a = im.expose(&radiance, &exposure, None, 0);
    assert_eq!(a, im.expose(&radiance, &exposure, None, 1));
    assert!(a.iter().all(|&d| d == 150));
}

#[test]
fn motion_blur_smears_the_body_by_its_motion_over_the_exposure() {
    let dir = scratch("motion");
    // A 1 km sphere passing 20 km away at 2 km/s across the line of sight; 0.5 s exposure:
    // 1 km of motion, 0.05 rad, so f * 0.05 px of smear.
    let mut text = String::from("et,cam_x,cam_y,cam_z,sun_x,sun_y,sun_z,exposure_s\n");
    for k in 0..5 {
        let t = k as f64 - 2.0;
        text += &format!("{t},{},-20,0,0,{},0,0.5\n", 2.0 * t, -AU_KM);
    }
    let csv = write_csv(&dir, "pass.csv", &text);
    // The camera attitude is the look-at default: it turns to follow the body, so fix it.
    let q = look_at_cam_from_w(DVec3::new(0.0, -20.0, 0.0));
    let [w, x, y, z] = quat_to_wxyz(q);
    let fixed = text
        .lines()
        .enumerate()
        .map(
            |(i, l)| {
                if i == 0 { format!("{l},q_cam_w,q_cam_x,q_cam_y,q_cam_z") } else { format!("{l},{w},{x},{y},{z}") }
            },
        )
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&csv, fixed + "\n").unwrap();
    let render = |blur: bool| {
        let p = prepared(&[
            "model.shape=\"sphere\"".into(),
            "model.radius_km=1".into(),
            format!("trajectory.file=\"{}\"", csv.display()),
            "camera.width=128".into(),
            "camera.height=128".into(),
            "camera.fov_deg=12".into(),
            "render.spp=64".into(),
            format!("motion.enabled={blur}"),
            "motion.slices=32".into(),
            "motion.interpolation=\"linear\"".into(),
        ]);
        let f = film(&p, 2);
        let k = p.intrinsics;
        // Brightness-weighted variance along u.
        let (mut s, mut su, mut suu) = (0.0, 0.0, 0.0);
        for (i, &l) in f.radiance.iter().enumerate() {
            let u = (i % 128) as f64;
            s += l as f64;
            su += l as f64 * u;
            suu += l as f64 * u * u;
        }
        let mean = su / s;
        (suu / s - mean * mean, k.fx, f.mask.clone())
    };
    let (still, fx, mask_still) = render(false);
    let (blurred, _, mask_blur) = render(true);
    let smear = fx * 0.05;
    // A box of length L adds L^2 / 12 to the variance along the motion.
    let added = blurred - still;
    assert!((added / (smear * smear / 12.0) - 1.0).abs() < 0.1, "added variance {added} vs {}", smear * smear / 12.0);
    // Truth stays at mid-exposure.
    assert_eq!(mask_still, mask_blur);
}

#[test]
fn bad_sky_optics_and_sensor_values_exit_2() {
    let root = scratch("sos-bad");
    let out = root.join("out");
    let untimed =
        write_csv(&root, "untimed.csv", &format!("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0,-3,0,{AU_KM},0,0\n"))
            .display()
            .to_string();
    for (args, needle) in [
        (vec!["--set", "optics.psf_sigma_px=-1"], "optics.psf_sigma_px"),
        (vec!["--set", "sensor.preset=voyager"], "voyager"),
        (vec!["--set", "sensor.bit_depth=11"], "sensor.bit_depth"),
        (vec!["--set", "optics.distortion=[0.1, 0, 0]"], "distortion"),
        (vec!["--set", "stars.sky=milky-way"], "stars.sky"),
        (vec!["--set", "motion.enabled=true", "--trajectory", untimed.as_str()], "time or et column"),
        (vec!["--set", "optics.psf=\"kernel\"", "--set", "optics.kernel=\"/nonexistent/psf.png\""], "psf.png"),
    ] {
        let mut a = vec!["render", "--out", out.to_str().unwrap(), "--width", "16", "--height", "16", "--spp", "1"];
        a.extend(args.iter());
        let o = regolith(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!out.exists());
    }
}
