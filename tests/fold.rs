//! The photometric fold of detail too small to draw (src/body/unresolved.rs): a sphere of
//! Lommel-Seeliger ground (Bennu's law, without its phase function) under a field of boulders
//! 2-6 m across, each far below the 21 m pixel, drawn as geometry; the same field folded into
//! Hapke's shadowing function instead; and the sphere alone. Disk-integrated brightness at
//! phase 0.5 to 130 deg.

mod common;

use common::*;
use glam::DVec3;
use regolith::geometry::frames::AU_KM;

const PHASES: [f64; 7] = [0.5, 20.0, 45.0, 70.0, 90.0, 110.0, 130.0];

/// A 0.5 km sphere seen from 20 km on -y, the Sun at each of `PHASES` in the x-y plane;
/// boulders of N(>2 m) = `density` per km^2, slope 2.5, 2-6 m, drawn from `min_px` pixels.
fn sphere(dir: &std::path::Path, density: f64, min_px: f64) -> regolith::sequence::Prepared {
    let mut rows = String::from("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n");
    for g in PHASES {
        let s = DVec3::new(g.to_radians().sin(), -g.to_radians().cos(), 0.0) * AU_KM;
        rows.push_str(&format!("0,-20,0,{},{},0\n", s.x, s.y));
    }
    let csv = write_csv(dir, "phases.csv", &rows);
    prepared(&[
        "seed=3".into(),
        "model.shape=\"sphere\"".into(),
        "model.radius_km=0.5".into(),
        "model.subdivisions=6".into(),
        format!("trajectory.file=\"{}\"", csv.display()),
        "camera.width=64".into(),
        "camera.height=64".into(),
        "camera.fov_deg=4.0".into(),
        "render.spp=64".into(),
        "photometry.law=\"lommel-seeliger\"".into(),
        "photometry.albedo=0.1".into(),
        "truth.features=false".into(),
        "body.boulders.distribution=\"density\"".into(),
        format!("body.boulders.density_km2={density}"),
        "body.boulders.reference_size_m=2.0".into(),
        "body.boulders.size_m=[2.0, 6.0]".into(),
        "body.boulders.power_law_slope=2.5".into(),
        format!("body.boulders.min_px={min_px}"),
    ])
}

/// Sum of the radiance over the image at each phase: the disk-integrated brightness.
fn disk(p: &regolith::sequence::Prepared) -> Vec<f64> {
    (0..PHASES.len()).map(|i| film(p, i).radiance.iter().map(|&r| f64::from(r)).sum()).collect()
}

#[test]
fn boulders_far_below_a_pixel_fold_into_the_photometry_as_their_geometry_shades() {
    let dir = scratch("fold");
    let drawn = sphere(&dir, 86_000.0, 0.0);
    let folded = sphere(&dir, 86_000.0, 1e3);
    let bare = sphere(&dir, 0.0, 0.0);
    assert!(drawn.boulders.len() > 200_000 && folded.boulders.is_empty(), "{}", drawn.boulders.len());
    let (theta, cover) = (folded.body.unresolved_theta_bar_deg, folded.body.unresolved_boulder_cover);
    assert!((cover - 0.28).abs() < 0.02, "cover {cover}");
    assert!(drawn.body.unresolved_theta_bar_deg == 0.0 && theta > 20.0, "theta {theta}");
    let pixel_m = drawn.body.ground_sample_m.unwrap();
    assert!(pixel_m > 6.0 / 0.3, "{pixel_m} m per pixel");
    let (g, f, b) = (disk(&drawn), disk(&folded), disk(&bare));
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    eprintln!("{cover:.3} of the ground under boulders, folded as theta_bar {theta:.1} deg; {pixel_m:.1} m per pixel");
    eprintln!("phase  drawn/bare  folded/drawn  bare/drawn  folded phase curve / drawn's (at 20 deg)");
    for k in 0..PHASES.len() {
        let curve = (f[k] / f[1]) / (g[k] / g[1]);
        eprintln!(
            "{:5.1}  {:.4}      {:.4}        {:.4}      {:.4}",
            PHASES[k],
            g[k] / b[k],
            f[k] / g[k],
            b[k] / g[k],
            curve
        );
        worst = (
            worst.0.max((f[k] / g[k] - 1.0).abs()),
            worst.1.max((curve - 1.0).abs()),
            worst.2.max((b[k] / g[k] - 1.0).abs()),
        );
    }
    eprintln!(
        "worst: folded vs drawn {:.1} %, its phase curve {:.1} %; no fold {:.1} %",
        100.0 * worst.0,
        100.0 * worst.1,
        100.0 * worst.2
    );
    // The fold holds the brightness to FOLD_TOLERANCE and its phase dependence to
    // CURVE_TOLERANCE; without it the bare sphere is off by far more (the shadows it leaves out).
    assert!(worst.0 < FOLD_TOLERANCE && worst.1 < CURVE_TOLERANCE, "{worst:?}");
    assert!(worst.2 > 10.0 * FOLD_TOLERANCE, "{worst:?}");
}

/// How far the folded disk-integrated brightness may lie from the drawn boulders': 12 %, over
/// the 10.3 % measured (at 90 deg). The rest is the model's form, not its slope: Hapke's
/// shadowing of Gaussian facets is not a field of rocks (the drawn rocks brighten the disk by
/// 4 % at opposition and shade more steeply between 45 and 110 deg), and no constant mean
/// slope does better (30 deg: 12.3 %, 32.5 deg: 22.9 %, against the 27.7 deg derived).
const FOLD_TOLERANCE: f64 = 0.12;

/// How far the folded phase curve (brightness over its value at 20 deg) may lie from the drawn
/// one: 17 %, over the 14.5 % measured (at 90 deg).
const CURVE_TOLERANCE: f64 = 0.17;
