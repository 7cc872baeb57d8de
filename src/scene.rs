//! What a ray can hit and how it scatters: the body's meshes, their acceleration structures,
//! the photometric law and the albedo over the surface. Everything here is in the body frame,
//! km, f32 (the origin is the body centre, so f32 keeps ~0.1 mm on a 1 km body).

use glam::{DVec3, Vec3, Vec3A};

use crate::accel::blas::MeshBvh;
use crate::accel::horizon::{Horizons, NO_BOUND};
use crate::accel::instances::InstanceField;
use crate::accel::{Accel, Candidates, Hit, SurfaceId};
use crate::body::albedo::SurfaceAlbedo;
use crate::body::relief::Relief;
use crate::coma::Coma;
use crate::geometry::bounding_ellipsoid::BoundingEllipsoid;
use crate::geometry::mesh::Mesh;
use crate::photometry::{BounceScale, Photometry};

/// Mask class of a surface (the ids written into masks/NNNNNN.png; 0 is sky).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum SurfaceClass {
    Body = 1,
    Boulder = 2,
}

/// A point on a surface, body frame.
#[derive(Debug, Clone, Copy)]
pub struct SurfacePoint {
    /// Position, km.
    pub p: Vec3,
    /// Unit facet normal, on the side the ray came from.
    pub n_geom: Vec3,
    /// Unit shading normal (interpolated vertex normal), on the same side as `n_geom`.
    pub n_shade: Vec3,
    pub class: SurfaceClass,
    /// Sine of the elevation above the facet plane (about `n_geom`) beyond which no ray leaving
    /// this point meets a surface ([`crate::accel::horizon`]); 1: no bound (boulders, or a
    /// body face met from inside).
    pub horizon: f32,
    /// The photometric law's albedo parameter here ([`Photometry::albedo_at`] of the surface's
    /// factor): what the shading uses, and the albedo truth.
    pub albedo: f32,
}

/// How the centre of the solar disk lights a surface point: the one definition behind the
/// shadow truth (shadow/NNNNNN.png) and the limb flags (`lit`, `shadowed`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sunlight {
    /// The Sun's centre is above the surface and nothing stands in the way.
    Lit,
    /// Attached shadow: the surface faces away (mu0 <= 0 on the shading or the facet normal,
    /// where the integrator's direct light is zero as well).
    Attached,
    /// Cast shadow: the surface faces the Sun but the ray towards its centre is blocked.
    Cast,
}

pub struct Scene {
    /// The body surface, body frame, km.
    pub body: Mesh,
    pub accel: Accel,
    pub photometry: Photometry,
    /// What each bounce weight is multiplied by so that interreflection cannot create light
    /// (1 for every law that reflects at most what it receives).
    pub bounce_scale: BounceScale,
    /// Radius of a sphere about the body centre that holds every surface, km.
    pub bounding_radius_km: f32,
    /// Offset along the facet normal for rays leaving a surface, km: well above f32 rounding
    /// of positions (~1e-7 of the radius), far below any relief.
    pub ray_offset_km: f32,
    /// Relief finer than the body mesh, applied to its shading normal at every hit.
    pub relief: Option<Relief>,
    /// Horizon of each body face (bounce rays are drawn below it); none until
    /// [`Self::with_horizons`].
    pub horizons: Horizons,
    /// The dust coma about the body (None: none, and nothing of it is computed).
    pub coma: Option<Coma>,
    /// With a coma: an ellipsoid holding the body and its boulders (body frame, km), the
    /// tighter bound of where the nucleus's shadow can fall on the dust.
    pub shadow_bound: Option<BoundingEllipsoid>,
    /// The albedo factor over the body and the boulders; uniform until [`Self::with_albedo`]
    /// (which also sets `uniform_albedo` and the bounce weights to match it).
    albedo: SurfaceAlbedo,
    /// The law's albedo parameter while the albedo is uniform (every hit's), None otherwise.
    uniform_albedo: Option<f32>,
}

/// Camera samples per body face from which `render.horizons = "auto"` builds the horizons.
pub const HORIZON_PAYBACK_SAMPLES: u64 = 100;

impl Scene {
    /// The body mesh, optional boulders on it, and the photometric law of both.
    pub fn new(body: Mesh, boulders: Option<InstanceField>, photometry: Photometry) -> Self {
        Self::with_tree(body, None, boulders, photometry)
    }

    /// [`Self::new`] reusing a tree already built over `body`.
    pub fn with_tree(
        body: Mesh,
        tree: Option<MeshBvh>,
        boulders: Option<InstanceField>,
        photometry: Photometry,
    ) -> Self {
        let body_radius = body.bounding_radius();
        let bounding_radius_km = boulders.as_ref().map_or(body_radius, |b| b.bounding_radius_km.max(body_radius));
        let accel = Accel::build(&body, tree, boulders);
        let bounce_scale = BounceScale::new(&photometry);
        let ray_offset_km = 4e-6 * bounding_radius_km;
        let horizons = Horizons::none();
        let albedo = SurfaceAlbedo::default();
        let uniform_albedo = Some(photometry.albedo());
        Scene {
            body,
            accel,
            photometry,
            bounce_scale,
            bounding_radius_km,
            ray_offset_km,
            relief: None,
            horizons,
            coma: None,
            shadow_bound: None,
            albedo,
            uniform_albedo,
        }
    }

    /// Whether per-face horizons pay for themselves over `camera_samples` camera samples
    /// (frames x pixels x spp) under `render.horizons = mode` (`auto`, `on`, `off`). `auto`: a
    /// body without boulders (a face beside a boulder gets no bound, so there they skip little)
    /// and at least [`HORIZON_PAYBACK_SAMPLES`] samples per face.
    pub fn horizons_pay(&self, mode: &str, camera_samples: u64) -> bool {
        match mode {
            "on" => true,
            "off" => false,
            _ => {
                self.accel.boulders.is_none()
                    && camera_samples >= HORIZON_PAYBACK_SAMPLES * self.body.face_count() as u64
            }
        }
    }

    /// Bounce rays per camera sample from its first hit for `render.first_bounce_rays =
    /// configured` (0: auto). Auto sends 2 where the horizons let most bounce rays skip the
    /// tree, so a second one costs little; measured on Bennu 512 x 512 (`bench --equal-error
    /// --first-bounce-rays K`, CPU s to 1 % / 0.5 % RMS): k = 1 0.25 / 0.62, k = 2 0.23 / 0.50,
    /// k = 4 0.28 / 0.54. Without horizons every bounce ray is traced in full: 1.
    pub fn first_bounce_rays(&self, configured: u32) -> u32 {
        Self::first_bounce_rays_with(configured, self.horizons.memory_bytes() > 0)
    }

    /// [`Self::first_bounce_rays`] as it is with (`horizons`) or without horizons, whatever
    /// this scene holds: a run that takes horizons only because the set-up cache makes them
    /// cheap keeps the images it renders without them.
    pub fn first_bounce_rays_with(configured: u32, horizons: bool) -> u32 {
        match configured {
            0 if horizons => 2,
            0 => 1,
            k => k,
        }
    }

    /// Bounds the horizon of every body face ([`crate::accel::horizon`]), so that bounce rays
    /// above it skip the tree; about 20 CPU-us per face.
    pub fn with_horizons(self) -> Self {
        let h = self.build_horizons();
        self.with_built_horizons(h)
    }

    /// The horizons [`Self::with_horizons`] attaches, built.
    pub fn build_horizons(&self) -> Horizons {
        Horizons::build(&self.body, &self.accel.body, self.accel.boulders.as_ref(), self.ray_offset_km)
    }

    /// Attaches horizons built for this scene before ([`Self::build_horizons`]).
    pub fn with_built_horizons(mut self, horizons: Horizons) -> Self {
        self.horizons = horizons;
        self
    }

    /// The albedo factor over the body (its faces and vertices those of the scene's mesh) and
    /// the boulders (by placement), with the bounce weights for the albedos it reaches.
    pub fn with_albedo(mut self, albedo: SurfaceAlbedo) -> Self {
        if !albedo.is_uniform() {
            let (lo, hi) = albedo.range();
            let law = &self.photometry;
            self.bounce_scale = BounceScale::new(law).with_albedo_range(law, law.albedo_at(lo), law.albedo_at(hi));
        }
        self.uniform_albedo = albedo.is_uniform().then(|| self.photometry.albedo());
        self.albedo = albedo;
        self
    }

    /// The scene with `coma` about the body (and, with one, the ellipsoid that bounds where
    /// the body's shadow can fall on it).
    pub fn with_coma(mut self, coma: Option<Coma>) -> Self {
        self.shadow_bound = coma.as_ref().and_then(|_| {
            let mut points: Vec<DVec3> = self.body.positions.iter().map(|p| p.as_dvec3()).collect();
            if let Some(b) = &self.accel.boulders {
                points.extend(b.box_corners().map(|c| c.as_dvec3()));
            }
            BoundingEllipsoid::holding(&points)
        });
        self.coma = coma;
        self
    }

    /// Adds relief finer than the mesh (bump) to the body's shading normals.

    pub fn with_relief(mut self, relief: Option<Relief>) -> Self {
        self.relief = relief;
        self
    }

    /// Closest surface on the ray with t in (t_min, t_max): distance and the point.
    #[inline]
    pub fn intersect(&self, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> Option<(f32, SurfacePoint)> {
        let hit = self.accel.intersect(origin, dir, t_min, t_max)?;
        Some((hit.t, self.surface_point(&hit, origin + dir * hit.t, dir.into())))
    }

    /// [`Self::intersect`], with which surface was hit (body, or boulder by placement index).
    #[inline]
    pub fn first_hit(&self, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> Option<(Hit, SurfacePoint)> {
        let hit = self.accel.intersect(origin, dir, t_min, t_max)?;
        Some((hit, self.surface_point(&hit, origin + dir * hit.t, dir.into())))
    }

    /// [`Self::intersect`] against gathered candidates only.
    #[inline]
    pub fn intersect_in(
        &self,
        c: &Candidates,
        origin: Vec3A,
        dir: Vec3A,
        t_min: f32,
        t_max: f32,
    ) -> Option<(f32, SurfacePoint)> {
        let hit = self.accel.intersect_in(c, origin, dir, t_min, t_max)?;
        Some((hit.t, self.surface_point(&hit, origin + dir * hit.t, dir.into())))
    }

    #[inline]
    pub fn occluded_in(&self, c: &Candidates, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> bool {
        self.accel.occluded_in(c, origin, dir, t_min, t_max)
    }

    #[inline]
    pub fn occluded(&self, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> bool {
        self.accel.occluded(origin, dir, t_min, t_max)
    }

    /// How the Sun's centre (unit direction `sun_dir`, body frame) lights `sp`. The shadow ray
    /// leaves as the integrator's do (offset along the facet normal); a point in a penumbra
    /// counts as shadowed when the disk's centre is hidden.
    pub fn sunlight(&self, sp: &SurfacePoint, sun_dir: Vec3) -> Sunlight {
        self.sunlight_with(sp, sun_dir, |origin, dir| self.occluded(origin, dir, 0.0, f32::INFINITY))
    }

    /// [`Self::sunlight`] with the shadow ray answered by `occluded(origin, dir)`, an
    /// accelerator that must agree with the full trees (the renderer's Sun grid).
    #[inline]
    pub fn sunlight_with(
        &self,
        sp: &SurfacePoint,
        sun_dir: Vec3,
        occluded: impl FnOnce(Vec3A, Vec3A) -> bool,
    ) -> Sunlight {
        if sp.n_shade.dot(sun_dir) <= 0.0 || sp.n_geom.dot(sun_dir) <= 0.0 {
            return Sunlight::Attached;
        }
        let leave = Vec3A::from(sp.p + sp.n_geom * self.ray_offset_km);
        if occluded(leave, sun_dir.into()) { Sunlight::Cast } else { Sunlight::Lit }
    }

    /// Shading frame at a hit; normals turned towards the incoming ray `dir`.
    #[inline]
    fn surface_point(&self, hit: &Hit, p: Vec3A, dir: Vec3) -> SurfacePoint {
        let (mesh, rotation, class) = match hit.surface {
            SurfaceId::Body => (&self.body, None, SurfaceClass::Body),
            SurfaceId::Boulder(i) => {
                let field = self.accel.boulders.as_ref().expect("a boulder hit implies boulders");
                let placement = &field.placements[i as usize];
                (&field.prototypes[placement.prototype as usize], Some(placement.rotation), SurfaceClass::Boulder)
            }
        };
        let f = mesh.triangles[hit.face as usize];
        let (i0, i1, i2) = (f[0] as usize, f[1] as usize, f[2] as usize);
        let (p0, p1, p2) = (mesh.positions[i0], mesh.positions[i1], mesh.positions[i2]);
        let mut n_geom = (p1 - p0).cross(p2 - p0).normalize_or_zero();
        let b0 = 1.0 - hit.b1 - hit.b2;
        let mut n_shade =
            (mesh.normals[i0] * b0 + mesh.normals[i1] * hit.b1 + mesh.normals[i2] * hit.b2).normalize_or(n_geom);
        // Prototype normals are in the prototype frame; a uniform scale leaves directions alone.
        if let Some(r) = rotation {
            n_geom = r * n_geom;
            n_shade = r * n_shade;
        } else if let Some(relief) = &self.relief {
            n_shade = relief.bump(p.into(), n_shade);
        }
        let from_outside = n_geom.dot(dir) <= 0.0;
        if !from_outside {
            n_geom = -n_geom;
        }
        if n_shade.dot(n_geom) < 0.0 {
            n_shade = -n_shade;
        }
        let horizon = match hit.surface {
            SurfaceId::Body if from_outside => self.horizons.sin(hit.face),
            _ => NO_BOUND,
        };
        let albedo = match self.uniform_albedo {
            Some(a) => a,
            None => {
                let factor = match hit.surface {
                    SurfaceId::Body => self.albedo.body(hit.face as usize, f, b0, hit.b1, hit.b2, p.into()),
                    SurfaceId::Boulder(i) => self.albedo.boulder(i as usize),
                };
                self.photometry.albedo_at(factor)
            }
        };
        SurfacePoint { p: p.into(), n_geom, n_shade, class, horizon, albedo }
    }

    /// Whether `p` (body frame, km) lies inside the closed body mesh (boulders aside): the
    /// first surface met along
    /// three fixed, mutually oblique directions is seen from behind in at least two of them.
    pub fn contains(&self, p: DVec3) -> bool {
        if p.length() > self.bounding_radius_km as f64 * 1.001 {
            return false;
        }
        const DIRS: [Vec3A; 3] = [
            Vec3A::new(0.577_350_3, 0.577_350_3, 0.577_350_3),
            Vec3A::new(-0.267_261_24, 0.534_522_5, -0.801_783_7),
            Vec3A::new(0.872_871_6, -0.218_217_9, -0.436_435_8),
        ];
        let o = p.as_vec3a();
        let inside_votes = DIRS
            .iter()
            .filter(|&&d| match self.accel.body.intersect(o, d, 0.0, f32::INFINITY) {
                None => false,
                Some(h) => {
                    let f = self.body.triangles[h.face as usize];
                    let (p0, p1, p2) = (
                        self.body.positions[f[0] as usize],
                        self.body.positions[f[1] as usize],
                        self.body.positions[f[2] as usize],
                    );
                    (p1 - p0).cross(p2 - p0).dot(d.into()) > 0.0
                }
            })
            .count();
        inside_votes >= 2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes::icosphere;

    fn ball(boulders: bool) -> Scene {
        let mut rng = crate::hash::Rng::new(2);
        let field = boulders.then(|| crate::accel::instances::scattered_on_unit_sphere(20, 0.02, 0.05, &mut rng));
        Scene::new(icosphere(1.0, 2), field, Photometry::Lambert { albedo: 0.2 })
    }

    #[test]
    fn horizons_are_built_when_they_pay_or_are_asked_for() {
        let (plain, rocky) = (ball(false), ball(true));
        let per_face = HORIZON_PAYBACK_SAMPLES * plain.body.face_count() as u64;
        assert!(plain.horizons_pay("auto", per_face));
        assert!(!plain.horizons_pay("auto", per_face - 1));
        // Boulders are bounded only by their boxes: auto leaves them out however long the run.
        assert!(!rocky.horizons_pay("auto", u64::MAX));
        assert!(rocky.horizons_pay("on", 0));
        assert!(!plain.horizons_pay("off", u64::MAX));
    }

    #[test]
    fn auto_sends_a_second_bounce_ray_only_where_horizons_skip_most() {
        let plain = ball(false);
        assert_eq!(plain.first_bounce_rays(0), 1);
        assert_eq!(plain.first_bounce_rays(3), 3);
        let with = plain.with_horizons();
        assert_eq!(with.first_bounce_rays(0), 2);
        assert_eq!(with.first_bounce_rays(1), 1);
    }
}
