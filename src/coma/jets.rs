//! Dust jets: cones of outflow from sources fixed on the nucleus (body frame, km; +z the spin
//! axis, as in the IAU body frames).
//!
//! A jet leaves its source point `p` at speed v within a cone of half-angle h about its axis
//! `a` (the source's radial direction). Dust now at distance r from the source left it
//! Δt = r / v ago, when the nucleus was turned by -Ω Δt about +z relative to now; it has
//! travelled straight since (in the inertial frame, which is the body frame now). So in the
//! body frame the jet's axis at distance r is `a` turned by -Ω r / v about +z: an Archimedean
//! spiral, steady in the body frame. (The source's own motion, Ω |p| against v, 3e-3 for 67P
//! at 100 m/s, is left out: the map from (r, direction) to the point keeps r^2 dr dΩ exactly.)
//! Inside the cone the density is K / |x - p|^2.
//!
//! Night: the source emitted at the full rate where its axis saw the Sun when the dust left,
//! and at `night_activity` of it where not. The Sun's body-frame direction Δt ago is the
//! present one turned by +Ω Δt about +z, so "the axis then · the Sun then > 0" is the same as
//! "the axis at r · the Sun now > 0".
//!
//! Normalisation (a definition): a jet of production share q and speed v puts q / v of dust
//! per unit production into its cone (content per unit production is 1 / v); the isotropic
//! outflow, of share 1 - Σq and speed `coma.speed_m_s`, (1 - Σq) / v_0. The weights are
//! scaled so that the angular density K (dust per steradian per km of distance, in units of
//! the coma without jets) averaged over the sphere of directions is 1 with every jet on: the
//! isotropic part's K_0 = w_0 / W, a jet's K = (w / W) 4 pi / (2 pi (1 - cos h)), with
//! W = w_0 + Σ w. So Afrho keeps its meaning as the coma's Afrho averaged over viewing
//! directions (far from the nucleus, with every source on); the night switch removes dust.

use std::f64::consts::PI;

use glam::DVec3;

use super::{angle, closest};

/// A spinning jet's march along a line: steps of at most 1/64 of the line's angle about the
/// source, in [`PIECES`] pieces, each window marched in at least [`PIECE_STEPS`] steps.
const MARCH_STEPS: usize = 64;
const PIECES: usize = 4;
const PIECE_STEPS: usize = 16;
/// How far from its source a spinning jet's march follows a line, in units of the source's
/// distance from the body centre (or twice the line origin's distance, if farther). Farther
/// out the arms wind up (the first turn at 2 pi v / Omega) into a thin spiral that a march
/// of lines passing near the source would resolve for some lines and not others.
const TAIL: f64 = 50.0;
/// Steps at most of a march shortened for the spiral's turn (the rest at the uniform step):
/// far out along a line the arms a step would skip hold little of the column.
const REFINED_STEPS: usize = 512;
/// Bisections of a step where the march sees the state change: 2.8 deg / 2^20, 5e-8 rad.
const BISECTIONS: usize = 20;

/// One jet, body frame, km.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jet {
    /// The source point on the surface, km.
    pub source_km: DVec3,
    /// Unit axis at the source (its radial direction from the body centre).
    pub axis: DVec3,
    /// The cone's half-angle, rad, and its cos and sin.
    pub half_angle_rad: f64,
    pub cos_half: f64,
    pub sin_half: f64,
    /// The spiral's twist, Ω / v: rad per km of distance from the source.
    pub twist_per_km: f64,
    /// Angular density K inside the cone, in units of the coma without jets (whose density is
    /// 1 / r^2 in these units).
    pub density: f64,
}

/// A stretch of a line `c + s d` inside one jet, in the angle t = atan((s - s_c) / rho) about
/// the jet's source: the dust's 1/|x - p|^2 integral over it is (t1 - t0) / rho.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JetInterval {
    /// The jet's index in the coma's list.
    pub jet: usize,
    /// Closest approach of the line to the source: its parameter and distance, km.
    pub sc: f64,
    pub rho: f64,
    pub t0: f64,
    pub t1: f64,
    /// The emission factor over it (1 by day, the night activity by night) times K.
    pub weight: f64,
}

impl JetInterval {
    /// The dust's column over the interval, K-weighted, km^-1 (in units of the coma's 1/r^2).
    #[inline]
    pub fn column(&self) -> f64 {
        self.weight * (self.t1 - self.t0) / self.rho
    }

    /// The line parameter at fraction `f` of the interval's angle (density 1/|x - p|^2).
    #[inline]
    pub fn at(&self, f: f64) -> f64 {
        self.sc + self.rho * (self.t0 + f * (self.t1 - self.t0)).tan()
    }
}

impl Jet {
    /// The jet of a source at body-frame `source_km` along unit `axis`, of half-angle
    /// `half_angle_rad`, speed `speed_km_s`, body spin `spin_rad_s` (about +z) and angular
    /// density `density`.
    pub fn new(
        source_km: DVec3,
        axis: DVec3,
        half_angle_rad: f64,
        speed_km_s: f64,
        spin_rad_s: f64,
        density: f64,
    ) -> Self {
        Jet {
            source_km,
            axis,
            half_angle_rad,
            cos_half: half_angle_rad.cos(),
            sin_half: half_angle_rad.sin(),
            twist_per_km: spin_rad_s / speed_km_s,
            density,
        }
    }

    /// The jet's axis at distance `r_km` from the source: the source's axis turned by
    /// -Ω r / v about +z.
    #[inline]
    pub fn axis_at(&self, r_km: f64) -> DVec3 {
        if self.twist_per_km == 0.0 {
            return self.axis;
        }
        let (s, c) = (self.twist_per_km * r_km).sin_cos();
        let a = self.axis;
        DVec3::new(a.x * c + a.y * s, -a.x * s + a.y * c, a.z)
    }

    /// The emission factor at body-frame `x`: 0 outside the cone, 1 inside where the source
    /// saw the Sun (unit `sun`, towards it) when the dust left, `night` inside where not.
    #[inline]
    pub fn emission(&self, x: DVec3, sun: DVec3, night: f64) -> f64 {
        let v = x - self.source_km;
        let r = v.length();
        if r == 0.0 {
            return 0.0;
        }
        let a = self.axis_at(r);
        if v.dot(a) < self.cos_half * r {
            0.0
        } else if a.dot(sun) > 0.0 {
            1.0
        } else {
            night
        }
    }

    /// Whether the directions u(t) = cos t e1 + sin t d, t in [t0, t1] (within (-pi/2, pi/2]),
    /// reach the band of polar angles (from +z) the spiral's axis sweeps, that of `axis` +- h:
    /// the turn about +z keeps the axis's polar angle.
    fn band_meets(&self, e1: DVec3, d: DVec3, t0: f64, t1: f64) -> bool {
        let polar = self.axis.z.clamp(-1.0, 1.0).acos();
        let (hi, lo) = ((polar - self.half_angle_rad).max(0.0).cos(), (polar + self.half_angle_rad).min(PI).cos());
        // u(t).z = amp cos(t - tz): its range over [t0, t1] from the ends and the extremes.
        let (x, y) = (e1.z, d.z);
        let (amp, tz) = (x.hypot(y), y.atan2(x));
        let at = |t: f64| amp * (t - tz).cos();
        let (mut zmin, mut zmax) = (at(t0).min(at(t1)), at(t0).max(at(t1)));
        for k in -2..=2 {
            let t = tz + k as f64 * PI;
            if t > t0 && t < t1 {
                zmin = zmin.min(at(t));
                zmax = zmax.max(at(t));
            }
        }
        zmax >= lo - 1e-12 && zmin <= hi + 1e-12
    }

    /// Appends to `out` the stretches of `c + s d`, s in [0, `t_end`] (`t_end` may be
    /// infinite; `d` unit), inside the jet, each with its emission factor (`sun` the unit
    /// direction towards the Sun, `night` the night activity); `index` is the jet's index.
    ///
    /// In the angle t = atan((s - s_c) / rho) about the source the directions from the source
    /// to the line are u(t) = cos t e1 + sin t d (e1 towards the closest point), so the angle
    /// from u(t) to an axis a is given by cos = A cos(t - t_a), A the length of a's part in
    /// the plane and t_a its angle there. A straight cone is inside exactly for
    /// |t - t_a| <= acos(cos h / A) (closed form, and the day or night is the same all
    /// along). With a spin the line is cut into pieces in t; over each piece the axis turns
    /// by at most the twist over its span of distances, so the window widened by that bounds
    /// where the piece can be inside; the window is marched (at least [`PIECE_STEPS`] steps,
    /// shortened where the spiral turns fast) and bisected where the state changes.
    #[allow(clippy::too_many_arguments)]
    pub fn intervals(
        &self,
        index: usize,
        c: DVec3,
        d: DVec3,
        t_end: f64,
        sun: DVec3,
        night: f64,
        out: &mut Vec<JetInterval>,
    ) {
        if t_end.is_nan() || t_end <= 0.0 {
            return;
        }
        let cp = c - self.source_km;
        let (sc, rho) = closest(cp, d);
        let (ta, tb) = (angle(0.0, sc, rho), angle(t_end, sc, rho));
        if tb.is_nan() || tb <= ta {
            return;
        }
        let foot = cp + d * sc;
        let through = foot.length() < 1e-9 * cp.length().max(1e-9);
        let e1 = if through { DVec3::ZERO } else { foot / foot.length() };
        let mut push = |t0: f64, t1: f64, e: f64| {
            if e > 0.0 && t1 > t0 {
                out.push(JetInterval { jet: index, sc, rho, t0, t1, weight: e * self.density });
            }
        };
        // The window of t where the angle from u(t) to `a` is at most `half` (None: nowhere;
        // the whole line when the line passes through the source or `half` reaches 90 deg).
        let window = |a: DVec3, half: f64| -> Option<(f64, f64)> {
            if through || half >= 0.5 * PI {
                return Some((f64::NEG_INFINITY, f64::INFINITY));
            }
            let (x, y) = (a.dot(e1), a.dot(d));
            let amp = x.hypot(y);
            let ratio = half.cos() / amp;
            if ratio.is_nan() || ratio >= 1.0 {
                return None;
            }
            let (ta, w) = (y.atan2(x), ratio.acos());
            Some((ta - w, ta + w))
        };
        if self.twist_per_km == 0.0 {
            let e = if self.axis.dot(sun) > 0.0 { 1.0 } else { night };
            if through {
                // Along the line through the source: inside on the side the axis is.
                let dot = d.dot(self.axis);
                if dot >= self.cos_half {
                    push(angle(sc.max(0.0), sc, rho), tb, e);
                } else if -dot >= self.cos_half {
                    push(ta, angle(sc.min(t_end), sc, rho), e);
                }
                return;
            }
            if let Some((w0, w1)) = window(self.axis, self.half_angle_rad) {
                push(w0.max(ta), w1.min(tb), e);
            }
            return;
        }
        let state = |t: f64| {
            // Keep tan finite at pi/2 (the point at infinity): its direction is d.
            let s = sc + rho * t.clamp(-0.5 * PI * (1.0 - 1e-12), 0.5 * PI * (1.0 - 1e-12)).tan();
            self.emission(c + d * s, sun, night)
        };
        let r_at = |t: f64| if t.abs() >= 0.5 * PI { f64::INFINITY } else { rho / t.cos() };
        // The spiral is followed out to a reach from the source that is the same for every
        // line from one viewpoint: TAIL source distances from the centre, or twice the line
        // origin's distance from the source if that is more. A reach that varied with the
        // line (1000 rho) kept the faint wound-up arms far out (67P: the first turn at
        // 2 pi v / Omega = 2,200 km) for some lines and not others: a ring about the body.
        let reach = (TAIL * self.source_km.length()).max(2.0 * cp.length()).max(rho);
        let tb = tb.min((reach * reach - rho * rho).max(0.0).sqrt().atan2(rho));
        if tb.is_nan() || tb <= ta || (!through && !self.band_meets(e1, d, ta, tb)) {
            return;
        }
        let h0 = (tb - ta) / MARCH_STEPS as f64;
        let per_angle = self.twist_per_km * rho / (0.5 * self.half_angle_rad);
        for k in 0..PIECES {
            let (p0, p1) = (ta + (tb - ta) * k as f64 / PIECES as f64, ta + (tb - ta) * (k + 1) as f64 / PIECES as f64);
            // Distances from the source over the piece: |t| grows away from the closest point.
            let r_min = if p0 <= 0.0 && p1 >= 0.0 { rho } else { r_at(p0.abs().min(p1.abs())) };
            let r_max = r_at(p0.abs().max(p1.abs()));
            let span = self.twist_per_km * (r_max - r_min);
            let (w0, w1) = if span.is_finite() {
                let mid = self.axis_at(0.5 * (r_min + r_max));
                match window(mid, self.half_angle_rad + 0.5 * span) {
                    Some(w) => w,
                    None => continue,
                }
            } else {
                (f64::NEG_INFINITY, f64::INFINITY)
            };
            let (w0, w1) = (w0.max(p0), w1.min(p1));
            if w1.is_nan() || w1 <= w0 || (!through && !self.band_meets(e1, d, w0, w1)) {
                continue;
            }
            // March (w0, w1): steps of at most h0 and at least PIECE_STEPS of them, shortened
            // for the turn (dr <= ds = rho dt / cos^2 t) out to ~1000 rho.
            let h_base = h0.min((w1 - w0) / PIECE_STEPS as f64);
            let eps = 1e-9 * h_base;
            let (mut t_prev, mut e_prev, mut start) = (w0, state(w0 + eps), w0);
            let mut steps = 0;
            while t_prev < w1 {
                steps += 1;
                let mut h = h_base;
                let cos2 = t_prev.cos().powi(2);
                if per_angle > 0.0 && steps <= REFINED_STEPS && cos2 > 1e-6 {
                    h = h.min(cos2 / per_angle).max(1e-6 * h_base);
                }
                let last = t_prev + h >= w1 - eps;
                let t = if last { w1 } else { t_prev + h };
                let e = state(if last { w1 - eps } else { t });
                if e != e_prev {
                    let (mut lo, mut hi) = (t_prev, t);
                    for _ in 0..BISECTIONS {
                        let m = 0.5 * (lo + hi);
                        if state(m) == e_prev { lo = m } else { hi = m }
                    }
                    let edge = 0.5 * (lo + hi);
                    push(start, edge, e_prev);
                    start = edge;
                    e_prev = e;
                }
                t_prev = t;
            }
            push(start, w1, e_prev);
        }
    }
}

/// The isotropic outflow's angular density and each jet's, from production shares `shares`
/// and speeds `speeds` (any unit, the same for all) of the jets, half-angles `half_angles_rad`,
/// and the isotropic part's speed `background_speed`: (K_0, [K_j]) with the sphere mean
/// K_0 + Σ K_j Ω_j / (4 pi) = 1, Ω_j = 2 pi (1 - cos h_j) (the module's definition).
pub fn densities(shares: &[f64], speeds: &[f64], half_angles_rad: &[f64], background_speed: f64) -> (f64, Vec<f64>) {
    let rest = (1.0 - shares.iter().sum::<f64>()).max(0.0);
    let w0 = rest / background_speed;
    let w: Vec<f64> = shares.iter().zip(speeds).map(|(q, v)| q / v).collect();
    let total = w0 + w.iter().sum::<f64>();
    let k = w.iter().zip(half_angles_rad).map(|(wj, h)| wj / total * 4.0 * PI / (2.0 * PI * (1.0 - h.cos()))).collect();
    (w0 / total, k)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jet(twist_per_km: f64) -> Jet {
        let mut j = Jet::new(DVec3::new(2.0, 0.0, 0.0), DVec3::X, 20f64.to_radians(), 0.1, 0.0, 1.0);
        j.twist_per_km = twist_per_km;
        j
    }

    #[test]
    fn the_axis_turns_as_dust_launched_from_the_rotating_nucleus_lies_now() {
        // The inertial picture: the nucleus turns by +Omega t about +z; the body frame now is
        // the inertial frame. A grain launched dt ago along the source's axis of then (the
        // present axis turned by -Omega dt) from the source of then has flown v dt straight.
        let (omega, v) = (1.4e-4, 0.1); // rad/s, km/s (67P at 100 m/s)
        let j = Jet::new(DVec3::new(2.0, 0.5, 0.3), DVec3::new(2.0, 0.5, 0.3).normalize(), 0.3, v, omega, 1.0);
        let rot = |t: f64, x: DVec3| {
            let (s, c) = t.sin_cos();
            DVec3::new(c * x.x - s * x.y, s * x.x + c * x.y, x.z)
        };
        for dt in [1e3, 5e3, 1e4] {
            let grain = rot(-omega * dt, j.source_km) + rot(-omega * dt, j.axis) * v * dt;
            let dir = (grain - j.source_km).normalize();
            let r = (grain - j.source_km).length();
            let err = dir.angle_between(j.axis_at(r));
            // What is left is the source's own motion, Omega |p| / v of the path: 3e-3 rad.
            assert!(err < 4e-3, "dt {dt}: {err} rad (twist {})", omega * dt);
            // And the sign: a wrong-way twist is off by about twice the twist (0.28 to 2.8 rad).
            let wrong = dir.angle_between(rot(omega * dt, j.axis));
            assert!(wrong > 0.25, "dt {dt}: {wrong}");
        }
        // The Sun then, in the body frame: the present direction turned by +Omega dt. Its
        // angle to the axis then is the present Sun's angle to the axis at r.
        let sun = DVec3::new(0.3, -0.9, 0.2).normalize();
        let dt = 7e3;
        let axis_then = j.axis; // body-fixed
        let sun_then = rot(omega * dt, sun);
        assert!((axis_then.dot(sun_then) - j.axis_at(v * dt).dot(sun)).abs() < 1e-12);
    }

    #[test]
    fn intervals_of_a_straight_cone_match_its_chord() {
        // A line along +y at x = 2 + 5 crossing the straight cone about +x from (2, 0, 0):
        // inside where |y| <= 5 tan 20 deg.
        let j = jet(0.0);
        let c = DVec3::new(7.0, -100.0, 0.0);
        let mut out = Vec::new();
        j.intervals(0, c, DVec3::Y, f64::INFINITY, DVec3::X, 0.0, &mut out);
        assert_eq!(out.len(), 1, "{out:?}");
        let half = 5.0 * 20f64.to_radians().tan();
        let (s0, s1) = (out[0].at(0.0), out[0].at(1.0));
        assert!((s0 - (100.0 - half)).abs() < 1e-6 && (s1 - (100.0 + half)).abs() < 1e-6, "{s0} {s1}");
        let want = 2.0 * (half / 5.0).atan() / 5.0;
        assert!((out[0].column() / want - 1.0).abs() < 1e-9);
        // Night (the Sun on -x): nothing with night activity 0, 0.3 of it with 0.3.
        out.clear();
        j.intervals(0, c, DVec3::Y, f64::INFINITY, -DVec3::X, 0.0, &mut out);
        assert!(out.is_empty());
        j.intervals(0, c, DVec3::Y, f64::INFINITY, -DVec3::X, 0.3, &mut out);
        assert!((out[0].column() / (0.3 * want) - 1.0).abs() < 1e-9);
        // The march (a spin too slow to matter) finds the closed form's chord.
        let slow = jet(1e-12);
        for (c, d) in [(c, DVec3::Y), (DVec3::new(-4.0, -30.0, 1.0), DVec3::new(0.5, 1.0, 0.0).normalize())] {
            let (mut a, mut b) = (Vec::new(), Vec::new());
            j.intervals(0, c, d, f64::INFINITY, DVec3::X, 0.0, &mut a);
            slow.intervals(0, c, d, f64::INFINITY, DVec3::X, 0.0, &mut b);
            let (ca, cb) = (a.iter().map(|v| v.column()).sum::<f64>(), b.iter().map(|v| v.column()).sum::<f64>());
            assert!(ca > 0.0 && (cb / ca - 1.0).abs() < 1e-6, "{ca} vs {cb}");
        }
        out.clear();
        // A line off the cone, or behind the source, meets none of it.
        out.clear();
        j.intervals(0, DVec3::new(7.0, -100.0, 10.0), DVec3::Y, f64::INFINITY, DVec3::X, 0.0, &mut out);
        j.intervals(0, DVec3::new(-3.0, -100.0, 0.0), DVec3::Y, f64::INFINITY, DVec3::X, 0.0, &mut out);
        assert!(out.is_empty(), "{out:?}");
        // A line along the axis from beyond the source: inside from the source on.
        j.intervals(0, DVec3::new(-5.0, 0.0, 0.0), DVec3::X, f64::INFINITY, DVec3::X, 0.0, &mut out);
        assert_eq!(out.len(), 1);
        assert!((out[0].at(0.0) - 7.0).abs() < 1e-9 && out[0].t1 == 0.5 * PI, "{out:?}");
    }

    #[test]
    fn the_windows_never_refuse_a_line_that_meets_the_spiral() {
        // Lines through points inside a strongly twisted jet, every way: never refused.
        let j = jet(0.3);
        let mut n = 0;
        for i in 0..40 {
            let r = 0.5 + i as f64 * 0.7;
            let a = j.axis_at(r);
            let x = j.source_km + a * r;
            for k in 0..12 {
                let th = k as f64 * 0.5;
                let d = DVec3::new(th.cos(), th.sin(), 0.3 * (k as f64 - 6.0) / 6.0).normalize();
                let c = x - d * 50.0;
                for t_end in [f64::INFINITY, 60.0] {
                    let mut out = Vec::new();
                    j.intervals(0, c, d, t_end, a, 0.0, &mut out);
                    let hit = out.iter().any(|v| (v.at(0.0) - 1e-6..=v.at(1.0) + 1e-6).contains(&50.0));
                    assert!(hit, "r {r}, k {k}, t_end {t_end}");
                }
                n += 1;
            }
        }
        assert_eq!(n, 480);
    }

    #[test]
    fn the_jets_dust_content_over_a_big_sphere_is_its_share_of_the_definition() {
        // The content of the cone within R of its source is K Omega_j R (r^2 dr dOmega against
        // K / r^2), twisted or not. Check by a Monte Carlo-free grid: integrate the emission
        // over a spherical grid about the source, K / r^2 r^2 dr dOmega.
        let (shares, speeds, halves) = ([0.2, 0.1], [50.0, 200.0], [0.3f64, 0.6f64]);
        let (k0, k) = densities(&shares, &speeds, &halves, 100.0);
        // The definition: weights q / v, background (1 - 0.3) / 100, normalised to a mean 1.
        let w = [0.7 / 100.0, 0.2 / 50.0, 0.1 / 200.0];
        let total: f64 = w.iter().sum();
        assert!((k0 - w[0] / total).abs() < 1e-12);
        let mean = k0 + k.iter().zip(halves).map(|(kj, h)| kj * (1.0 - h.cos()) / 2.0).sum::<f64>();
        assert!((mean - 1.0).abs() < 1e-12, "{mean}");
        for (j, h) in halves.iter().enumerate() {
            // Twisted: 1 rad per 20 km (the axis off +z, so the twist moves it).
            let jet = Jet::new(DVec3::new(1.0, 0.0, 0.0), DVec3::X, *h, 0.1, 5e-3, k[j]);
            // Content within R = 200 km of the source: sum over a (theta, phi, r) grid.
            let (nr, nt, np, big_r) = (200, 400, 200, 200.0);
            let mut content = 0.0;
            for ir in 0..nr {
                let r = (ir as f64 + 0.5) * big_r / nr as f64;
                for it in 0..nt {
                    let th = (it as f64 + 0.5) * PI / nt as f64;
                    let ring = th.sin() * (PI / nt as f64) * (2.0 * PI / np as f64) * (big_r / nr as f64);
                    for ip in 0..np {
                        let ph = (ip as f64 + 0.5) * 2.0 * PI / np as f64;
                        let dir = DVec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos());
                        let e = jet.emission(jet.source_km + dir * r, jet.axis_at(r), 0.0);
                        content += e * jet.density * ring; // (K / r^2) r^2
                    }
                }
            }
            // Share of the whole coma's content in the sphere (4 pi R with K mean 1).
            let want = w[j + 1] / total * 4.0 * PI * big_r;
            assert!((content / want - 1.0).abs() < 0.01, "jet {j}: {content} vs {want}");
        }
    }
}
