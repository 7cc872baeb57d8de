//! The renderer against cases with a known answer: a sphere's depth, normals, silhouette and
//! brightness profile, a Lambert plate's radiance, and a concave body's multiple scattering.
//! Each tolerance is tight enough that a wrong law, a missing cosine, a wrong frame or a
//! leaking ray fails it.

mod common;

use common::*;
use glam::{DMat3, DVec3};
use regolith::geometry::frames::AU_KM;
use regolith::render::Film;

const R: f64 = 1.0;
const D: f64 = 4.0;

/// A sphere of radius 1 km seen from `dist` km on -y with the same apparent size whatever
/// the distance, the Sun at 1 au at `phase_deg` from the camera direction (about +z).
fn sphere_at(
    dir: &std::path::Path,
    dist: f64,
    size: u32,
    spp: u32,
    phase_deg: f64,
    law: &str,
) -> regolith::sequence::Prepared {
    let ph = phase_deg.to_radians();
    let sun = DVec3::new(ph.sin(), -ph.cos(), 0.0) * AU_KM;
    let csv = write_csv(
        dir,
        "sphere.csv",
        &format!("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0,{},0,{},{},{}\n", -dist, sun.x, sun.y, sun.z),
    );
    // 34 deg across the image at 4 km; the same disk size at any distance.
    let half_width = (17f64.to_radians().tan()) * (R / D).asin().tan().recip() * (R / dist).asin().tan();
    prepared(&[
        "model.shape=\"sphere\"".into(),
        format!("model.radius_km={R}"),
        "model.subdivisions=8".into(),
        format!("trajectory.file=\"{}\"", csv.display()),
        format!("camera.width={size}"),
        format!("camera.height={size}"),
        format!("camera.fov_deg={}", 2.0 * half_width.atan().to_degrees()),
        format!("render.spp={spp}"),
        format!("photometry.law=\"{law}\""),
        "photometry.albedo=0.3".into(),
    ])
}

fn sphere(dir: &std::path::Path, size: u32, spp: u32, phase_deg: f64, law: &str) -> regolith::sequence::Prepared {
    sphere_at(dir, D, size, spp, phase_deg, law)
}

/// Camera-to-body rotation and camera centre of row 0.
fn frame_of(p: &regolith::sequence::Prepared) -> (DMat3, DVec3) {
    let pose = p.trajectory.rows[0].pose();
    (DMat3::from_quat(pose.body_from_cam()), pose.cam_body_km)
}

#[test]
fn sphere_depth_normals_silhouette_and_mask_match_the_analytic_sphere() {
    let dir = scratch("sphere-geometry");
    let p = sphere(&dir, 256, 1, 0.0, "lambert");
    let f = film(&p, 0);
    let k = p.intrinsics;
    let (body_from_cam, cam) = frame_of(&p);
    let (mut checked, mut worst_depth, mut worst_normal) = (0, 0.0f64, 0.0f64);
    let mut disagreements_far_from_limb = 0;
    let r_px = k.apparent_radius_px(R, D);
    for v in 0..k.height {
        for u in 0..k.width {
            let i = (v * k.width + u) as usize;
            let d_cam = k.ray_cam(u as f64, v as f64).normalize();
            let d = body_from_cam * d_cam;
            let analytic = ray_sphere(cam, d, R);
            let from_centre = ((u as f64 - k.cx).powi(2) + (v as f64 - k.cy).powi(2)).sqrt();
            if analytic.is_some() != (f.mask[i] == 1) && (from_centre - r_px).abs() > 1.0 {
                disagreements_far_from_limb += 1;
            }
            let (Some(t), 1) = (analytic, f.mask[i]) else { continue };
            let n = (cam + d * t) / R;
            let cos_e = -n.dot(d);
            if cos_e < 0.3 {
                continue;
            }
            checked += 1;
            worst_depth = worst_depth.max((f.depth_km[i] as f64 - t).abs() / t);
            let n_cam = body_from_cam.transpose() * n;
            let got = DVec3::from_array(f.normal_cam[i].map(|x| x as f64));
            worst_normal = worst_normal.max(got.angle_between(n_cam));
        }
    }
    assert!(checked > 30_000, "{checked} pixels checked");
    assert_eq!(disagreements_far_from_limb, 0, "mask and analytic sphere disagree away from the limb");
    assert!(worst_depth < 1e-5, "depth off by {worst_depth:e} (relative)");
    assert!(worst_normal < 1e-3, "normal off by {worst_normal:e} rad");
    // Sky carries NaN depth and zero normals.
    assert!(f.depth_km[0].is_nan() && f.normal_cam[0] == [0.0; 3] && f.mask[0] == 0);

    // Silhouette: the mask's area against the projected disk, and frames.csv's radius.
    let area = f.mask.iter().filter(|&&m| m == 1).count() as f64;
    let disk = std::f64::consts::PI * r_px * r_px;
    assert!((area / disk - 1.0).abs() < 0.005, "mask area {area} vs disk {disk:.1}");
    assert!(((area / std::f64::consts::PI).sqrt() - r_px).abs() < 0.25);
    let expected_px = k.fx * (R / D).asin().tan();
    assert!((r_px - expected_px).abs() < 0.25, "apparent radius {r_px} vs {expected_px}");
}

/// Mean over each pixel of `f(point, normal)` on the analytic sphere (0 off the disk), by
/// 8 x 8 supersampling: the exact counterpart of the renderer's box-filtered pixel.
fn analytic_pixels(p: &regolith::sequence::Prepared, f: impl Fn(DVec3, DVec3) -> f64) -> Vec<f64> {
    let k = p.intrinsics;
    let (body_from_cam, cam) = frame_of(p);
    let mut out = vec![0.0; (k.width * k.height) as usize];
    for v in 0..k.height {
        for u in 0..k.width {
            let mut sum = 0.0;
            for sy in 0..8 {
                for sx in 0..8 {
                    let (x, y) = (u as f64 - 0.5 + (sx as f64 + 0.5) / 8.0, v as f64 - 0.5 + (sy as f64 + 0.5) / 8.0);
                    let d = body_from_cam * k.ray_cam(x, y).normalize();
                    if let Some(t) = ray_sphere(cam, d, R) {
                        let pt = cam + d * t;
                        sum += f(pt, -d);
                    }
                }
            }
            out[(v * k.width + u) as usize] = sum / 64.0;
        }
    }
    out
}

/// Ring means (by distance from the disk centre, in tenths of the radius) of two images.
fn ring_means(p: &regolith::sequence::Prepared, a: &[f32], b: &[f64]) -> Vec<(f64, f64)> {
    let k = p.intrinsics;
    let pose = p.trajectory.rows[0].pose();
    let r_px = k.apparent_radius_px(R, pose.range_km());
    let mut sums = vec![(0.0, 0.0, 0usize); 10];
    for v in 0..k.height {
        for u in 0..k.width {
            let rho = ((u as f64 - k.cx).powi(2) + (v as f64 - k.cy).powi(2)).sqrt() / r_px;
            if rho >= 1.0 {
                continue;
            }
            let i = (v * k.width + u) as usize;
            let ring = &mut sums[(rho * 10.0) as usize];
            ring.0 += a[i] as f64;
            ring.1 += b[i];
            ring.2 += 1;
        }
    }
    sums.into_iter().map(|(x, y, n)| (x / n as f64, y / n as f64)).collect()
}

#[test]
fn lambert_sphere_follows_cos_i_at_phase_0_and_60() {
    let dir = scratch("lambert-sphere");
    for phase in [0.0f64, 60.0] {
        let p = sphere(&dir, 128, 128, phase, "lambert");
        let f = film(&p, 0);
        let sun = p.trajectory.rows[0].pose().sun_body_km.normalize();
        let e = p.scene.photometry.reflectance(1.0, 1.0, 1.0) as f64; // A/pi for Lambert
        let irradiance = 1361.0;
        let expect = analytic_pixels(&p, |pt, _| irradiance * e * (pt / R).dot(sun).max(0.0));
        if phase == 0.0 {
            for (ring, (got, want)) in ring_means(&p, &f.radiance, &expect).into_iter().enumerate() {
                assert!((got / want - 1.0).abs() < 0.01, "phase 0 ring {ring}: {got} vs {want}");
            }
        } else {
            // Bin pixels by the analytic cos(i) at their centre; compare bin means.
            let (body_from_cam, cam) = frame_of(&p);
            let k = p.intrinsics;
            let mut bins = vec![(0.0, 0.0, 0usize); 10];
            for v in 0..k.height {
                for u in 0..k.width {
                    let d = body_from_cam * k.ray_cam(u as f64, v as f64).normalize();
                    let Some(t) = ray_sphere(cam, d, R) else { continue };
                    let cos_i = ((cam + d * t) / R).dot(sun);
                    if cos_i < 0.1 {
                        continue;
                    }
                    let i = (v * k.width + u) as usize;
                    let b = &mut bins[((cos_i * 10.0) as usize).min(9)];
                    b.0 += f.radiance[i] as f64;
                    b.1 += expect[i];
                    b.2 += 1;
                }
            }
            for (bin, (got, want, n)) in bins.into_iter().enumerate().skip(1) {
                assert!(n > 20, "bin {bin} has {n} pixels");
                assert!((got / want - 1.0).abs() < 0.01, "phase 60 cos(i) bin {bin}: {got} vs {want}");
            }
        }
        // A/pi * F at the sub-solar point: the brightest pixel is within 1 % of it.
        let peak = f.radiance.iter().cloned().fold(0.0f32, f32::max) as f64;
        assert!((peak / (0.3 / std::f64::consts::PI * irradiance) - 1.0).abs() < 0.01, "peak {peak}");
    }
}

#[test]
fn lommel_seeliger_sphere_is_flat_at_phase_0() {
    // From 1000 km the direction to the camera is within 0.06 deg of the Sun's everywhere on
    // the disk: zero phase at every point, not only at the centre.
    let dir = scratch("ls-sphere");
    let p = sphere_at(&dir, 1000.0, 128, 128, 0.0, "lommel-seeliger");
    let f = film(&p, 0);
    // r = A mu0 / (mu0 + mu) = A / 2 everywhere at zero phase: radiance 1361 * 0.3 / 2.
    let flat = 1361.0 * 0.3 / 2.0;
    let coverage = analytic_pixels(&p, |_, _| 1.0);
    let expect: Vec<f64> = coverage.iter().map(|c| c * flat).collect();
    for (ring, (got, want)) in ring_means(&p, &f.radiance, &expect).into_iter().enumerate() {
        assert!((got / want - 1.0).abs() < 0.01, "ring {ring}: {got} vs {want}");
    }
    let k = p.intrinsics;
    let centre = f.radiance[(k.height / 2 * k.width + k.width / 2) as usize] as f64;
    assert!((centre / flat - 1.0).abs() < 0.01, "{centre} vs {flat}");
}

#[test]
fn a_lambert_plate_facing_the_sun_at_1_au_has_radiance_a_f_over_pi() {
    let dir = scratch("plate");
    let csv = write_csv(&dir, "plate.csv", &format!("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0,0,1,0,0,{AU_KM}\n"));
    let albedo = 0.5;
    let p = prepared(&[
        "model.shape=\"square\"".into(),
        "model.radius_km=10".into(),
        format!("trajectory.file=\"{}\"", csv.display()),
        "camera.width=32".into(),
        "camera.height=32".into(),
        "camera.fov_deg=20".into(),
        "render.spp=16".into(),
        format!("photometry.albedo={albedo}"),
    ]);
    let f = film(&p, 0);
    assert!(f.mask.iter().all(|&m| m == 1));
    let expect = albedo * 1361.0 / std::f64::consts::PI;
    let mean = f.radiance.iter().map(|&x| x as f64).sum::<f64>() / f.radiance.len() as f64;
    assert!((mean / expect - 1.0).abs() < 0.01, "{mean} vs {expect}");
    // Every pixel, not just the mean (no noise source on a flat lit plate but the disk).
    assert!(f.radiance.iter().all(|&x| (x as f64 / expect - 1.0).abs() < 0.01));
    // Depth along the boresight is the 1 km height; off axis it grows as 1/cos.
    let k = p.intrinsics;
    let c = f.depth_km[(16 * 32 + 16) as usize] as f64;
    let ray = k.ray_cam(16.0, 16.0);
    assert!((c - ray.length()).abs() < 1e-5, "{c}");
}

#[test]
fn concave_67p_default_bounces_agree_with_a_deep_reference() {
    let dir = scratch("67p-bounces");
    let model = shipped_model("67p.ply");
    let csv = write_csv(
        &dir,
        "t.csv",
        &format!("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0,-10.5,2,{},{},{}\n", 0.5 * AU_KM, -0.8 * AU_KM, 0.2 * AU_KM),
    );
    let image = |bounces: u32| {
        let p = prepared(&[
            "photometry.albedo=0.5".into(),
            format!("model.file=\"{}\"", model.display()),
            format!("trajectory.file=\"{}\"", csv.display()),
            "camera.width=96".into(),
            "camera.height=96".into(),
            "render.spp=64".into(),
            format!("render.max_bounces={bounces}"),
        ]);
        film(&p, 0).radiance
    };
    let sum = |img: &[f32]| img.iter().map(|&x| x as f64).sum::<f64>();
    let default_bounces = regolith::scenario::Scenario::default().render.max_bounces;
    let (direct, one, default, deep) = (image(0), image(1), image(default_bounces), image(1024));
    let indirect = (sum(&deep) - sum(&direct)) / sum(&deep);
    eprintln!(
        "67P mean radiance sums: direct {}, one bounce {}, default {}, deep {}",
        sum(&direct),
        sum(&one),
        sum(&default),
        sum(&deep)
    );
    assert!(indirect > 0.02, "multiple scattering should matter on 67P: {indirect}");
    assert!((sum(&deep) - sum(&one)) / sum(&deep) > 0.001, "bounces beyond the first should matter at albedo 0.5");
    // No path of this view lives past 16 bounces: the default image is the deep one, bit for
    // bit (a closed cavity is another matter: tests/interreflection.rs).
    let differing = default.iter().zip(&deep).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
    assert_eq!(differing, 0, "{differing} pixels differ between {default_bounces} and 1024 bounces");
}

#[test]
fn per_pixel_culling_finds_exactly_the_hits_of_a_full_traversal() {
    // 67P: concave, self-shadowing, with a limb and a terminator; the camera close enough that
    // pixels see several facets. Culling changes which triangles are tested, never the answer.
    culling_changes_nothing("culling", &[], 0);
}

#[test]
fn per_pixel_culling_finds_exactly_the_boulder_hits_of_a_full_traversal() {
    // The rocky family on 67P: refined craters and 60,000 boulders, so that pixels gather
    // boulder placements and boulders cast shadows (all of the recipe: a resolution far over the
    // model's 34 m facets, which would cut its large craters and boulders).
    let sets = ["body.family=\"rocky\"", "body.boulders.small.count=[60000,60000]", "body.model_resolution_m=1e5"]
        .map(String::from);
    culling_changes_nothing("culling-boulders", &sets, 500);
}

/// Renders a close view of 67P with per-pixel culling on and off and compares the films;
/// `boulder_pixels`: how many class-2 pixels the view must show at least.
fn culling_changes_nothing(name: &str, extra: &[String], boulder_pixels: usize) {
    let dir = scratch(name);
    let model = shipped_model("67p.ply");
    let csv = write_csv(
        &dir,
        "t.csv",
        &format!(
            "cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n1.0,-6.0,1.5,{},{},{}\n",
            0.7 * AU_KM,
            -0.3 * AU_KM,
            0.65 * AU_KM
        ),
    );
    // 80 x 60 px holds fewer than a sixteenth as many pixels as the body has faces, so pixels
    // gather by walking the tree (16 spp: in 2 x 2 blocks, 64 spp: one at a time,
    // render::block_side); 192 x 144 px bins the faces per frame (and, without boulders, the
    // shadow rays use the Sun grid).
    for (spp, width, height) in [(16, 80, 60), (64, 80, 60), (16, 192, 144), (64, 192, 144)] {
        let render = |culling: bool| {
            let mut sets = vec![
                format!("model.file=\"{}\"", model.display()),
                format!("trajectory.file=\"{}\"", csv.display()),
                format!("camera.width={width}"),
                format!("camera.height={height}"),
                format!("render.spp={spp}"),
                format!("render.pixel_culling={culling}"),
            ];
            sets.extend_from_slice(extra);
            film(&prepared(&sets), 0)
        };
        let px = width * height;
        compare_films(
            &format!("{name} at {width} x {height}, {spp} spp"),
            &render(true),
            &render(false),
            boulder_pixels * px / 19_200,
            width,
        );
    }
}

fn compare_films(name: &str, on: &Film, off: &Film, boulder_pixels: usize, width: usize) {
    // The pixel-centre truth takes the same accelerators as the samples: the same answers.
    assert_eq!(on.mask, off.mask);
    assert_eq!(on.shadow, off.shadow, "{name}: shadow truth");
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&on.depth_km), bits(&off.depth_km), "{name}: depth truth");
    assert_eq!(bits(&on.albedo), bits(&off.albedo), "{name}: albedo truth");
    assert!(on.normal_cam == off.normal_cam, "{name}: normal truth");
    let px = on.mask.len();
    let lit = off.radiance.iter().filter(|&&l| l > 0.0).count();
    let shadowed = off.mask.iter().zip(&off.radiance).filter(|&(&m, &l)| m == 1 && l == 0.0).count();
    let boulders = off.mask.iter().filter(|&&m| m == 2).count();
    assert!(
        lit > px * 3 / 20 && shadowed > px / 200,
        "the view needs lit and shadowed body: {lit} lit, {shadowed} dark"
    );
    assert!(boulders >= boulder_pixels, "{boulders} boulder pixels, wanted {boulder_pixels}");
    // The same hits, the same shadows, the same samples: the same image, bit for bit.
    let differing = on.radiance.iter().zip(&off.radiance).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
    eprintln!("{name}: {lit} lit, {shadowed} shadowed body pixels, {boulders} boulder pixels, {differing} differ");
    for (i, (a, b)) in on.radiance.iter().zip(&off.radiance).enumerate().filter(|(_, (a, b))| a != b).take(10) {
        eprintln!("  pixel ({}, {}) class {}: culled {a}, full {b}", i % width, i / width, off.mask[i]);
    }
    assert_eq!(differing, 0, "{differing} pixels differ");
}

#[test]
fn limb_truth_lies_on_the_analytic_circle_of_a_sphere() {
    let dir = scratch("limb");
    let p = sphere(&dir, 128, 1, 60.0, "lambert");
    let view = regolith::sequence::view(&p, 0);
    let outlines = regolith::render::limb::outlines(&p.scene, &view);
    assert_eq!(outlines.len(), 1, "one closed outline");
    let k = p.intrinsics;
    let r = k.apparent_radius_px(R, D);
    let limb = &outlines[0];
    assert!(limb.len() as f64 > 5.0 * r, "{} points for radius {r}", limb.len());
    let worst = limb.iter().map(|q| ((q.u - k.cx).hypot(q.v - k.cy) - r).abs()).fold(0.0, f64::max);
    eprintln!("limb: {} points, worst distance from the analytic circle {worst:.2e} px", limb.len());
    assert!(worst < 0.05, "limb off the circle by {worst} px");
    // Sun at +x_body, 60 deg from the camera direction: the image's right half is lit (x_body
    // is +u), and lit points are exactly those on the Sun's side of the terminator plane.
    let (body_from_cam, cam) = frame_of(&p);
    let sun = p.trajectory.rows[0].pose().sun_body_km.normalize();
    let mut checked = 0;
    for q in limb {
        let d = body_from_cam * k.ray_cam(q.u, q.v).normalize();
        // The limb point on the sphere: closest approach of the ray to the centre.
        let point = cam + d * (-cam.dot(d));
        let facing = point.normalize().dot(sun);
        if facing.abs() > 0.05 {
            checked += 1;
            assert_eq!(q.lit, facing > 0.0, "at ({}, {}) facing {facing}", q.u, q.v);
        }
        assert!(!q.border);
    }
    assert!(checked > limb.len() / 2);
    // Consecutive points are about a pixel apart and the outline closes.
    for w in limb.windows(2).chain(std::iter::once(&[limb[limb.len() - 1], limb[0]][..])) {
        let step = (w[1].u - w[0].u).hypot(w[1].v - w[0].v);
        assert!(step < 1.5, "gap of {step} px");
    }
}
