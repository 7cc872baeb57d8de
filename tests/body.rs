//! The procedural body: subdivision, craters and boulders as geometry, catalogues that match
//! the geometry, determinism, and bad settings.

mod common;

use common::*;
use glam::{DVec3, Vec3, Vec3A};
use regolith::geometry::frames::AU_KM;

/// A camera row looking at the body from `range` km on -y, Sun at 1 au at 30 deg.
fn one_row(dir: &std::path::Path, range: f64) -> String {
    let sun = DVec3::new(0.5, -0.866, 0.0) * AU_KM;
    let csv = write_csv(
        dir,
        "t.csv",
        &format!("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0,{},0,{},{},{}\n", -range, sun.x, sun.y, sun.z),
    );
    csv.display().to_string()
}

#[test]
fn two_loop_levels_on_itokawa_768_keep_it_closed_and_its_volume() {
    let dir = scratch("subdivide");
    let plain = prepared(&[
        format!("model.file=\"{}\"", shipped_model("itokawa_768.obj").display()),
        format!("trajectory.file=\"{}\"", one_row(&dir, 2.0)),
    ]);
    let sub = prepared(&[
        format!("model.file=\"{}\"", shipped_model("itokawa_768.obj").display()),
        format!("trajectory.file=\"{}\"", one_row(&dir, 2.0)),
        "body.subdivision_levels=2".into(),
    ]);
    assert_eq!(plain.scene.body.face_count(), 768);
    assert_eq!(sub.scene.body.face_count(), 768 * 16);
    assert_eq!(sub.body.subdivision_levels, 2);
    assert!(sub.scene.body.is_closed());
    let (v0, v1) = (plain.scene.body.signed_volume(), sub.scene.body.signed_volume());
    assert!((v1 / v0 - 1.0).abs() < 0.05, "volume {v0} -> {v1}");
    // A model over the threshold is left alone.
    let bennu = prepared(&[
        format!("model.file=\"{}\"", shipped_model("bennu.ply").display()),
        format!("trajectory.file=\"{}\"", one_row(&dir, 2.0)),
        "body.subdivision_levels=2".into(),
    ]);
    assert_eq!(bennu.scene.body.face_count(), 196_608);
}

/// Rocky Bennu with fewer small boulders (the test stays fast), 1 km away. The model's
/// resolution is set far above its 3 m facets, so the PoliMi recipe's craters and boulders
/// all stay (these tests hold their geometry; tests/families.rs the cut at the resolution).
fn rocky_bennu(dir: &std::path::Path, extra: &[&str]) -> regolith::sequence::Prepared {
    let mut sets = vec![
        format!("model.file=\"{}\"", shipped_model("bennu.ply").display()),
        format!("trajectory.file=\"{}\"", one_row(dir, 1.0)),
        "body.family=\"rocky\"".into(),
        "body.model_resolution_m=1e5".into(),
        "body.boulders.small.count=[20000, 20000]".into(),
        "camera.width=256".into(),
        "camera.height=256".into(),
        "render.spp=4".into(),
    ];
    sets.extend(extra.iter().map(|s| s.to_string()));
    prepared(&sets)
}

#[test]
fn every_boulder_sits_on_the_surface_and_large_ones_show_as_class_2() {
    let dir = scratch("boulders");
    let p = rocky_bennu(&dir, &[]);
    let large: Vec<_> = p.boulders.iter().filter(|b| b.class.name() == "large").collect();
    assert!(!large.is_empty() && large.len() <= 8, "{} large", large.len());
    assert_eq!(p.boulders.iter().filter(|b| b.class.name() == "medium").count(), 800);
    let body = &p.scene.accel.body;
    let mut off = Vec::new();
    let mut floating = Vec::new();
    for b in &p.boulders {
        // The catalogued base is on the surface: straight down from above it, the body
        // surface is within a tenth of the boulder's size of it.
        let from = b.base + b.up * (2.0 * b.size_km);
        let hit = body.intersect(Vec3A::from(from), Vec3A::from(-b.up), 0.0, 4.0 * b.size_km).expect("surface below");
        let gap = (hit.tri.t - 2.0 * b.size_km).abs();
        if gap >= 0.1 * b.size_km {
            off.push((b.id, gap / b.size_km, b.class.name()));
        }
        // It does not float: its lowest point is inside the body.
        let proto = &p.prototypes[b.prototype as usize];
        let lowest = proto
            .positions
            .iter()
            .map(|&v| b.rotation * (v * b.size_km) + b.translation)
            .min_by(|x, y| x.dot(b.up).total_cmp(&y.dot(b.up)))
            .unwrap();
        if !p.scene.contains(lowest.as_dvec3()) {
            floating.push((b.id, b.class.name()));
        }
    }
    assert!(
        floating.is_empty(),
        "{} of {} boulders float: {:?}",
        floating.len(),
        p.boulders.len(),
        &floating[..floating.len().min(10)]
    );
    assert!(
        off.is_empty(),
        "{} of {} boulders off the surface: {:?}",
        off.len(),
        p.boulders.len(),
        &off[..off.len().min(10)]
    );
    // Large boulders facing the camera: the pixel at the projection of the middle of their
    // upper half is a boulder pixel in the mask.
    let f = film(&p, 0);
    let pose = p.trajectory.rows[0].pose();
    let k = p.intrinsics;
    let mut seen = 0;
    for b in &large {
        let proto = &p.prototypes[b.prototype as usize];
        let hi = proto.positions.iter().map(|&v| (b.rotation * v).dot(b.up)).fold(f32::MIN, f32::max);
        let point = b.translation + b.up * (0.5 * hi * b.size_km);
        let to_cam = (pose.cam_body_km - point.as_dvec3()).normalize();
        if to_cam.dot(b.up.as_dvec3()) < 0.5 {
            continue;
        }
        // Only if nothing else (a neighbouring boulder, the body) is in the way.
        let o = Vec3A::from(point + to_cam.as_vec3() * (0.6 * b.size_km));
        if p.scene.occluded(o, Vec3A::from(to_cam.as_vec3()), 0.0, f32::INFINITY) {
            continue;
        }
        let Some((u, v)) = k.project(pose.to_cam(point.as_dvec3())) else { continue };
        let (u, v) = (u.round() as i64, v.round() as i64);
        if u < 0 || v < 0 || u >= k.width as i64 || v >= k.height as i64 {
            continue;
        }
        assert_eq!(f.mask[(v as u32 * k.width + u as u32) as usize], 2, "large boulder {} at ({u}, {v})", b.id);
        seen += 1;
    }
    assert!(f.mask.iter().filter(|&&m| m == 2).count() > 100, "boulder pixels in the mask");
    eprintln!("{} large boulders, {seen} checked in the mask", large.len());
}

#[test]
fn at_a_crater_centre_the_surface_lies_below_its_surroundings_by_the_catalogued_depth() {
    let dir = scratch("craters");
    // The reference surface is the same body without craters (same seed: same model, same
    // relief); boulders are left out so that rays meet the ground.
    let common = [
        "body.boulders.small.count=[0, 0]",
        "body.boulders.medium.count=[0, 0]",
        "body.boulders.large.count=[0, 0]",
        "body.craters.large.count=12",
        "body.craters.small.count=200",
        "body.craters.small.diameter=[0.04, 0.07]",
    ];
    let with = rocky_bennu(&dir, &common);
    let mut without_args = common.to_vec();
    without_args.extend(["body.craters.large.count=0", "body.craters.small.count=0"]);
    let without = rocky_bennu(&dir, &without_args);
    let height = |p: &regolith::sequence::Prepared, at: Vec3, n: Vec3, lift: f32| {
        p.scene
            .accel
            .body
            .intersect(Vec3A::from(at + n * lift), Vec3A::from(-n), 0.0, 2.0 * lift)
            .map(|h| lift - h.tri.t)
    };
    let craters = &with.craters;
    let pixel_km = 0.71 / with.intrinsics.fx as f32; // closest range 1 km - 0.29 km radius
    let mut checked = [0usize; 2];
    for c in craters {
        // Alone: no other crater changes the surface at this one's centre by more than 2 % of
        // its depth (a small crater's distant ejecta may).
        if craters.iter().any(|o| o.id != c.id && o.height(c.centre).abs() > 0.02 * c.depth_km) {
            continue;
        }
        let large = c.population == "large";
        if !large && c.diameter_km < 6.0 * pixel_km {
            continue; // below refine.crater_min_px at the closest range: the mesh need not carry it
        }
        let lift = 2.0 * c.diameter_km;
        let (Some(floor), Some(reference)) =
            (height(&with, c.centre, c.normal, lift), height(&without, c.centre, c.normal, lift))
        else {
            continue;
        };
        let depth = (reference - floor) as f64;
        // The mesh carries the bowl with 8 edges per diameter: the floor between vertices sits
        // a few % above the parabola's bottom.
        let tol = if large { 0.05 } else { 0.12 };
        assert!(
            (depth / c.depth_km as f64 - 1.0).abs() < tol,
            "{} crater {} (D {:.4} km): measured depth {depth:.5} km, catalogued {:.5}",
            c.population,
            c.id,
            c.diameter_km,
            c.depth_km
        );
        checked[large as usize] += 1;
    }
    eprintln!("craters checked: {} small, {} large", checked[0], checked[1]);
    assert!(checked[1] >= 3 && checked[0] >= 10, "too few isolated craters checked: {checked:?}");
}

#[test]
fn the_same_seed_gives_the_same_body_and_another_seed_another() {
    let root = scratch("body-determinism");
    let run = |name: &str, seed: &str| {
        let out = root.join(name);
        let o = regolith(&[
            "body",
            "--model",
            shipped_model("itokawa_12k.obj").to_str().unwrap(),
            "--family",
            "rocky",
            "--seed",
            seed,
            "--set",
            "body.boulders.small.count=[5000, 5000]",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "trajectory.radius_km=1.5",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        out
    };
    let (a, b, c) = (run("a", "3"), run("b", "3"), run("c", "4"));
    for f in ["body.ply", "craters.csv", "boulders.csv", "prototypes/07.ply", "body.json"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs for the same seed"
        );
    }
    for f in ["body.ply", "craters.csv", "boulders.csv"] {
        assert_ne!(std::fs::read(a.join(f)).unwrap(), std::fs::read(c.join(f)).unwrap(), "{f} same for another seed");
    }
    // The PLY reads back with as many faces as the manifest says, and the catalogues parse.
    let (mesh, _) = regolith::geometry::load::load_mesh(&a.join("body.ply")).unwrap();
    let info: serde_json::Value = serde_json::from_slice(&std::fs::read(a.join("body.json")).unwrap()).unwrap();
    assert_eq!(mesh.face_count() as u64, info["body"]["faces"].as_u64().unwrap());
    let boulders = std::fs::read_to_string(a.join("boulders.csv")).unwrap();
    assert!(boulders.starts_with("id,x,y,z,size_km,class,prototype,q_w,q_x,q_y,q_z"));
    assert_eq!(boulders.lines().count() as u64 - 1, info["body"]["boulders"].as_u64().unwrap());
}

#[test]
fn bad_body_settings_exit_2_with_the_key() {
    let root = scratch("body-bad");
    let out = root.join("out");
    for (args, needle) in [
        (vec!["--set", "body.boulders.small.count=[-1, 5]"], "body.boulders.small.count"),
        (vec!["--set", "body.craters.small.slope=9"], "body.craters.small.slope"),
        (vec!["--set", "body.family=asteroid"], "asteroid"),
        (vec!["--set", "body.boulders.distribution=uniform"], "body.boulders.distribution"),
        (vec!["--set", "body.boulders.power_law_slope=0"], "body.boulders.power_law_slope"),
    ] {
        let mut a = vec!["body", "--out", out.to_str().unwrap()];
        a.extend(args.iter());
        let o = regolith(&a);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!out.exists());
    }
    let o = regolith(&["render", "--family", "asteroid", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn coarse_rocks_cover_the_image_as_full_ones_do() {
    // Small boulders take the 80-face version of their rock; they must look the same: the
    // same boulder pixels in the mask, not just as many.
    let dir = scratch("boulder-detail");
    let pixels = |p: &regolith::sequence::Prepared| -> Vec<bool> { film(p, 0).mask.iter().map(|&m| m == 2).collect() };
    let full = rocky_bennu(&dir, &["body.boulders.coarse_below_px=0", "camera.width=512", "camera.height=512"]);
    let lod = rocky_bennu(&dir, &["camera.width=512", "camera.height=512"]);
    let coarse = lod.boulders.iter().filter(|b| b.prototype >= 50).count();
    assert!(coarse > 15_000, "{coarse} coarse boulders");
    assert!(full.boulders.iter().all(|b| b.prototype < 50));
    for (a, b) in full.boulders.iter().zip(&lod.boulders) {
        assert_eq!((a.translation, a.rotation, a.size_km), (b.translation, b.rotation, b.size_km));
    }
    let (a, b) = (pixels(&full), pixels(&lod));
    let count = |v: &[bool]| v.iter().filter(|&&x| x).count();
    let union = a.iter().zip(&b).filter(|(x, y)| **x || **y).count();
    let differ = a.iter().zip(&b).filter(|(x, y)| x != y).count();
    let (n_full, n_lod) = (count(&a), count(&b));
    let share = differ as f64 / union as f64;
    eprintln!(
        "boulder pixels: {n_full} full detail, {n_lod} with {coarse} coarse rocks; {differ} of the {union} in either differ ({:.2} %)",
        100.0 * share
    );
    assert!(n_full > 1500, "{n_full} boulder pixels");
    assert!((n_lod as f64 / n_full as f64 - 1.0).abs() < 0.015, "{n_full} -> {n_lod} boulder pixels");
    assert!(share < SAME_PIXELS_TOLERANCE, "{differ} of {union} boulder pixels differ");
}

/// The share of boulder pixels (of those in either image) that the coarse rocks may change:
/// twice the 4 % measured (README).
const SAME_PIXELS_TOLERANCE: f64 = 0.08;
