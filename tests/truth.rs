//! Vision-navigation truth against analytic answers: the optical flow of a sphere under a
//! translating camera (and a turning body) against the reprojection of the analytic sphere,
//! occlusion at its limb and at the image border, and the features of a sphere (visibility
//! and lighting where the analytic sphere decides them).

mod common;

use common::*;
use glam::{DMat3, DQuat, DVec3};
use regolith::geometry::frames::{AU_KM, FramePose, look_at_cam_from_w};
use regolith::sequence::Prepared;
use regolith::truth::features::{FeatureKind, FrameGeometry, frame_features};
use regolith::truth::flow;

const R: f64 = 1.0;

/// A sphere of radius 1 km (subdivision 8: chord sag ~2e-6 km), 128 x 128 px, 40 deg.
fn sphere(extra: &[&str]) -> Prepared {
    let mut sets = vec![
        "model.shape=\"sphere\"".to_string(),
        format!("model.radius_km={R}"),
        "model.subdivisions=8".into(),
        "camera.width=128".into(),
        "camera.height=128".into(),
        "camera.fov_deg=40".into(),
    ];
    sets.extend(extra.iter().map(|s| s.to_string()));
    prepared(&sets)
}

/// A camera at `cam_w` (km, W) with the attitude `cam_from_w`, the body turned by
/// `body_from_w`, the Sun along +x.
fn pose(cam_w: DVec3, cam_from_w: DQuat, body_from_w: DQuat) -> FramePose {
    FramePose::from_w(cam_w, DVec3::new(AU_KM, 0.2 * AU_KM, 0.1 * AU_KM), Some(cam_from_w), Some(body_from_w))
}

/// What the analytic sphere says of one pixel centre of `from` seen again from `to`.
struct Analytic {
    /// Its image position in `to`, None when hidden there or off the image.
    seen: Option<(f64, f64)>,
    /// Cosine of the emission angle in `to`, and px from the image border there: how far the
    /// decision is from flipping.
    cos_e: f64,
    border: f64,
    /// The smaller cosine of the emission angles in both frames.
    grazing: f64,
}

/// The analytic sphere at pixel centre (x, y) of `from`; None off the sphere.
fn analytic(p: &Prepared, from: &FramePose, to: &FramePose, x: f64, y: f64) -> Option<Analytic> {
    let k = &p.intrinsics;
    let d = (DMat3::from_quat(from.body_from_cam()) * k.ray_cam(x, y)).normalize();
    let t = ray_sphere(from.cam_body_km, d, R)?;
    let pt = from.cam_body_km + d * t;
    let (u, v) = k.project(to.to_cam(pt)).unwrap_or((f64::NAN, f64::NAN));
    let to_cam = to.cam_body_km - pt;
    let cos_e = (pt / R).dot(to_cam) / to_cam.length();
    let border = (u + 0.5).min(v + 0.5).min(k.width as f64 - 0.5 - u).min(k.height as f64 - 0.5 - v);
    let seen = (cos_e > 0.0 && border > 0.0).then_some((u, v));
    Some(Analytic { seen, cos_e, border, grazing: cos_e.min(-(pt / R).dot(d)) })
}

/// Below this cosine of the emission angle (in either frame) the mesh's chord sag (~2e-6 km),
/// stretched by 1 / cos e along the line of sight, is no longer far below 1e-3 px.
const GRAZING: f64 = 0.05;

/// Compares flow/ of `from` -> `to` with the analytic sphere; returns (valid px checked,
/// hidden at the limb, out of view) and asserts the figures.
fn check_flow(p: &Prepared, from: &FramePose, to: &FramePose) -> (usize, usize, usize) {
    let k = &p.intrinsics;
    let points = flow::surface_points(&p.scene, k, from);
    let f = flow::flow_to(&p.scene, k, &points, to);
    let (mut valid, mut limb, mut border_out, mut worst, mut worst_grazing) = (0, 0, 0, 0.0f64, 0.0f64);
    let mut wrong = Vec::new();
    for y in 0..k.height {
        for x in 0..k.width {
            let i = (y * k.width + x) as usize;
            let [du, dv, ok] = f[i];
            assert!(ok == 0.0 || ok == 1.0);
            assert_eq!(ok == 0.0, du.is_nan() && dv.is_nan(), "NaN exactly where invalid");
            let Some(Analytic { seen, cos_e, border, grazing }) = analytic(p, from, to, x as f64, y as f64) else {
                // Off the analytic sphere: the mesh may still catch the pixel right at the limb.
                assert!(points[i].is_none() || ok == 0.0 || near_limb(p, from, x, y), "({x}, {y}) off the sphere");
                continue;
            };
            if points[i].is_none() {
                assert!(near_limb(p, from, x, y), "({x}, {y}): the mesh misses a sphere pixel");
                continue;
            }
            match seen {
                Some((u, v)) if ok == 1.0 => {
                    valid += 1;
                    let e = (((x as f64 + du as f64) - u).powi(2) + ((y as f64 + dv as f64) - v).powi(2)).sqrt();
                    if grazing > GRAZING {
                        worst = worst.max(e);
                    } else {
                        worst_grazing = worst_grazing.max(e);
                    }
                }
                None if ok == 0.0 => {
                    if cos_e <= 0.0 {
                        limb += 1
                    } else {
                        border_out += 1
                    }
                }
                // Disagreement: only where the analytic decision is within a hair of flipping.
                _ if cos_e.abs() < 0.01 || border.abs() < 1e-6 => {}
                _ => wrong.push((x, y, cos_e, border, ok)),
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "{} pixels flagged against the analytic sphere: {:?}",
        wrong.len(),
        &wrong[..wrong.len().min(5)]
    );
    assert!(worst < 1e-3, "flow off the analytic reprojection by {worst:e} px");
    assert!(worst_grazing < 0.008, "flow off the analytic reprojection by {worst_grazing:e} px at grazing view");
    eprintln!(
        "flow: {valid} valid px within {worst:.2e} px of the analytic sphere ({worst_grazing:.2e} px where cos e < {GRAZING}); {limb} hidden at the limb, {border_out} out of view"
    );
    (valid, limb, border_out)
}

/// Whether pixel centre (x, y) is within 0.05 px of the analytic limb of `from`.
fn near_limb(p: &Prepared, from: &FramePose, x: u32, y: u32) -> bool {
    let k = &p.intrinsics;
    let d = (DMat3::from_quat(from.body_from_cam()) * k.ray_cam(x as f64, y as f64)).normalize();
    let c = from.cam_body_km;
    let miss = (c - d * c.dot(d)).length() - R; // distance of the ray from the sphere, km
    miss.abs() < 0.05 * c.length() / k.fx
}

#[test]
fn flow_of_a_sphere_under_a_translating_camera_is_the_analytic_reprojection() {
    let p = sphere(&[]);
    let cam0 = DVec3::new(0.0, -4.0, 0.0);
    let q = look_at_cam_from_w(cam0);
    let still = DQuat::IDENTITY;
    let from = pose(cam0, q, still);
    // Sideways and a little closer: the leading limb hides points, nothing leaves the image.
    let to = pose(DVec3::new(0.25, -3.8, 0.1), q, still);
    let (valid, limb, out) = check_flow(&p, &from, &to);
    assert!(valid > 5000 && limb > 10 && out == 0, "{valid} {limb} {out}");
    // Backwards (the flow_back direction): the other limb hides points.
    let (valid, limb, _) = check_flow(&p, &to, &from);
    assert!(valid > 5000 && limb > 3, "{valid} {limb}");
    // Moving on while turning 12 deg about the image's y axis: the sphere runs off the border.
    let turned = DQuat::from_rotation_y(12f64.to_radians()) * q;
    let to = pose(DVec3::new(-0.2, -3.9, 0.0), turned, still);
    let (valid, limb, out) = check_flow(&p, &from, &to);
    assert!(valid > 2000 && limb > 5 && out > 300, "{valid} {limb} {out}");
    let (valid, _, _) = check_flow(&p, &to, &from);
    assert!(valid > 2000, "{valid}");
}

#[test]
fn flow_follows_the_body_when_it_turns_between_rows() {
    // The camera turns with a fixed position while the body spins 6 deg about a tilted axis:
    // every surface point moves with the body (body-frame points, W-frame camera).
    let p = sphere(&[]);
    let cam0 = DVec3::new(0.3, -4.0, 0.5);
    let q0 = look_at_cam_from_w(cam0);
    let q1 = DQuat::from_rotation_z(2f64.to_radians()) * q0;
    let axis = DVec3::new(0.2, 0.1, 1.0).normalize();
    let from = pose(cam0, q0, DQuat::from_axis_angle(axis, 0.3));
    let to = pose(cam0, q1, DQuat::from_axis_angle(axis, 0.3 + 6f64.to_radians()));
    let (valid, limb, _) = check_flow(&p, &from, &to);
    assert!(valid > 5000 && limb > 10, "{valid} {limb}");
}

#[test]
fn flow_with_a_distorting_lens_lands_where_the_lens_projects() {
    let p = sphere(&["optics.distortion=[-0.2, 0.05, 0.001, -0.0005, 0.0]"]);
    assert!(p.intrinsics.distorts());
    let cam0 = DVec3::new(0.0, -4.0, 0.0);
    let q = look_at_cam_from_w(cam0);
    let from = pose(cam0, q, DQuat::IDENTITY);
    let to = pose(DVec3::new(0.2, -3.9, -0.15), q, DQuat::IDENTITY);
    let (valid, limb, _) = check_flow(&p, &from, &to);
    assert!(valid > 5000 && limb > 5, "{valid} {limb}");
}

#[test]
fn landmarks_on_a_sphere_are_seen_and_lit_where_the_sphere_says() {
    let p = sphere(&["truth.landmarks=3000"]);
    assert_eq!(p.landmarks.len(), 3000);
    let cam = DVec3::new(0.0, -4.0, 0.0);
    let pose = pose(cam, look_at_cam_from_w(cam), DQuat::IDENTITY);
    let sun = p.scenario.sun.disk(pose.sun_body_km);
    let g = FrameGeometry { scene: &p.scene, intrinsics: &p.intrinsics, pose: &pose, sun: &sun };
    let rows = frame_features(&g, &[], &[], &p.landmarks, 0.0);
    assert_eq!(rows.len(), 3000);
    let (mut seen, mut lit) = (0, 0);
    for (r, l) in rows.iter().zip(&p.landmarks) {
        assert_eq!((r.kind, r.id), (FeatureKind::Landmark, l.id));
        let (u, v) = p.intrinsics.project(pose.to_cam(l.position)).unwrap();
        assert!((r.u - u).abs() < 1e-9 && (r.v - v).abs() < 1e-9);
        assert!((r.range_km - (l.position - cam).length()).abs() < 1e-12);
        // The sphere: seen iff it faces the camera, lit iff it faces the Sun (no cast
        // shadows on a convex body), away from the grazing band.
        let n = l.position.normalize();
        let cos_e = n.dot((cam - l.position).normalize());
        let cos_i = n.dot((pose.sun_body_km - l.position).normalize());
        if cos_e.abs() > 0.01 {
            assert_eq!(r.visible, cos_e > 0.0, "landmark {}: cos e {cos_e}", l.id);
        }
        if cos_i.abs() > 0.01 {
            assert_eq!(r.lit_fraction, if cos_i > 0.0 { 1.0 } else { 0.0 }, "landmark {}: cos i {cos_i}", l.id);
        }
        assert!((r.emission_deg - cos_e.clamp(-1.0, 1.0).acos().to_degrees()).abs() < 0.5);
        assert!((r.incidence_deg - cos_i.clamp(-1.0, 1.0).acos().to_degrees()).abs() < 0.5);
        seen += r.visible as usize;
        lit += (r.lit_fraction > 0.5) as usize;
    }
    // A quarter of the sphere's area faces a camera 4 radii away (cap of 1 - 1/4 over 2), and
    // about half faces the Sun.
    assert!((seen as f64 / 3000.0 - 0.375).abs() < 0.04, "{seen}");
    assert!((lit as f64 / 3000.0 - 0.5).abs() < 0.04, "{lit}");
    // px_min leaves the small ones out: maplets here are 65 m, 2.3 (far side) to 3.8 px across.
    let few = frame_features(&g, &[], &[], &p.landmarks, 3.0);
    assert!(few.len() > 500 && few.len() < 2500 && few.iter().all(|r| r.diameter_px >= 3.0), "{}", few.len());
}
