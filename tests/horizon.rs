//! Per-face horizons (`render.horizons`): a bounce ray above its face's conservative horizon
//! skips the tree, which must change no pixel; and horizon bands (`render.horizon_bands`):
//! first-bounce directions drawn only below it must leave the scattered light's expectation as
//! it was and take most of its noise away.

mod common;

use common::*;
use regolith::geometry::frames::AU_KM;

/// The image of Bennu at albedo 0.5 (so that the scattered light is a few percent),
/// 128 x 128 px, for `bounces`, horizons `auto` / `on` / `off`, horizon bands on or off, with `seed`.
fn bennu(bounces: u32, horizons: &str, bands: bool, seed: u64) -> Vec<f32> {
    traced(bounces, horizons, bands, seed).0
}

/// [`bennu`]'s image and the rays it traced.
fn traced(bounces: u32, horizons: &str, bands: bool, seed: u64) -> (Vec<f32>, u64) {
    let dir = scratch("horizon-bennu");
    let model = shipped_model("bennu.ply");
    let csv = write_csv(
        &dir,
        "t.csv",
        &format!(
            "cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0.1,-0.95,0.25,{},{},{}\n",
            0.6 * AU_KM,
            -0.7 * AU_KM,
            0.3 * AU_KM
        ),
    );
    let p = prepared(&[
        "photometry.albedo=0.5".into(),
        format!("model.file=\"{}\"", model.display()),
        format!("trajectory.file=\"{}\"", csv.display()),
        "camera.width=128".into(),
        "camera.height=128".into(),
        "render.spp=32".into(),
        format!("render.max_bounces={bounces}"),
        format!("render.horizons=\"{horizons}\""),
        // Fixed, since `auto` sends two where there are horizons.
        "render.first_bounce_rays=1".into(),
        format!("render.horizon_bands={bands}"),
        format!("seed={seed}"),
    ]);
    let f = film(&p, 0);
    (f.radiance, f.rays)
}

fn sum(img: &[f32]) -> f64 {
    img.iter().map(|&x| f64::from(x)).sum()
}

/// RMS of the per-pixel difference of two images over the pixels lit in either.
fn rms_difference(a: &[f32], b: &[f32]) -> f64 {
    let d: Vec<f64> = a.iter().zip(b).filter(|(x, y)| **x > 0.0 || **y > 0.0).map(|(x, y)| f64::from(x - y)).collect();
    (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt()
}

#[test]
fn horizon_bands_keep_the_scattered_light_and_cut_its_noise() {
    let direct = sum(&bennu(0, "off", false, 1));
    let (off, on): (Vec<_>, Vec<_>) =
        (1..=3).map(|seed| (bennu(16, "off", false, seed), bennu(16, "auto", true, seed))).unzip();
    let scattered = |imgs: &[Vec<f32>]| imgs.iter().map(|i| sum(i) - direct).collect::<Vec<f64>>();
    let (s_off, s_on) = (scattered(&off), scattered(&on));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (m_off, m_on) = (mean(&s_off), mean(&s_on));
    let spread = |v: &[f64], m: f64| v.iter().map(|x| (x - m).abs()).fold(0.0, f64::max) / m;
    eprintln!(
        "scattered light / direct: off {:.5} (seeds {:?}), on {:.5} (seeds {:?}); seed spread off {:.4}, on {:.4}",
        m_off / direct,
        s_off.iter().map(|x| x / direct).collect::<Vec<_>>(),
        m_on / direct,
        s_on.iter().map(|x| x / direct).collect::<Vec<_>>(),
        spread(&s_off, m_off),
        spread(&s_on, m_on)
    );
    assert!(m_off / direct > 0.003, "the view needs scattered light: {}", m_off / direct);
    // The same expectation: a band weight left out would scale the scattered light by the
    // inverse of the band's probability (several times), an optimistic horizon would lose the
    // light of the rays it wrongly leaves out.
    // Measured: 0.12 % apart, seed to seed 0.6 % (off) and 2.4 % (on) of the scattered light;
    // the bound is 5 %. That no ray above a horizon meets anything is tested ray by ray in
    // src/accel/horizon.rs.
    let rel = (m_on - m_off).abs() / m_off;
    assert!(rel < 0.05, "scattered light with bands {m_on}, without {m_off}: {rel}");
    // Less noise per pixel: the difference between two seeds' images.
    let (noise_off, noise_on) = (rms_difference(&off[0], &off[1]), rms_difference(&on[0], &on[1]));
    eprintln!("per-pixel seed-to-seed RMS: off {noise_off:.4e}, on {noise_on:.4e}");
    // Measured 0.64 (the direct light's own noise is in both).
    assert!(noise_on < 0.8 * noise_off, "bands {noise_on}, none {noise_off}");
}

#[test]
fn skipping_the_rays_above_the_horizons_changes_no_pixel() {
    // One frame of 128 x 128 x 32 samples is too few for `auto` to build them: `on` must.
    let ((off, rays_off), (on, rays_on)) = (traced(16, "off", false, 4), traced(16, "on", false, 4));
    assert!(sum(&off) > 0.0);
    let differ = off.iter().zip(&on).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
    assert_eq!(differ, 0, "{differ} pixels differ with the horizons' skips");
    // And they do skip: most bounce rays (a third of all rays) leave above the horizon.
    eprintln!("rays traced: horizons off {rays_off}, on {rays_on}");
    assert!((rays_on as f64) < 0.8 * rays_off as f64, "{rays_on} of {rays_off}");
}
