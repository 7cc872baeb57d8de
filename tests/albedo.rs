//! Albedo that varies over the surface, end to end, against closed forms: a Lambert plate of
//! constant factor (I/F = A factor), a sphere whose hemispheres carry two albedos (the I/F
//! ratio at the same incidence is theirs), colour to grey, a checkerboard texture on a plate
//! (its values, where and which way up), the albedo truth files through merge and resume, and
//! bad inputs.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use glam::{DMat3, DVec3};
use regolith::geometry::frames::AU_KM;
use regolith::geometry::shapes::icosphere;
use regolith::sequence::{self, Prepared};

/// The Sun straight above the plate (+z) and the camera on +z looking down, or both on +x.
fn trajectory(dir: &Path, axis: &str) -> PathBuf {
    let row = match axis {
        "z" => format!("0,0,3,0,0,{AU_KM}"),
        _ => format!("4,0,0,{AU_KM},0,0"),
    };
    write_csv(dir, &format!("{axis}.csv"), &format!("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n{row}\n"))
}

/// An ASCII PLY of `positions` and `triangles` with the vertex properties `props` and each
/// vertex's values from `values`.
fn write_ply(
    path: &Path,
    positions: &[glam::Vec3],
    triangles: &[[u32; 3]],
    props: &str,
    mut values: impl FnMut(glam::Vec3) -> String,
) {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n{props}\
         element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        positions.len(),
        triangles.len()
    );
    for p in positions {
        s += &format!("{} {} {} {}\n", p.x, p.y, p.z, values(*p));
    }
    for t in triangles {
        s += &format!("3 {} {} {}\n", t[0], t[1], t[2]);
    }
    std::fs::write(path, s).unwrap();
}

/// The scenario of a model file seen along `axis`, Lambert at albedo `a`.
fn scene(model: &Path, csv: &Path, a: f64, size: u32, fov: f64, extra: &[&str]) -> Prepared {
    let mut sets = vec![
        format!("model.file={:?}", model.display().to_string()),
        format!("trajectory.file={:?}", csv.display().to_string()),
        "photometry.law=\"lambert\"".into(),
        format!("photometry.albedo={a}"),
        format!("camera.width={size}"),
        format!("camera.height={size}"),
        format!("camera.fov_deg={fov}"),
        "render.spp=16".into(),
    ];
    sets.extend(extra.iter().map(|s| s.to_string()));
    prepared(&sets)
}

/// I/F of every pixel of row 0's film: pi L / the solar irradiance.
fn i_over_f(p: &Prepared, film: &regolith::render::Film) -> Vec<f64> {
    let e = sequence::view(p, 0).sun.irradiance_w_m2();
    film.radiance.iter().map(|l| std::f64::consts::PI * f64::from(*l) / e).collect()
}

/// The square model (a plate in z = 0 facing +z, half side 1 km) as a PLY.
fn square(dir: &Path, name: &str, props: &str, value: &str) -> PathBuf {
    let m = regolith::geometry::shapes::square(1.0);
    let path = dir.join(name);
    write_ply(&path, &m.positions, &m.triangles, props, |_| value.to_string());
    path
}

#[test]
fn a_lambert_plate_of_constant_factor_has_i_over_f_a_times_the_factor() {
    let dir = scratch("albedo-plate");
    let csv = trajectory(&dir, "z");
    let (a, factor) = (0.5, 0.6);
    let plate = square(&dir, "plate.ply", "property float albedo\n", &factor.to_string());
    let p = scene(&plate, &csv, a, 48, 30.0, &["model.vertex_albedo=true"]);
    let shot = film(&p, 0);
    let got = i_over_f(&p, &shot);
    // Normal incidence: I/F = A factor mu0, mu0 = 1 to 5e-6 over the solar disk; every pixel
    // sees the plate (30 deg inside its 36.9).
    let want = a * factor;
    let worst = got.iter().map(|x| (x / want - 1.0).abs()).fold(0.0, f64::max);
    eprintln!(
        "plate A {a} x factor {factor}: I/F {:.6} .. {:.6}, worst relative {worst:.1e}",
        got[0],
        got[got.len() / 2]
    );
    assert!(worst < 1e-4, "{worst}");
    for t in &shot.albedo {
        assert!((f64::from(*t) - want).abs() < 1e-6, "albedo truth {t} vs {want}");
    }
    // Without the file's factors, the law's own albedo.
    let plain = scene(&plate, &csv, a, 48, 30.0, &[]);
    let shot = film(&plain, 0);
    assert!(i_over_f(&plain, &shot).iter().all(|x| (x / a - 1.0).abs() < 1e-4));
    assert!(shot.albedo.iter().all(|t| *t == a as f32));
}

/// Sums of `values` over the pixels whose normal (camera frame) points up by more than 0.3
/// (body z > 0.3: image y < -0.3), and over the pixels mirrored across the equator.
fn hemisphere_sums(film: &regolith::render::Film, values: &[f64]) -> (f64, f64, usize) {
    let (w, h) = (film.width as usize, film.height as usize);
    let (mut top, mut bottom, mut n) = (0.0, 0.0, 0);
    for v in 0..h {
        for u in 0..w {
            let (i, j) = (v * w + u, (h - 1 - v) * w + u);
            if film.mask[i] == 1 && film.normal_cam[i][1] < -0.3 && film.mask[j] == 1 {
                top += values[i];
                bottom += values[j];
                n += 1;
            }
        }
    }
    (top, bottom, n)
}

#[test]
fn a_sphere_with_two_hemispheric_albedos_has_their_i_over_f_ratio_and_colour_turns_grey() {
    let dir = scratch("albedo-hemispheres");
    let csv = trajectory(&dir, "x");
    let sphere = icosphere(1.0, 5);
    // The icosphere is symmetric under z -> -z; camera and Sun on +x: mirrored pixels across
    // the equator have the same incidence and emission.
    let (a1, a2) = (0.8, 0.4);
    let grey_ply = dir.join("two.ply");
    write_ply(&grey_ply, &sphere.positions, &sphere.triangles, "property float albedo\n", |p| {
        (if p.z >= 0.0 { a1 } else { a2 }).to_string()
    });
    let colour_ply = dir.join("colour.ply");
    write_ply(
        &colour_ply,
        &sphere.positions,
        &sphere.triangles,
        "property uchar red\nproperty uchar green\nproperty uchar blue\n",
        |p| (if p.z >= 0.0 { "255 0 0" } else { "0 255 0" }).to_string(),
    );
    // Rec. 709 luminance weights, as docs/scenario.md states them.
    for (model, want) in [(&grey_ply, a1 / a2), (&colour_ply, 0.2126 / 0.7152)] {
        let p = scene(model, &csv, 0.5, 128, 40.0, &["model.vertex_albedo=true"]);
        let shot = film(&p, 0);
        let (top, bottom, n) = hemisphere_sums(&shot, &i_over_f(&p, &shot));
        let albedo: Vec<f64> = shot.albedo.iter().map(|a| f64::from(*a)).collect();
        let (ta, ba, _) = hemisphere_sums(&shot, &albedo);
        eprintln!(
            "{}: {n} pixel pairs, I/F ratio {:.5} (want {want:.5}), truth ratio {:.6}",
            model.display(),
            top / bottom,
            ta / ba
        );
        assert!(n > 1000, "{n}");
        // The pixels' own sampling noise averages to 1e-4 over the pairs.
        assert!((top / bottom / want - 1.0).abs() < 2e-3, "{}", top / bottom);
        assert!((ta / ba / want - 1.0).abs() < 1e-5, "{}", ta / ba);
    }
}

/// A plate OBJ (z = 0, [-1, 1]^2) whose texture coordinates run (0, 0) to (1, 1) over it.
fn textured_plate(dir: &Path, with_uv: bool) -> PathBuf {
    let v = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n";
    let f = if with_uv { "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n" } else { "f 1 2 3\nf 1 3 4\n" };
    let path = dir.join(if with_uv { "plate.obj" } else { "bare.obj" });
    std::fs::write(&path, format!("{v}{f}")).unwrap();
    path
}

/// 4 x 4 texels, every one different (no symmetry a swap or flip of u and v keeps).
fn checker(dir: &Path) -> (PathBuf, Vec<f64>) {
    let values: Vec<u8> = (0..16u8).map(|k| 40 + 12 * k + if (k + k / 4) % 2 == 0 { 0 } else { 5 }).collect();
    let path = dir.join("checker.png");
    image::GrayImage::from_raw(4, 4, values.clone()).unwrap().save(&path).unwrap();
    (path, values.iter().map(|v| f64::from(*v) / 255.0).collect())
}

/// Bilinear between texel centres, wrapping, v up from the image's bottom row (the test's own
/// reading of the convention docs/scenario.md states).
fn bilinear(t: &[f64], n: usize, u: f64, v: f64) -> f64 {
    let (x, y) = (u * n as f64 - 0.5, (1.0 - v) * n as f64 - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let at = |i: f64, j: f64| t[(j.rem_euclid(n as f64) as usize) * n + i.rem_euclid(n as f64) as usize];
    let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1.0, y0) * fx;
    let bottom = at(x0, y0 + 1.0) * (1.0 - fx) + at(x0 + 1.0, y0 + 1.0) * fx;
    top * (1.0 - fy) + bottom * fy
}

#[test]
fn a_checkerboard_texture_on_a_plate_shows_its_values_the_right_way_round() {
    let dir = scratch("albedo-texture");
    let csv = trajectory(&dir, "z");
    let (png, texels) = checker(&dir);
    let plate = textured_plate(&dir, true);
    let a = 0.5;
    let size = 64;
    let p = scene(&plate, &csv, a, size, 30.0, &[&format!("model.albedo_texture={:?}", png.display().to_string())]);
    let shot = film(&p, 0);
    let iof = i_over_f(&p, &shot);
    let pose = sequence::view(&p, 0).pose;
    let body_from_cam = DMat3::from_quat(pose.body_from_cam());
    let (mut worst_truth, mut worst_image) = (0.0f64, 0.0f64);
    let mut at_first_texel = None;
    for v in 0..size as usize {
        for u in 0..size as usize {
            // The pixel centre's ray meets z = 0 at (x, y): texture coordinates (x + 1) / 2, (y + 1) / 2.
            let d = body_from_cam * p.intrinsics.ray_cam(u as f64, v as f64);
            let hit: DVec3 = pose.cam_body_km + d * (-pose.cam_body_km.z / d.z);
            let (tu, tv) = (0.5 * (hit.x + 1.0), 0.5 * (hit.y + 1.0));
            let want = a * bilinear(&texels, 4, tu, tv);
            let i = v * size as usize + u;
            worst_truth = worst_truth.max((f64::from(shot.albedo[i]) - want).abs());
            worst_image = worst_image.max((iof[i] / want - 1.0).abs());
            // The pixel nearest the centre of the PNG's first (top-left) texel: u 0.125, v 0.875.
            let off = (tu - 0.125).hypot(tv - 0.875);
            if at_first_texel.is_none_or(|(_, _, _, o)| off < o) {
                at_first_texel = Some((u, v, shot.albedo[i], off));
            }
        }
    }
    eprintln!("texture: worst |truth - A bilinear| {worst_truth:.2e}, worst image I/F relative {worst_image:.2e}");
    assert!(worst_truth < 1e-5, "{worst_truth}");
    // The image is the pixel's mean over its area: the bilinear field is linear within a pixel
    // except where it crosses a line of texel centres.
    assert!(worst_image < 5e-3, "{worst_image}");
    // The PNG's top-left texel is at the image's top left (x < 0, y > 0 seen from +z), and the
    // value there is that texel's, not a neighbour's (the texels differ by at least 12 / 255).
    let (u, v, t, _) = at_first_texel.expect("a pixel");
    let nearest =
        (0..16).min_by(|&i, &j| (a * texels[i] - f64::from(t)).abs().total_cmp(&(a * texels[j] - f64::from(t)).abs()));
    eprintln!("first texel's centre at pixel ({u}, {v}): {t}, nearest texel {nearest:?}");
    assert!(u < size as usize / 2 && v < size as usize / 2);
    assert_eq!(nearest, Some(0));
}

/// One float channel of an EXR file.
fn read_exr_y(path: &Path) -> Vec<f32> {
    use exr::prelude::*;
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .unwrap();
    img.layer_data.channel_data.list[0].sample_data.values_as_f32().collect()
}

#[test]
fn the_albedo_truth_is_written_listed_merged_and_resumed() {
    let root = scratch("albedo-files");
    let render = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "render",
            "--out",
            out.to_str().unwrap(),
            "--width",
            "48",
            "--height",
            "48",
            "--spp",
            "4",
            "--quiet",
            "--set",
            "trajectory.frames=4",
            "--set",
            "body.albedo.sigma=0.3",
            "--set",
            "body.albedo.boulder_sigma=0.2",
            "--set",
            "truth.albedo=true",
        ];
        args.extend_from_slice(extra);
        let o = regolith(&args);
        assert!(o.status.success(), "{}", stderr(&o));
    };
    let one = root.join("one");
    render(&one, &[]);
    let manifest = std::fs::read_to_string(one.join("manifest.json")).unwrap();
    for f in 0..4 {
        let name = format!("albedo/{f:06}.exr");
        assert!(manifest.contains(&format!("\"{name}\"")), "{name} not in the manifest");
        let values = read_exr_y(&one.join(&name));
        let masks = image::open(one.join(format!("masks/{f:06}.png"))).unwrap().into_luma8().into_raw();
        // Sky is NaN, the surface the law's A_LS (Bennu's 0.027) times a factor that varies.
        let surface: Vec<f64> =
            values.iter().zip(&masks).filter(|(_, m)| **m > 0).map(|(v, _)| f64::from(*v)).collect();
        assert!(values.iter().zip(&masks).all(|(v, m)| (*m == 0) == v.is_nan()));
        let ln: Vec<f64> = surface.iter().map(|a| (a / 0.027).ln()).collect();
        let mean = ln.iter().sum::<f64>() / ln.len() as f64;
        let sd = (ln.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / ln.len() as f64).sqrt();
        assert!(sd > 0.05 && surface.iter().all(|a| *a > 0.0), "frame {f}: ln factor sd {sd}");
    }
    let boulders = std::fs::read_to_string(one.join("boulders.csv")).unwrap();
    assert!(boulders.lines().next().unwrap().ends_with(",tz,albedo_factor"), "{}", &boulders[..200]);

    // Shards merged: the single run's folder, albedo files included.
    let (s1, s2, merged) = (root.join("s1"), root.join("s2"), root.join("merged"));
    render(&s1, &["--shard", "1/2"]);
    render(&s2, &["--shard", "2/2"]);
    let o = regolith(&["merge", merged.to_str().unwrap(), s1.to_str().unwrap(), s2.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(merged.join("manifest.json")).unwrap(), manifest);
    for f in 0..4 {
        let name = format!("albedo/{f:06}.exr");
        assert_eq!(std::fs::read(merged.join(&name)).unwrap(), std::fs::read(one.join(&name)).unwrap(), "{name}");
    }

    // A damaged albedo file makes its frame unfinished: --resume renders it again.
    let damaged = one.join("albedo/000002.exr");
    let before = std::fs::read(&damaged).unwrap();
    std::fs::write(&damaged, b"not an exr").unwrap();
    render(&one, &["--resume"]);
    assert_eq!(std::fs::read(&damaged).unwrap(), before);
    assert_eq!(std::fs::read_to_string(one.join("manifest.json")).unwrap(), manifest);
}

#[test]
fn bad_albedo_inputs_exit_2_naming_the_file_and_the_key_or_element() {
    let dir = scratch("albedo-bad");
    let square = |name: &str, props: &str, value: &str| {
        let m = regolith::geometry::shapes::square(1.0);
        let path = dir.join(name);
        let mut k = 0;
        write_ply(&path, &m.positions, &m.triangles, props, |_| {
            k += 1;
            if k == 3 { value.to_string() } else { "1".to_string() }
        });
        path
    };
    let negative = square("negative.ply", "property float albedo\n", "-0.5");
    let integer = square("integer.ply", "property int albedo\n", "1");
    let plate = textured_plate(&dir, true);
    let bare = textured_plate(&dir, false);
    let (png, _) = checker(&dir);
    let csv = trajectory(&dir, "z");
    let set = |k: &str, v: &Path| format!("{k}={:?}", v.display().to_string());
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            vec![set("model.file", &negative), "model.vertex_albedo=true".into()],
            vec!["negative.ply", "vertex 2", "model.vertex_albedo", "-0.5"],
        ),
        (
            vec![set("model.file", &integer), "model.vertex_albedo=true".into()],
            vec!["integer.ply", "vertex property `albedo`", "int", "float or double"],
        ),
        (
            vec![set("model.file", &plate), set("model.albedo_texture", &dir.join("missing.png"))],
            vec!["missing.png", "cannot read"],
        ),
        (
            vec![set("model.file", &bare), set("model.albedo_texture", &png)],
            vec!["bare.obj", "line 9", "model.albedo_texture", "texture coordinate"],
        ),
        (
            vec![set("model.file", &negative), set("model.albedo_texture", &png)],
            vec!["negative.ply", "model.albedo_texture", "not an OBJ"],
        ),
        (vec!["body.albedo.sigma=-0.1".into()], vec!["body.albedo.sigma", "expected 0"]),
        (vec!["body.albedo.sigma=0.2".into(), "body.albedo.slope=-1".into()], vec!["body.albedo.slope", "[-6, -2]"]),
        (vec!["model.vertex_albedo=true".into()], vec!["model.vertex_albedo", "model.file"]),
    ];
    for (sets, wanted) in cases {
        let mut args =
            vec!["render".to_string(), "--out".into(), dir.join("out").display().to_string(), "--quiet".into()];
        args.extend(["--set".into(), set("trajectory.file", &csv)]);
        for s in &sets {
            args.extend(["--set".into(), s.clone()]);
        }
        let o = regolith(&args.iter().map(String::as_str).collect::<Vec<_>>());
        let msg = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{sets:?}: {msg}");
        for w in wanted {
            assert!(msg.contains(w), "{sets:?}: `{msg}` lacks `{w}`");
        }
        assert!(!dir.join("out").exists(), "nothing is written before the inputs are checked");
    }
}
