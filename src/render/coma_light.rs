//! The coma's light along camera rays, and what it takes from the body's light.
//!
//! Along a camera ray `cam + s d` (body frame, km) up to its first hit (or to infinity), the
//! I/F scattered towards the camera is the integral of Afrho Phi(alpha) / (8 pi r^2) V(s)
//! T(s) ds, with V whether the Sun lights the dust at s (the nucleus shadows what is behind
//! it) and T the coma's transmittance from the Sun to s and from s to the camera. Sunlight is
//! parallel, so alpha is the same along the ray, and the unshadowed integral of 1/r^2 is
//! closed (an atan). The ray is cut where it crosses the cone behind the body in which a
//! shadow can fall: outside, the closed-form integral times T at one point drawn with density
//! proportional to 1/r^2 (the atan inverted); inside, the same with V from one shadow ray.
//! Exact in expectation, and without noise but the smooth transmittance's where no shadow can
//! fall.
//!
//! Jets ([`crate::coma::jets`]) add their dust's light along the same ray: each jet's
//! stretches of the ray inside its cone (and the day/night switches) are found by a march in
//! the angle about its source, the 1/|x - p|^2 integral over each is closed, and one point
//! drawn over all the stretches (density: the integrand without shadow and extinction) takes
//! one shadow ray and the transmittance.

use glam::{DVec3, Vec3A};

use super::coma_shadow::{RegionOrigin, ShadowRegion};
use super::integrator::Shadow;
use crate::accel::sun_grid::SunGrid;
use crate::coma::jets::JetInterval;
use crate::coma::{self, Coma, InverseSquareSegment};
use crate::geometry::bounding_ellipsoid::BoundingEllipsoid;
use crate::light::sun::SunDisk;
use crate::scene::Scene;

/// The numbers one camera sample draws for the coma: `u` places the point along the ray,
/// (`u1`, `u2`) the point on the solar disk its shadow ray aims at.
#[derive(Debug, Clone, Copy)]
pub struct ComaSample {
    pub u: f32,
    pub u1: f32,
    pub u2: f32,
}

/// One camera sample's estimate of the coma's I/F along `cam + s d` for s in [0, `t_end`]
/// (`t_end` infinite for a ray that meets nothing), body frame, km; `d` unit. `rays` counts
/// the shadow rays traced. ([`ComaLight::ray_if`], set up for this one line.)
#[allow(clippy::too_many_arguments)]
pub fn ray_if(
    scene: &Scene,
    coma: &Coma,
    sun: &SunDisk,
    cam: DVec3,
    d: DVec3,
    t_end: f64,
    sample: ComaSample,
    rays: &mut u64,
) -> f64 {
    let light = ComaLight::new(scene, coma, sun);
    light.ray_if(&light.origin(cam), d, t_end, sample, rays)
}

/// The point `v` in [0, 1) of the `part`-th of `parts` equal parts of [0, 1) (below 1 in f32).
#[inline]
pub fn stratum_point(part: u32, parts: u32, v: f32) -> f32 {
    ((part as f32 + v) / parts as f32).min(1.0 - f32::EPSILON / 2.0)
}

/// What every coma estimate under one Sun shares (body frame, km): the Sun's direction and the
/// region the nucleus can shadow, set up once per frame (and motion slice) rather than per
/// sample.
pub struct ComaLight<'a> {
    scene: &'a Scene,
    coma: &'a Coma,
    sun: &'a SunDisk,
    /// Unit sunward direction.
    w: DVec3,
    region: ShadowRegion,
    /// The coma's extinction coefficient at 1 km, km^-1.
    extinction: f64,
    /// The I/F per unit 1/r^2 integral at the Sun's phase angle is this times Phi(alpha).
    coefficient: f64,
    /// The ellipsoid that holds the body, scaled up a little: a shadow ray that misses it meets
    /// nothing and is not traced.
    blocker: Option<BoundingEllipsoid>,
    /// What the shadow rays are tested against (a grid built for this Sun, or the trees).
    shadow: Shadow<'a>,
}

/// What the lines from one point (the camera, or a bounce ray's origin) share, body frame, km.
pub struct LineOrigin {
    p: DVec3,
    region: RegionOrigin,
}

impl LineOrigin {
    /// The point the lines leave from (body frame, km).
    pub fn p(&self) -> DVec3 {
        self.p
    }
}

/// One line `cam + s d` (body frame, km; `d` unit) cut where it crosses the region the nucleus
/// can shadow ([`ComaLight::line`]): outside, the sunlit pieces (near the camera and beyond
/// the region); inside, the piece a shadow can fall on. Each piece's estimate is exact in
/// expectation alone, so a line can take several of the shadowed piece's.
pub struct ComaLine<'l> {
    light: &'l ComaLight<'l>,
    cam: DVec3,
    d: DVec3,
    near: InverseSquareSegment,
    far: InverseSquareSegment,
    /// The 1/r^2 integral from the camera to the far piece's start.
    before_far: f64,
    inside: Option<InverseSquareSegment>,
}

impl ComaLine<'_> {
    /// Extinction from the Sun to x and from x to the camera (`to_camera` the 1/r^2 integral
    /// from the camera to x), in one exponential.
    #[inline]
    fn transmitted(&self, x: DVec3, to_camera: f64) -> f64 {
        let from_sun = coma::inverse_square_integral(x, self.light.w, 0.0, f64::INFINITY);
        (-self.light.extinction * (to_camera + from_sun)).exp()
    }

    /// The sunlit pieces' 1/r^2 integral times the transmittance at one point drawn over both by
    /// 1/r^2 from `u` in [0, 1) (0 where they are empty): no shadow ray.
    #[inline]
    pub fn sunlit(&self, u: f64) -> f64 {
        let (i_near, i_far) = (self.near.integral(), self.far.integral());
        // Written out so that a NaN integral takes no estimate, as a positive test would.
        let total = i_near + i_far;
        if total.is_nan() || total <= 0.0 {
            return 0.0;
        }
        let share = i_near / (i_near + i_far);
        let (s, to_camera) = if u < share || i_far == 0.0 {
            self.near.sample((u / share).min(1.0))
        } else {
            let (s, part) = self.far.sample(((u - share) / (1.0 - share)).clamp(0.0, 1.0));
            (s, part + self.before_far)
        };
        (i_near + i_far) * self.transmitted(self.cam + self.d * s, to_camera)
    }

    /// The shadowed piece's 1/r^2 integral times visibility (one shadow ray towards the disk
    /// point (`sample.u1`, `sample.u2`)) and transmittance at the point drawn by 1/r^2 from
    /// `sample.u` (0 where the line misses the region).
    #[inline]
    pub fn shadowed(&self, sample: ComaSample, rays: &mut u64) -> f64 {
        let Some(inside) = &self.inside else { return 0.0 };
        let i_in = inside.integral();
        if i_in <= 0.0 {
            return 0.0;
        }
        let (s, part) = inside.sample(sample.u as f64);
        let x = self.cam + self.d * s;
        let light = self.light;
        if light.sun_blocked(x, light.sun.sample(sample.u1, sample.u2).as_dvec3(), rays) {
            return 0.0;
        }
        i_in * self.transmitted(x, part + self.near.integral())
    }

    /// The sum of both pieces' estimates at `per_line` points of line `j` of the `lines` lines
    /// that share a pixel's samples (`draw(k)` the k-th point's numbers, k < `per_line`): the
    /// k-th point is drawn in the (k `lines` + j)-th of `lines` x `per_line` equal parts of
    /// [0, 1) ([`stratum_point`]), so the lines' points together cover [0, 1) once and each
    /// line's are spread over its whole length. Each line uniform over the pixel, the pixel's
    /// estimate stays exact in expectation.
    pub fn stratified_sum(
        &self,
        j: u32,
        lines: u32,
        per_line: u32,
        draw: impl Fn(u32) -> ComaSample,
        rays: &mut u64,
    ) -> f64 {
        let mut sum = 0.0;
        for k in 0..per_line {
            let drawn = draw(k);
            let u = stratum_point(k * lines + j, lines * per_line, drawn.u);
            sum += self.sunlit(u as f64) + self.shadowed(ComaSample { u, ..drawn }, rays);
        }
        sum
    }

    /// The 1/r^2 integral of the whole line, without shadow or extinction (the sum of its
    /// pieces' closed forms).
    #[inline]
    pub fn unshadowed(&self) -> f64 {
        self.near.integral() + self.inside.map_or(0.0, |v| v.integral()) + self.far.integral()
    }

    /// The I/F of a sum of the pieces' estimates ([`Self::sunlit`] + [`Self::shadowed`]): the
    /// coma's coefficient and phase function at the line's phase angle.
    #[inline]
    pub fn if_of(&self, sum: f64) -> f64 {
        if sum.is_nan() || sum <= 0.0 {
            return 0.0;
        }
        let light = self.light;
        let alpha = (-light.w.dot(self.d)).clamp(-1.0, 1.0).acos();
        light.coefficient * light.coma.phase.at(alpha) * sum
    }
}

/// Relative growth of the ellipsoid a shadow ray must meet to be traced: far above the f32
/// tracer's rounding (a few parts in 10^7 of the body's size).
const BLOCKER_MARGIN: f64 = 1e-4;

impl<'a> ComaLight<'a> {
    pub fn new(scene: &'a Scene, coma: &'a Coma, sun: &'a SunDisk) -> Self {
        let w = sun.dir.as_dvec3();
        let r_shadow = scene.bounding_radius_km as f64 * (1.0 + 1e-4) + 1e-9;
        let theta = sun.half_angle_rad() as f64;
        let blocker = scene.shadow_bound.map(|e| BoundingEllipsoid {
            semi_axes: e.semi_axes * (1.0 + BLOCKER_MARGIN) + DVec3::splat(4.0 * scene.ray_offset_km as f64),
            ..e
        });
        ComaLight {
            scene,
            coma,
            sun,
            w,
            region: ShadowRegion::new(scene.shadow_bound.as_ref(), w, r_shadow, theta),
            extinction: coma.extinction_per_km(1.0),
            coefficient: coma.if_coefficient_km() * coma.background,
            blocker,
            shadow: Shadow::Trees,
        }
    }

    /// The estimates with their shadow rays read from `grid`, a shadow grid built for this
    /// Sun (exact: the same answers as the trees), where there is one.
    pub fn with_grid(mut self, grid: Option<&'a SunGrid>) -> Self {
        self.shadow = grid.map_or(Shadow::Trees, Shadow::Grid);
        self
    }

    /// The coma.
    pub fn coma(&self) -> &'a Coma {
        self.coma
    }

    /// The I/F per unit 1/r^2 integral along unit `d`: the coefficient times Phi at the phase angle.
    #[inline]
    fn phase_coefficient(&self, d: DVec3) -> f64 {
        let alpha = (-self.w.dot(d)).clamp(-1.0, 1.0).acos();
        self.coefficient * self.coma.phase.at(alpha)
    }

    /// The I/F per unit 1/r^2 integral along unit `d` (the coefficient times Phi at the phase
    /// angle): the unshadowed light of a line is this times [`ComaLine::unshadowed`].
    #[inline]
    pub fn if_per_integral(&self, d: DVec3) -> f64 {
        self.phase_coefficient(d)
    }

    /// The Sun these estimates are lit by.
    pub fn sun(&self) -> &'a SunDisk {
        self.sun
    }

    /// The lines from `p` (body frame, km).
    pub fn origin(&self, p: DVec3) -> LineOrigin {
        LineOrigin { p, region: self.region.origin(p) }
    }

    /// One sample's estimate of the coma's I/F along `o.p + s d` for s in [0, `t_end`] (`t_end`
    /// infinite for a ray that meets nothing), `d` unit. `rays` counts the shadow rays traced.
    ///
    /// The segment is cut where it crosses the region the nucleus can shadow
    /// ([`super::coma_shadow::shadow_span`]): outside it the dust is sunlit for sure, so that
    /// part is its closed-form integral times the transmittance at one point (no shadow ray,
    /// and no noise but the transmittance's, which is smooth); inside it, the integral times
    /// visibility and transmittance at another point.
    pub fn ray_if(&self, o: &LineOrigin, d: DVec3, t_end: f64, sample: ComaSample, rays: &mut u64) -> f64 {
        let line = self.line(o, d, t_end);
        let sum = line.sunlit(sample.u as f64) + line.shadowed(sample, rays);
        line.if_of(sum)
    }

    /// The line `o.p + s d`, s in [0, `t_end`] (`d` unit), cut at the region the nucleus can
    /// shadow, for one or more estimates of its pieces ([`ComaLine`]).
    #[inline]
    pub fn line(&self, o: &LineOrigin, d: DVec3, t_end: f64) -> ComaLine<'_> {
        let span = self.region.span(&o.region, d, t_end);
        // The angles of the cuts on the line, shared by the three pieces (two atans, or four).
        let line = coma::InverseSquareLine::new(o.p, d);
        let (a0, a_end) = (line.angle(0.0), line.angle(t_end));
        let (a_lo, a_hi) = span.map_or((a_end, a_end), |(lo, hi)| (line.angle(lo), line.angle(hi)));
        let (near, far) = (line.segment(a0, a_lo), line.segment(a_hi, a_end));
        let before_far = line.segment(a0, a_hi).integral();
        let inside = span.is_some().then(|| line.segment(a_lo, a_hi));
        ComaLine { light: self, cam: o.p, d, near, far, before_far, inside }
    }

    /// One sample's estimate of the jets' I/F along `o.p + s d`, s in [0, `t_end`] (as
    /// [`Self::ray_if`]); `buf` is scratch. `sample.u` picks the point among the jets'
    /// stretches, (`u1`, `u2`) the point on the solar disk its shadow ray aims at.
    pub fn jets_ray_if(
        &self,
        o: &LineOrigin,
        d: DVec3,
        t_end: f64,
        sample: ComaSample,
        rays: &mut u64,
        buf: &mut Vec<JetInterval>,
    ) -> f64 {
        let (coma, cam, w) = (self.coma, o.p, self.w);
        buf.clear();
        for (i, jet) in coma.jets.iter().enumerate() {
            jet.intervals(i, cam, d, t_end, w, coma.night_activity, buf);
        }
        let total: f64 = buf.iter().map(|v| v.column()).sum();
        if total.is_nan() || total <= 0.0 {
            return 0.0;
        }
        // The stretch and the point in it, drawn with density proportional to the column.
        let mut left = sample.u as f64 * total;
        let mut chosen = buf[buf.len() - 1];
        let mut f = 1.0;
        for v in buf.iter() {
            let c = v.column();
            if left < c {
                (chosen, f) = (*v, left / c);
                break;
            }
            left -= c;
        }
        let s = chosen.at(f.clamp(0.0, 1.0)).clamp(0.0, t_end.min(1e12));
        let x = cam + d * s;
        if self.sun_blocked(x, self.sun.sample(sample.u1, sample.u2).as_dvec3(), rays) {
            return 0.0;
        }
        let tau = self.extinction
            * (coma::inverse_square_integral(cam, d, 0.0, s) + coma::inverse_square_integral(x, w, 0.0, f64::INFINITY));
        let alpha = (-w.dot(d)).clamp(-1.0, 1.0).acos();
        coma.if_coefficient_km() * coma.phase.at(alpha) * total * (-tau).exp()
    }

    /// Whether the ray from `x` towards the Sun along unit `wi` (body frame, km) meets the body.
    /// Only a ray that crosses the bounding sphere and the (slightly grown) ellipsoid that holds
    /// the body is traced, from where it enters the sphere, so the f32 tracer sees coordinates
    /// of the body's size from any distance.
    #[inline]
    fn sun_blocked(&self, x: DVec3, wi: DVec3, rays: &mut u64) -> bool {
        let scene = self.scene;
        let r = scene.bounding_radius_km as f64 * (1.0 + 1e-4) + 1e-9;
        let b = x.dot(wi);
        let h2 = r * r - (x - wi * b).length_squared();
        if h2 <= 0.0 || -b + h2.sqrt() <= 0.0 {
            return false;
        }
        if self.blocker.is_some_and(|e| !e.meets_half_line(x, wi, 1.0)) {
            return false;
        }
        let t0 = (-b - h2.sqrt()).max(0.0);
        *rays += 1;
        self.shadow.occluded(scene, Vec3A::from((x + wi * t0).as_vec3()), wi.as_vec3a())
    }
}

/// The jet whose dust column (emission-weighted, no shadow) along `cam + s d`, s in
/// [0, `t_end`], is largest, 1-based; 0 where the line meets no jet's dust. `sun` the unit
/// direction towards the Sun, body frame; `buf` is scratch.
pub fn strongest_jet(coma: &Coma, sun: DVec3, cam: DVec3, d: DVec3, t_end: f64, buf: &mut Vec<JetInterval>) -> u8 {
    buf.clear();
    for (i, jet) in coma.jets.iter().enumerate() {
        jet.intervals(i, cam, d, t_end, sun, coma.night_activity, buf);
    }
    let mut columns = vec![0.0f64; coma.jets.len()];
    for v in buf.iter() {
        columns[v.jet] += v.column();
    }
    let (mut best, mut value) = (0usize, 0.0);
    for (i, c) in columns.iter().enumerate() {
        if *c > value {
            (best, value) = (i + 1, *c);
        }
    }
    best.min(255) as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coma::phase::DustPhase;
    use crate::geometry::frames::AU_KM;
    use crate::geometry::shapes;
    use crate::photometry::Photometry;

    fn sphere_scene() -> Scene {
        Scene::new(shapes::icosphere(1.0, 5), None, Photometry::Lambert { albedo: 0.1 })
    }

    #[test]
    fn a_ray_the_shadow_cannot_reach_gives_the_closed_form_without_noise() {
        // Camera 100 km out on -y, looking along +y past the sphere at 3 km, the Sun on +y
        // (phase 0 seen from the dust between camera and body): nothing shadows that dust.
        let scene = sphere_scene();
        // Afrho 1 mm: the coma's optical depth (~1e-7) is below the tolerance.
        let coma = Coma::new(1e-6, DustPhase::Isotropic, 1.0);
        let sun = SunDisk::new(DVec3::new(0.0, AU_KM, 0.0), 695_700.0, 1361.0);
        let cam = DVec3::new(3.0, -100.0, 0.0);
        let mut rays = 0;
        let mut values = Vec::new();
        for i in 0..16 {
            let u = (i as f32 + 0.5) / 16.0;
            values.push(ray_if(
                &scene,
                &coma,
                &sun,
                cam,
                DVec3::Y,
                50.0,
                ComaSample { u, u1: 0.3, u2: 0.7 },
                &mut rays,
            ));
        }
        // Closed form to s = 50: (atan(150/3) - atan(100/3)... ) over rho, transmittance ~1.
        let rho = 3.0f64;
        let integral = ((50.0 - 100.0) / rho).atan() - (-100.0 / rho).atan();
        let want = 1e-6 / (8.0 * std::f64::consts::PI) * integral / rho;
        for v in &values {
            assert!((v / want - 1.0).abs() < 1e-4, "{v} vs {want}");
        }
        assert_eq!(rays, 0, "no shadow ray where the Sun's rays miss the body");
    }

    #[test]
    fn lines_sharing_a_pixel_keep_the_per_sample_estimate_in_expectation() {
        // A line that crosses the sphere's shadow (the Sun on +y, the line along +x from
        // x = -1.5 at y = -3, z = 0.2) and optical depths of a few tenths (Afrho 100 m, omega 0.1): 4 lines of 4 stratified points each
        // ([`ComaLine::stratified_sum`]) against the per-sample estimate ([`ray_if`]) on 2^16
        // stratified points, in expectation over 4096 draws. A placement that covers only part
        // of [0, 1) (every point in the first of the 16 parts) is off by far more than the
        // tolerance.
        let scene = sphere_scene().with_coma(Some(Coma::new(0.1, DustPhase::Isotropic, 0.1)));
        let coma = scene.coma.clone().unwrap();
        let sun = SunDisk::new(DVec3::new(0.0, AU_KM, 0.0), 695_700.0, 1361.0);
        let light = ComaLight::new(&scene, &coma, &sun);
        let (cam, d) = (DVec3::new(-1.5, -3.0, 0.2), DVec3::X);
        let origin = light.origin(cam);
        let mut rays = 0;
        let mut next = {
            let mut state = 0x853c_49e6_748f_ea9bu64;
            move || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                ((state >> 40) as f32 / (1u32 << 24) as f32).min(1.0 - f32::EPSILON / 2.0)
            }
        };
        let n = 1u32 << 16;
        let reference: f64 = (0..n)
            .map(|i| {
                let sample = ComaSample { u: stratum_point(i, n, next()), u1: next(), u2: next() };
                ray_if(&scene, &coma, &sun, cam, d, f64::INFINITY, sample, &mut rays)
            })
            .sum::<f64>()
            / n as f64;
        let line = light.line(&origin, d, f64::INFINITY);
        assert!(line.inside.is_some(), "the line crosses the shadow's region");
        let (lines, per_line, draws) = (4u32, 4u32, 4096);
        let (mut shared, mut partial) = (0.0, 0.0);
        for _ in 0..draws {
            let numbers: Vec<ComaSample> =
                (0..lines * per_line).map(|_| ComaSample { u: next(), u1: next(), u2: next() }).collect();
            for j in 0..lines {
                let draw = |k: u32| numbers[(j * per_line + k) as usize];
                shared += line.if_of(line.stratified_sum(j, lines, per_line, draw, &mut rays));
                // Wrong: every point in the first of the 16 parts.
                for k in 0..per_line {
                    let first = |_| ComaSample { u: draw(k).u / (lines * per_line) as f32, ..draw(k) };
                    partial += line.if_of(line.stratified_sum(0, 1, 1, first, &mut rays));
                }
            }
        }
        let total = (draws * lines * per_line) as f64;
        let (shared, partial) = (shared / total, partial / total);
        eprintln!("per sample {reference:.6e}, shared lines {shared:.6e}, misplaced {partial:.6e}");
        assert!((shared / reference - 1.0).abs() < 2e-3, "{shared} vs {reference}");
        assert!((partial / reference - 1.0).abs() > 1e-2, "{partial} vs {reference}");
    }
}
