//! The second level: many placed copies of a few prototype meshes (the boulder field).
//!
//! Each prototype is stored once with its own tree; an instance is a similarity transform
//! (rotation, uniform scale, translation) and a prototype id. A tree over the instances'
//! body-frame boxes finds the instances a ray meets; the ray is carried into each one's
//! prototype frame (direction not renormalised, so distances stay body-frame km) and traced
//! against the prototype's tree. 300,000 boulders cost 300,000 transforms, not 300,000 meshes.

use glam::{Affine3A, Quat, Vec3, Vec3A};
use obvhs::{Boundable, aabb::Aabb};

use super::blas::{MeshBvh, MeshHit, SortedSlots};
use super::wide::{BoxRay, Bvh4, ChildBoxes, retain_by_box};
use crate::geometry::mesh::Mesh;

/// A placed copy of a prototype: `p_body = rotation * (scale * p_proto) + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    pub prototype: u32,
    /// Rotation of the prototype frame into the body frame.
    pub rotation: Quat,
    /// Uniform scale, km per prototype unit.
    pub scale: f32,
    /// Position of the prototype origin in the body frame, km.
    pub translation: Vec3,
}

/// A hit on an instance: which one, and the hit on its prototype.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InstanceHit {
    pub instance: u32,
    pub hit: MeshHit,
}

struct InstanceBox(Aabb);

impl Boundable for InstanceBox {
    fn aabb(&self) -> Aabb {
        self.0
    }
}

/// Prototypes, placements, and the tree over the placements.
pub struct InstanceField {
    /// Prototype meshes in their own frame (km per unit = 1) and their trees.
    pub prototypes: Vec<Mesh>,
    proto_bvh: Vec<MeshBvh>,
    pub placements: Vec<Placement>,
    /// Body-to-prototype transform of each placement.
    proto_from_body: Vec<Affine3A>,
    tree: Option<Bvh4>,
    /// Bounding sphere of each placement (centre, radius), body frame, km.
    spheres: Vec<(Vec3, f32)>,
    /// Box of each placement (min, max), body frame, km.
    boxes: Vec<(Vec3A, Vec3A)>,
    /// Largest distance of any instance surface from the body centre, km.
    pub bounding_radius_km: f32,
}

impl InstanceField {
    /// The corners of every placement's box, body frame, km (what holds all the boulders).
    pub fn box_corners(&self) -> impl Iterator<Item = Vec3A> + '_ {
        self.boxes.iter().flat_map(|(lo, hi)| {
            (0..8).map(move |k| {
                Vec3A::new(
                    if k & 1 == 0 { lo.x } else { hi.x },
                    if k & 2 == 0 { lo.y } else { hi.y },
                    if k & 4 == 0 { lo.z } else { hi.z },
                )
            })
        })
    }

    pub fn new(prototypes: Vec<Mesh>, placements: Vec<Placement>) -> Self {
        let proto_bvh: Vec<MeshBvh> = prototypes.iter().map(MeshBvh::build).collect();
        let proto_radius: Vec<f32> = prototypes.iter().map(|m| m.bounding_radius()).collect();
        let body_from: Vec<Affine3A> = placements
            .iter()
            .map(|p| Affine3A::from_scale_rotation_translation(Vec3::splat(p.scale), p.rotation, p.translation))
            .collect();
        let boxes: Vec<InstanceBox> = placements
            .iter()
            .zip(&body_from)
            .map(|(p, m)| {
                let b = proto_bvh[p.prototype as usize].bounds();
                let mut out = Aabb::empty();
                for k in 0..8 {
                    let c = Vec3A::new(
                        if k & 1 == 0 { b.min.x } else { b.max.x },
                        if k & 2 == 0 { b.min.y } else { b.max.y },
                        if k & 4 == 0 { b.min.z } else { b.max.z },
                    );
                    out.extend(m.transform_point3a(c));
                }
                InstanceBox(out)
            })
            .collect();
        let spheres: Vec<(Vec3, f32)> =
            placements.iter().map(|p| (p.translation, p.scale * proto_radius[p.prototype as usize])).collect();
        let bounding_radius_km = spheres.iter().map(|(c, r)| c.length() + r).fold(0.0f32, f32::max);
        let tree = (!boxes.is_empty()).then(|| Bvh4::build(&boxes));
        let boxes = boxes.iter().map(|b| (b.0.min, b.0.max)).collect();
        InstanceField {
            prototypes,
            proto_bvh,
            proto_from_body: body_from.iter().map(|m| m.inverse()).collect(),
            placements,
            tree,
            spheres,
            boxes,
            bounding_radius_km,
        }
    }

    /// The box of placement `i` (min, max), body frame, km.
    pub fn placement_box(&self, i: u32) -> (Vec3A, Vec3A) {
        self.boxes[i as usize]
    }

    pub fn len(&self) -> usize {
        self.placements.len()
    }

    pub fn is_empty(&self) -> bool {
        self.placements.is_empty()
    }

    pub fn memory_bytes(&self) -> usize {
        self.tree.as_ref().map_or(0, |t| t.memory_bytes())
            + self.proto_bvh.iter().map(|b| b.memory_bytes()).sum::<usize>()
            + self.placements.len()
                * (std::mem::size_of::<Placement>()
                    + std::mem::size_of::<Affine3A>()
                    + std::mem::size_of::<(Vec3, f32)>()
                    + std::mem::size_of::<(Vec3A, Vec3A)>())
    }

    /// Whether the ray passes the instance's bounding sphere within (t_min, t_max): a few
    /// multiplications that spare the transform and the prototype's traversal for most of the
    /// candidates a box test lets through.
    #[inline(always)]
    fn may_hit(&self, i: u32, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> bool {
        let (c, r) = self.spheres[i as usize];
        let oc = Vec3A::from(c) - origin;
        let dd = dir.length_squared();
        let along = oc.dot(dir);
        let miss2 = oc.length_squared() * dd - along * along; // |oc x dir|^2
        let slack = 1.0 + 1e-4;
        if miss2 > r * r * dd * slack {
            return false;
        }
        // Distances along dir (in its units) of the sphere's near and far sides.
        let half = ((r * r * dd * slack - miss2).max(0.0)).sqrt();
        (along + half) / dd > t_min && (along - half) / dd < t_max
    }

    /// Closest hit on one instance.
    #[inline]
    fn hit_instance(&self, i: u32, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> Option<InstanceHit> {
        if !self.may_hit(i, origin, dir, t_min, t_max) {
            return None;
        }
        let m = &self.proto_from_body[i as usize];
        let o = m.transform_point3a(origin);
        let d = m.transform_vector3a(dir);
        let p = self.placements[i as usize].prototype as usize;
        self.proto_bvh[p].intersect(o, d, t_min, t_max).map(|hit| InstanceHit { instance: i, hit })
    }

    #[inline]
    fn blocks(&self, i: u32, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> bool {
        if !self.may_hit(i, origin, dir, t_min, t_max) {
            return false;
        }
        let m = &self.proto_from_body[i as usize];
        let p = self.placements[i as usize].prototype as usize;
        self.proto_bvh[p].occluded(m.transform_point3a(origin), m.transform_vector3a(dir), t_min, t_max)
    }

    /// Closest instance hit with t in (t_min, t_max), t in body-frame km along `dir`.
    #[inline]
    pub fn intersect(&self, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> Option<InstanceHit> {
        let tree = self.tree.as_ref()?;
        let mut best = None;
        tree.closest(&BoxRay::new(origin, dir), t_min, t_max, |slot, t_far| {
            let h = self.hit_instance(tree.slots[slot as usize], origin, dir, t_min, t_far)?;
            best = Some(h);
            Some(h.hit.tri.t)
        });
        best
    }

    #[inline]
    pub fn occluded(&self, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> bool {
        let Some(tree) = self.tree.as_ref() else { return false };
        tree.any(&BoxRay::new(origin, dir), t_min, t_max, |slot| {
            self.blocks(tree.slots[slot as usize], origin, dir, t_min, t_max)
        })
    }

    /// Instance ids whose own boxes `keep` accepts (see [`Bvh4::gather`]).
    pub fn gather(&self, keep: impl Fn(&ChildBoxes) -> u32, out: &mut Vec<u32>, limit: usize) -> bool {
        let Some(tree) = self.tree.as_ref() else { return true };
        let start = out.len();
        if !tree.gather(&keep, out, limit) {
            return false;
        }
        for s in &mut out[start..] {
            *s = tree.slots[*s as usize];
        }
        retain_by_box(out, start, keep, |i| self.boxes[i as usize]);
        true
    }

    /// Sorts listed instances by the nearest projection of their bounding sphere on `axis`,
    /// writing it (km) into `keys` (see [`Self::intersect_sorted`]).
    pub fn sort_along(&self, ids: &mut [u32], keys: &mut Vec<f32>, axis: Vec3A) {
        let key = |i: u32| {
            let (c, r) = self.spheres[i as usize];
            Vec3A::from(c).dot(axis) - r
        };
        super::blas::sort_by_key(ids, keys, key);
    }

    /// Closest hit among sorted instances (`sorted.slots` holds instance ids), stopping once
    /// a key less `sorted.bias` exceeds the best hit.
    #[inline]
    pub fn intersect_sorted(
        &self,
        sorted: &SortedSlots,
        origin: Vec3A,
        dir: Vec3A,
        t_min: f32,
        mut t_max: f32,
    ) -> Option<InstanceHit> {
        let mut best = None;
        for (&i, &key) in sorted.slots.iter().zip(sorted.keys) {
            if key - sorted.bias > t_max {
                break;
            }
            if let Some(h) = self.hit_instance(i, origin, dir, t_min, t_max) {
                t_max = h.hit.tri.t;
                best = Some(h);
            }
        }
        best
    }

    /// Closest hit among the listed instances.
    #[inline]
    pub fn intersect_listed(
        &self,
        ids: &[u32],
        origin: Vec3A,
        dir: Vec3A,
        t_min: f32,
        mut t_max: f32,
    ) -> Option<InstanceHit> {
        let mut best = None;
        for &i in ids {
            if let Some(h) = self.hit_instance(i, origin, dir, t_min, t_max) {
                t_max = h.hit.tri.t;
                best = Some(h);
            }
        }
        best
    }

    #[inline]
    pub fn occluded_listed(&self, ids: &[u32], origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> bool {
        ids.iter().any(|&i| self.blocks(i, origin, dir, t_min, t_max))
    }
}

/// For tests: `n` icosphere boulders centred on the unit sphere at random, scaled `min` to
/// `max`, each turned about z by its own azimuth.
#[cfg(test)]
pub(crate) fn scattered_on_unit_sphere(n: usize, min: f32, max: f32, rng: &mut crate::hash::Rng) -> InstanceField {
    let placements = (0..n)
        .map(|_| {
            let z = 2.0 * rng.unit_f32() - 1.0;
            let phi = std::f32::consts::TAU * rng.unit_f32();
            let r = (1.0 - z * z).sqrt();
            Placement {
                prototype: 0,
                rotation: Quat::from_rotation_z(phi),
                scale: min + (max - min) * rng.unit_f32(),
                translation: Vec3::new(r * phi.cos(), r * phi.sin(), z),
            }
        })
        .collect();
    InstanceField::new(vec![crate::geometry::shapes::icosphere(1.0, 1)], placements)
}
