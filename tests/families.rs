//! The families against the shape model's scale and the literature's populations: relief only
//! below the model's resolution (src/body/scale.rs), absolute populations drawn at their
//! density and slope, the body presets, and their bad values.

mod common;

use common::*;
use glam::{DVec3, Vec3};
use regolith::body::config::RoughnessConfig;
use regolith::body::population::fitted_slope;
use regolith::body::relief::Relief;
use regolith::body::scale::ScaleCut;
use regolith::geometry::frames::AU_KM;

/// A camera row looking at the body from `range` km on -y, Sun at 1 au at 30 deg phase.
fn one_row(dir: &std::path::Path, range: f64) -> String {
    let sun = DVec3::new(0.5, -0.866, 0.0) * AU_KM;
    let csv = write_csv(
        dir,
        "t.csv",
        &format!("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0,{},0,{},{},{}\n", -range, sun.x, sun.y, sun.z),
    );
    csv.display().to_string()
}

/// Power of `h` sampled at `n` points around a circle, in the harmonics `ks` (a plain DFT).
fn power(h: &[f64], ks: std::ops::Range<usize>) -> f64 {
    let n = h.len();
    ks.map(|k| {
        let (mut re, mut im) = (0.0, 0.0);
        for (j, v) in h.iter().enumerate() {
            let a = std::f64::consts::TAU * (k * j) as f64 / n as f64;
            re += v * a.cos();
            im -= v * a.sin();
        }
        (re * re + im * im) / (n * n) as f64
    })
    .sum()
}

#[test]
fn the_relief_keeps_only_wavelengths_below_the_models_resolution() {
    // fBm of wavelengths 200 m down to 0.8 m on a 1 km sphere, cut at a 20 m resolution;
    // heights along four great circles, 8192 samples each (0.77 m apart).
    let cfg = RoughnessConfig { amplitude: 0.01, wavelength: 0.2, octaves: 9, ..RoughnessConfig::default() };
    let cut = ScaleCut { resolution_km: 0.02 };
    let plain = Relief::new(&cfg, 1.0, 1e-4, 0.0, 5, None).unwrap();
    let tapered = Relief::new(&cfg, 1.0, 1e-4, 0.0, 5, Some(cut)).unwrap();
    let n = 8192;
    // Harmonic k around the unit circle has wavelength 2 pi / k km: the cut (20 m) is k = 314.
    let above = 1..314;
    let below = 628..n / 2;
    let (mut sums, mut worst_move, mut rms_kept) = ([0.0f64; 4], [0.0f64; 2], 0.0f64);
    for c in 0..4 {
        let axis = [Vec3::X, Vec3::Y, Vec3::Z, Vec3::new(1.0, 1.0, 1.0).normalize()][c];
        let (u, v) = axis.any_orthonormal_pair();
        let points: Vec<Vec3> = (0..n)
            .map(|j| {
                let a = std::f32::consts::TAU * j as f32 / n as f32;
                u * a.cos() + v * a.sin()
            })
            .collect();
        let h = |r: &Relief| points.iter().map(|p| f64::from(r.full_height(*p))).collect::<Vec<f64>>();
        let (hp, ht) = (h(&plain), h(&tapered));
        sums[0] += power(&hp, above.clone());
        sums[1] += power(&ht, above.clone());
        sums[2] += power(&hp, below.clone());
        sums[3] += power(&ht, below.clone());
        // The surface at the facet scale: heights averaged over 20 m (26 samples), with the cut
        // and without; and the relief the cut keeps, its rms.
        for j in (0..n).step_by(16) {
            let mean = |h: &[f64]| (0..26).map(|i| h[(j + i) % n]).sum::<f64>() / 26.0;
            worst_move[0] = f64::max(worst_move[0], mean(&ht).abs());
            worst_move[1] = f64::max(worst_move[1], mean(&hp).abs());
        }
        rms_kept += ht.iter().map(|x| x * x).sum::<f64>() / (4 * n) as f64;
    }
    let rms_kept = rms_kept.sqrt();
    let (kept_above, kept_below) = (sums[1] / sums[0], sums[3] / sums[2]);
    eprintln!(
        "relief power at wavelengths over the 20 m cut: {:.3e} -> {:.3e} km^2 ({:.4} of it); under 10 m: {:.3} of it; \
         the surface averaged over 20 m moves at most {:.3} m with the cut, {:.3} m without (the relief kept: {:.3} m rms)",
        sums[0],
        sums[1],
        kept_above,
        kept_below,
        worst_move[0] * 1e3,
        worst_move[1] * 1e3,
        rms_kept * 1e3
    );
    assert!(kept_above < 0.01, "{kept_above}");
    assert!(kept_below > 0.85, "{kept_below}");
    assert!(worst_move[0] < 0.05 * worst_move[1], "{worst_move:?} km, the relief kept {rms_kept} km rms");
}

#[test]
fn on_bennu_the_rocky_family_leaves_the_models_facets_where_they_are() {
    // The rocky family on bennu.ply (3 m facets): relief and craters with the cut at the
    // model's resolution, and without (a resolution far above every size).
    let dir = scratch("families-bennu");
    let model = shipped_model("bennu.ply");
    let plain = prepared(&[
        format!("model.file=\"{}\"", model.display()),
        format!("trajectory.file=\"{}\"", one_row(&dir, 1.0)),
    ]);
    let family = |extra: &[&str]| {
        let mut sets = vec![
            format!("model.file=\"{}\"", model.display()),
            format!("trajectory.file=\"{}\"", one_row(&dir, 1.0)),
            "body.family=\"rocky\"".to_string(),
            "body.boulders.small.count=[0, 0]".into(),
            "body.boulders.medium.count=[0, 0]".into(),
            "body.boulders.large.count=[0, 0]".into(),
            "camera.width=256".into(),
            "camera.height=256".into(),
        ];
        sets.extend(extra.iter().map(|s| s.to_string()));
        prepared(&sets)
    };
    let cut = family(&[]);
    let uncut = family(&["body.model_resolution_m=1e5"]);
    let res_m = cut.body.model_resolution_m.unwrap();
    assert!((2.0..4.0).contains(&res_m), "{res_m} m");
    assert!(cut.craters.iter().all(|c| f64::from(c.diameter_km) * 1e3 <= res_m), "a crater over the resolution");
    // Each original vertex's move, averaged over the vertices within two facets of it: the
    // model's own surface at its facet scale.
    let base = &plain.scene.body;
    let n0 = base.positions.len();
    let smoothed_move = |p: &regolith::sequence::Prepared| {
        let moved = &p.scene.body.positions;
        let normals = &base.normals;
        let r = (2.0 * res_m * 1e-3) as f32;
        let mut worst = 0.0f32;
        let mut sum2 = 0.0f64;
        let mut n = 0;
        for i in (0..n0).step_by(97) {
            let c = base.positions[i];
            let (mut s, mut k) = (0.0f32, 0);
            for j in 0..n0 {
                if base.positions[j].distance(c) < r {
                    s += (moved[j] - base.positions[j]).dot(normals[j]);
                    k += 1;
                }
            }
            let m = s / k as f32;
            worst = worst.max(m.abs());
            sum2 += f64::from(m * m);
            n += 1;
        }
        ((sum2 / n as f64).sqrt() * 1e3, f64::from(worst) * 1e3)
    };
    let ((rms_cut, worst_cut), (rms_uncut, worst_uncut)) = (smoothed_move(&cut), smoothed_move(&uncut));
    eprintln!(
        "bennu.ply ({res_m:.2} m facets), rocky family without boulders: the surface averaged over two facets moves \
         {rms_cut:.3} m rms (worst {worst_cut:.3} m) with the cut, {rms_uncut:.3} m rms (worst {worst_uncut:.3} m) without; \
         {} craters with, {} without",
        cut.craters.len(),
        uncut.craters.len()
    );
    assert!(rms_cut < 0.02 * res_m && worst_cut < 0.25 * res_m, "{rms_cut} m rms, worst {worst_cut} m");
    assert!(rms_uncut > 10.0 * rms_cut, "{rms_uncut} vs {rms_cut}");
}

/// A sphere of Bennu's area under the `bennu` preset, seen from `range` km on a 512 px camera.
fn bennu_sphere(dir: &std::path::Path, range: f64, extra: &[&str]) -> regolith::sequence::Prepared {
    let mut sets = vec![
        "model.shape=\"sphere\"".to_string(),
        "model.radius_km=0.2495".into(),
        "model.subdivisions=6".into(),
        "body.family=\"bennu\"".into(),
        format!("trajectory.file=\"{}\"", one_row(dir, range)),
        "camera.width=512".into(),
        "camera.height=512".into(),
        "camera.fov_deg=30.0".into(),
        "truth.features=false".into(),
    ];
    sets.extend(extra.iter().map(|s| s.to_string()));
    prepared(&sets)
}

#[test]
fn absolute_populations_are_drawn_at_their_density_and_slope() {
    let dir = scratch("families-populations");
    let p = bennu_sphere(&dir, 1.0, &[]);
    // The densities apply to the model's area before craters displace it.
    let area = regolith::body::scale::area_km2(&regolith::geometry::shapes::icosphere(0.2495, 6));
    let pixel_km = p.body.ground_sample_m.unwrap() * 1e-3;
    assert!((0.75..0.8).contains(&area) && pixel_km < 1e-3, "{area} km^2, {pixel_km} km per px");
    // Boulders: N(>20 m) = 25 km^-2, slope 2.9, drawn from 2 px (boulders.min_px; 1.6 m) to
    // 100 m.
    let floor = 2.0 * pixel_km;
    let sizes: Vec<f64> = p.boulders.iter().map(|b| f64::from(b.size_km)).collect();
    assert!(sizes.iter().all(|&s| s >= floor * 0.999 && s <= 0.1));
    let expect = |d: f64| area * 25.0 * (d / 0.02f64).powf(-2.9);
    for d in [floor, 0.002, 0.005, 0.02] {
        let n = sizes.iter().filter(|&&s| s > d).count() as f64;
        let e = expect(d) - expect(0.1);
        eprintln!("boulders > {} m: {n} drawn, {e:.1} expected", d * 1e3);
        assert!((n - e).abs() < 3.0 * e.sqrt() + 1.0, "N(>{d} km) = {n}, expected {e}");
    }
    let b = fitted_slope(&sizes, floor, 0.1);
    let sigma = 2.9 / (sizes.len() as f64).sqrt();
    eprintln!("boulder slope fitted {b:.4} over {} boulders (2.9 +- {sigma:.4})", sizes.len());
    assert!((b - 2.9).abs() < 3.0 * sigma);
    // Craters: N(>10 m) = 138 km^-2, slope 2, from 6 px (refine.crater_min_px) to 250 m.
    let lo = 6.0 * pixel_km;
    let d: Vec<f64> = p.craters.iter().map(|c| f64::from(c.diameter_km)).collect();
    assert!(d.iter().all(|&x| x >= lo * 0.999 && x <= 0.25));
    let e = area * 138.0 * ((lo / 0.01).powi(-2) - (0.25f64 / 0.01).powi(-2));
    let b = fitted_slope(&d, lo, 0.25);
    let sigma = 2.0 / (d.len() as f64).sqrt();
    eprintln!(
        "craters: {} drawn from {:.2} m, {e:.1} expected; slope fitted {b:.3} (2 +- {sigma:.3})",
        d.len(),
        lo * 1e3
    );
    assert!((d.len() as f64 - e).abs() < 3.0 * e.sqrt(), "{} craters, expected {e}", d.len());
    assert!((b - 2.0).abs() < 3.0 * sigma, "{b}");
    // The boulders from 1 m to the floor are folded.
    assert!(p.body.unresolved_boulder_cover > 0.0 && p.body.unresolved_theta_bar_deg > 0.0);

    // From 50 km (39 m per pixel) the boulders under 2 pixels and the craters under 6 fold
    // into the photometry: fewer drawn, a shadowing term instead.
    let far = bennu_sphere(&dir, 50.0, &[]);
    let pixel = far.body.ground_sample_m.unwrap() * 1e-3;
    assert!(far.boulders.iter().all(|b| f64::from(b.size_km) >= 2.0 * pixel * 0.999));
    assert!(far.craters.iter().all(|c| f64::from(c.diameter_km) >= 6.0 * pixel * 0.999));
    assert!(far.body.unresolved_theta_bar_deg > 5.0 && far.body.unresolved_boulder_cover > 0.1, "{:?}", far.body);
    assert!(matches!(far.scene.photometry, regolith::photometry::Photometry::Shadowed { .. }));
    eprintln!(
        "from 50 km: {} boulders, {} craters drawn; folded: theta_bar {:.1} deg, boulder cover {:.3}",
        far.boulders.len(),
        far.craters.len(),
        far.body.unresolved_theta_bar_deg,
        far.body.unresolved_boulder_cover
    );
}

#[test]
fn a_models_resolution_bounds_the_populations_and_thins_them_across_it() {
    // The bennu preset on the sphere with a 20 m resolution: no crater or boulder over 20 m,
    // all of them up to 10 m, and a thinning share between.
    let dir = scratch("families-cut");
    let p = bennu_sphere(&dir, 1.0, &["body.model_resolution_m=20"]);
    let sizes: Vec<f64> = p.boulders.iter().map(|b| f64::from(b.size_km)).collect();
    assert!(sizes.iter().all(|&s| s <= 0.02));
    let area = regolith::body::scale::area_km2(&regolith::geometry::shapes::icosphere(0.2495, 6));
    let n = |lo: f64, hi: f64| sizes.iter().filter(|&&s| s > lo && s <= hi).count() as f64;
    let law = |lo: f64, hi: f64| area * 25.0 * ((lo / 0.02f64).powf(-2.9) - (hi / 0.02f64).powf(-2.9));
    let (full, band) = ((n(0.005, 0.01), law(0.005, 0.01)), (n(0.01, 0.02), law(0.01, 0.02)));
    eprintln!("20 m resolution: boulders 5-10 m {} of {:.0}, 10-20 m {} of {:.0}", full.0, full.1, band.0, band.1);
    assert!((full.0 - full.1).abs() < 3.0 * full.1.sqrt());
    assert!(band.0 > 0.2 * band.1 && band.0 < 0.8 * band.1);
    assert!(p.craters.iter().all(|c| c.diameter_km <= 0.02));
}

#[test]
fn the_body_presets_render_and_bad_values_exit_2_naming_their_key() {
    let dir = scratch("families-cli");
    let traj = one_row(&dir, 1.0);
    for family in ["bennu", "ryugu", "eros", "67p"] {
        let out = dir.join(family);
        let o = regolith(&[
            "body",
            "--family",
            family,
            "--set",
            "model.radius_km=0.25",
            "--set",
            &format!("trajectory.file=\"{traj}\""),
            "--set",
            "camera.width=128",
            "--set",
            "camera.height=128",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{family}: {}", stderr(&o));
        let body: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("body.json")).unwrap()).unwrap();
        assert_eq!(body["scenario"]["photometry"]["preset"].as_str(), Some(family), "{family}");
        assert_eq!(body["body"]["family"].as_str(), Some(family));
    }
    for (set, key) in [
        ("body.model_resolution_m=-1", "body.model_resolution_m"),
        ("body.boulders.size_m=[5.0, 1.0]", "body.boulders.size_m"),
        ("body.boulders.density_km2=-3", "body.boulders.density_km2"),
        ("body.boulders.min_px=-1", "body.boulders.min_px"),
        ("body.craters.small.reference_diameter_m=0", "body.craters.small.reference_diameter_m"),
        ("body.craters.small.diameter_m=[0.0, 10.0]", "body.craters.small.diameter_m"),
        ("body.craters.small.count=10", "body.craters.small.count"),
    ] {
        let o = regolith(&["body", "--family", "bennu", "--set", set, "--out", dir.join("bad").to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{set}: {}", stderr(&o));
        assert!(stderr(&o).contains(key), "{set}: {}", stderr(&o));
    }
    let o = regolith(&["body", "--family", "vesta", "--out", dir.join("bad").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("67p") && stderr(&o).contains("bennu"), "{}", stderr(&o));
}
