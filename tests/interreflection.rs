//! Multiple scattering against closed forms: light inside a spherical cavity.
//!
//! Every element of a sphere sees every other element with the same view factor, dA / (4 pi
//! R^2) (cos t1 cos t2 / (pi s^2) with s = 2 R cos t1 = 2 R cos t2). So inside a spherical
//! cap of half-angle beta (a bowl crater of depth-to-diameter tan(beta / 2) / 2; a
//! hemisphere; an almost closed "integrating sphere") each point sees the rest of the cap
//! with the same view factor f = (1 - cos beta) / 2, and for a Lambert surface of albedo A
//! the light scattered onto any point is the same everywhere (Buhl, Welch and Rea 1968;
//! Ingersoll, Svitek and Murray 1992):
//!
//! - sunlight entering the opening (radius R sin beta, the Sun at i from the axis, E0 at
//!   normal incidence) is E0 pi R^2 sin^2(beta) cos i, spread over the cap's 2 pi R^2 (1 -
//!   cos beta): a mean direct irradiance E_dir = E0 cos i (1 + cos beta) / 2;
//! - scattered once, it reaches each point as f A E_dir; scattered again, (A f) times that:
//!   after N bounces E_scat = f A E_dir [1 - (A f)^N] / (1 - A f), and E_scat = f A E_dir /
//!   (1 - A f) in all;
//! - a point in shadow has radiance A E_scat / pi; a lit one A (E0 cos i_x + E_scat) / pi.
//!
//! The cap is a mesh (rings in polar angle, sag 8e-5 R), read from an OBJ file like any
//! shape model; the tests compare the rendered radiance of pixels wholly in shadow, and of
//! pixels wholly lit, with these figures. A bounce weight off by a factor, a roulette that
//! does not reweight survivors, a series cut short or light leaking through the mesh moves
//! them by more than the tolerances (each case says by how much).

mod common;

use common::*;
use glam::{DMat3, DVec3};
use regolith::geometry::frames::AU_KM;

const R: f64 = 1.0;
const E0: f64 = 1361.0;

/// A cavity: sphere of radius R at the origin, the cap of polar angle <= beta about -z kept.
struct Cavity {
    beta: f64,
    /// Sun direction (unit, body frame), at incidence i from +z.
    sun: DVec3,
}

impl Cavity {
    fn new(beta_deg: f64, incidence_deg: f64) -> Self {
        let i = incidence_deg.to_radians();
        Cavity { beta: beta_deg.to_radians(), sun: DVec3::new(i.sin(), 0.0, i.cos()) }
    }

    fn view_factor(&self) -> f64 {
        (1.0 - self.beta.cos()) / 2.0
    }

    /// Scattered irradiance after `bounces` further interactions (None: all), W/m^2.
    fn scattered(&self, albedo: f64, bounces: Option<i32>) -> f64 {
        let f = self.view_factor();
        let direct_mean = E0 * self.sun.z * (1.0 + self.beta.cos()) / 2.0;
        let series = match bounces {
            Some(n) => (1.0 - (albedo * f).powi(n)) / (1.0 - albedo * f),
            None => 1.0 / (1.0 - albedo * f),
        };
        f * albedo * direct_mean * series
    }

    fn in_cap(&self, p: DVec3) -> bool {
        -p.z / p.length() >= self.beta.cos() - 1e-12
    }

    /// The interior point a ray from `o` along unit `d` sees (through the opening), if any.
    fn interior_hit(&self, o: DVec3, d: DVec3) -> Option<DVec3> {
        let b = o.dot(d);
        let h2 = R * R - (o - d * b).length_squared();
        if h2 <= 0.0 {
            return None;
        }
        let (near, far) = (o + d * (-b - h2.sqrt()), o + d * (-b + h2.sqrt()));
        // The ray must enter through the opening (not through the cap's outside).
        (!self.in_cap(near) && self.in_cap(far)).then_some(far)
    }

    /// Whether interior point `x` gets direct sunlight: it faces the Sun and its chord
    /// towards the Sun ends in the opening (the chord end is x mirrored in the plane through
    /// the centre normal to the Sun).
    fn lit(&self, x: DVec3) -> bool {
        let toward = x.dot(self.sun);
        toward < 0.0 && !self.in_cap(x - 2.0 * toward * self.sun)
    }

    /// Writes the cap as an OBJ: `rings` rings in polar angle, `segments` in azimuth, faces
    /// turned towards the centre (the open side, like a body's outside).
    fn write_obj(&self, path: &std::path::Path, rings: usize, segments: usize) {
        let mut s = String::from("# spherical cap, radius 1 km\nv 0 0 -1\n");
        for k in 1..=rings {
            let t = self.beta * k as f64 / rings as f64;
            for j in 0..segments {
                let p = (j as f64 + 0.5 * (k % 2) as f64) * std::f64::consts::TAU / segments as f64;
                s += &format!("v {:.12} {:.12} {:.12}\n", R * t.sin() * p.cos(), R * t.sin() * p.sin(), -R * t.cos());
            }
        }
        let ring = |k: usize, j: usize| 2 + (k - 1) * segments + j % segments; // OBJ counts from 1
        for j in 0..segments {
            s += &format!("f 1 {} {}\n", ring(1, j), ring(1, j + 1));
        }
        for k in 1..rings {
            for j in 0..segments {
                // Odd rings are turned half a segment: each strip is a zigzag of near-equilateral
                // triangles, its outer vertices between two inner ones and the other way round.
                let (a0, a1, b0, b1) = (ring(k, j), ring(k, j + 1), ring(k + 1, j), ring(k + 1, j + 1));
                if k % 2 == 1 {
                    s += &format!("f {a0} {b0} {b1}\nf {a0} {b1} {a1}\n");
                } else {
                    s += &format!("f {a0} {b0} {a1}\nf {a1} {b0} {b1}\n");
                }
            }
        }
        std::fs::write(path, s).unwrap();
    }
}

/// Rendered and expected mean radiance over the pixels wholly in shadow, and over those
/// wholly lit, and their counts.
struct Measured {
    shadow: (f64, f64, usize),
    lit: (f64, f64, usize),
}

fn render_cavity(name: &str, cavity: &Cavity, albedo: f64, spp: u32, bounces: Option<u32>) -> Measured {
    render_cavity_with(name, cavity, albedo, spp, bounces, &[])
}

/// As [`render_cavity`], with further `--set` overrides.
fn render_cavity_with(
    name: &str,
    cavity: &Cavity,
    albedo: f64,
    spp: u32,
    bounces: Option<u32>,
    extra: &[&str],
) -> Measured {
    let dir = scratch(name);
    let obj = dir.join("cap.obj");
    cavity.write_obj(&obj, 96, 256);
    let sun = cavity.sun * AU_KM;
    let csv = write_csv(
        &dir,
        "t.csv",
        &format!("cam_x,cam_y,cam_z,sun_x,sun_y,sun_z\n0,0,3,{},{},{}\n", sun.x, sun.y, sun.z),
    );
    let size = 128;
    let mut sets = vec![
        format!("model.file=\"{}\"", obj.display()),
        format!("trajectory.file=\"{}\"", csv.display()),
        format!("camera.width={size}"),
        format!("camera.height={size}"),
        "camera.fov_deg=42".into(),
        format!("render.spp={spp}"),
        format!("photometry.albedo={albedo}"),
    ];
    if let Some(n) = bounces {
        sets.push(format!("render.max_bounces={n}"));
    }
    sets.extend(extra.iter().map(|s| s.to_string()));
    let p = prepared(&sets);
    let f = film(&p, 0);
    let pose = p.trajectory.rows[0].pose();
    let (body_from_cam, cam) = (DMat3::from_quat(pose.body_from_cam()), pose.cam_body_km);
    let k = p.intrinsics;
    let e_scat = cavity.scattered(albedo, bounces.map(|n| n as i32));
    let a_pi = albedo / std::f64::consts::PI;
    let mut m = Measured { shadow: (0.0, 0.0, 0), lit: (0.0, 0.0, 0) };
    for v in 0..size {
        for u in 0..size {
            // The centre and the four corners of the pixel must all see the same class.
            let hits: Vec<Option<DVec3>> = [(0.0, 0.0), (-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)]
                .iter()
                .map(|(du, dv)| {
                    let d = (body_from_cam * k.ray_cam(u as f64 + du, v as f64 + dv)).normalize();
                    cavity.interior_hit(cam, d)
                })
                .collect();
            let Some(points) = hits.iter().copied().collect::<Option<Vec<DVec3>>>() else { continue };
            let got = f.radiance[(v * size + u) as usize] as f64;
            let x = points[0];
            if points.iter().all(|&q| !cavity.lit(q)) {
                m.shadow.0 += got;
                m.shadow.1 += a_pi * e_scat;
                m.shadow.2 += 1;
            } else if points.iter().all(|&q| cavity.lit(q)) {
                let cos_i = (-x / R).dot(cavity.sun);
                m.lit.0 += got;
                m.lit.1 += a_pi * (E0 * cos_i + e_scat);
                m.lit.2 += 1;
            }
        }
    }
    m
}

fn check(label: &str, got: (f64, f64, usize), tolerance: f64, min_pixels: usize) {
    let (sum, want, n) = got;
    let ratio = sum / want;
    eprintln!(
        "{label}: {n} px, rendered / closed form = {ratio:.4} (mean {:.4} vs {:.4} W m^-2 sr^-1)",
        sum / n as f64,
        want / n as f64
    );
    assert!(n >= min_pixels, "{label}: only {n} pixels");
    assert!(
        (ratio - 1.0).abs() < tolerance,
        "{label}: rendered {:.5} vs closed form {:.5}",
        sum / n as f64,
        want / n as f64
    );
}

#[test]
fn a_hemispherical_bowl_scatters_the_closed_form_light_into_its_shadow() {
    // beta = 90 deg, f = 1/2; Sun 50 deg from the axis: a quarter of the bowl in shadow. The
    // series 1 / (1 - A f) is 1.053, 1.333, 1.818 at A = 0.1, 0.5, 0.9: single scattering
    // alone is 5 %, 25 %, 45 % too dark.
    let cavity = Cavity::new(90.0, 50.0);
    for albedo in [0.1, 0.5, 0.9] {
        let m = render_cavity(&format!("bowl-90-{albedo}"), &cavity, albedo, 64, Some(64));
        check(&format!("hemisphere A = {albedo}, shadowed"), m.shadow, 0.015, 1000);
        check(&format!("hemisphere A = {albedo}, lit"), m.lit, 0.003, 3000);
    }
}

#[test]
fn split_first_bounces_scatter_the_same_closed_form_light() {
    // Four bounce rays per camera sample (one stratified set of 4 x spp directions per pixel)
    // must converge to the same light as one: a wrong 1/k weight is 4x off in the shadow, a
    // correlated set of directions a bias of its own.
    let cavity = Cavity::new(90.0, 50.0);
    let m = render_cavity_with("bowl-90-split", &cavity, 0.5, 16, Some(64), &["render.first_bounce_rays=4"]);
    check("hemisphere A = 0.5, 4 first-bounce rays per sample, shadowed", m.shadow, 0.015, 1000);
    check("hemisphere A = 0.5, 4 first-bounce rays per sample, lit", m.lit, 0.003, 3000);
}

#[test]
fn a_crater_bowl_of_depth_ratio_0_2_scatters_the_closed_form_light_into_its_shadow() {
    // d/D = 0.2: tan(beta / 2) = 0.4, beta = 43.6 deg, f = 0.138; Sun 72 deg from the axis.
    // At A = 0.5 the series is 1.074.
    let cavity = Cavity::new(2.0 * 0.4f64.atan().to_degrees(), 72.0);
    let m = render_cavity("bowl-crater", &cavity, 0.5, 128, Some(64));
    check("crater d/D 0.2, A = 0.5, shadowed", m.shadow, 0.015, 500);
    check("crater d/D 0.2, A = 0.5, lit", m.lit, 0.003, 1000);
}

#[test]
fn an_integrating_sphere_holds_the_full_series_and_16_bounces_its_truncation() {
    // beta = 150 deg: the sphere is closed but for an opening of radius R/2; f = 0.933, and
    // at A = 0.9 light makes 1 / (1 - A f) = 6.25 times the single-scattered irradiance: the
    // furnace case. A biased roulette or bounce weight is off by tens of percent here; the
    // default 16 bounces keep 1 - 0.84^16 = 94 % of it, which the renderer must show too.
    let cavity = Cavity::new(150.0, 10.0);
    let deep = render_cavity("integrating-deep", &cavity, 0.9, 64, Some(1024));
    check("integrating sphere A = 0.9, all bounces, shadowed", deep.shadow, 0.015, 1000);
    let default = render_cavity("integrating-16", &cavity, 0.9, 64, Some(16));
    check("integrating sphere A = 0.9, 16 bounces, shadowed", default.shadow, 0.015, 1000);
    let truncated = cavity.scattered(0.9, Some(16)) / cavity.scattered(0.9, None);
    assert!(truncated < 0.95, "the case must tell 16 bounces from all: {truncated}");
}
