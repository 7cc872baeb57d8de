//! One triangle mesh under its own tree, in the mesh's frame (km).
//!
//! Triangles are stored again in leaf order, so a leaf's triangles are contiguous in memory,
//! and tested with the watertight test.

use std::time::{Duration, Instant};

use glam::Vec3A;
use obvhs::{aabb::Aabb, triangle::Triangle};

use super::triangle::{ShearedRay, TriangleHit, dominant_axis};
use super::wide::{BoxRay, Bvh4, ChildBoxes, retain_by_box};
use crate::geometry::mesh::Mesh;

/// A bottom-level acceleration structure over one mesh.
pub struct MeshBvh {
    tree: Bvh4,
    /// Triangle vertices in slot (leaf) order, mesh frame, km.
    tris: Vec<[Vec3A; 3]>,
    /// Unit facet normal of each slot (right-hand rule on the vertex order: outward).
    facet_normals: Vec<Vec3A>,
    /// Every edge shared by two consistently oriented faces: a ray from outside always
    /// enters through a face whose normal opposes it.
    closed: bool,
    /// Wall time of the tree build.
    pub build_time: Duration,
}

/// Sorts `ids` by `key` (ties by id, so the order is the same whatever the input order) and
/// leaves the sorted keys in `keys`: each key computed once, the pairs sorted unstably.
pub fn sort_by_key(ids: &mut [u32], keys: &mut Vec<f32>, key: impl Fn(u32) -> f32) {
    keys.clear();
    // Short lists (a pixel's few candidates) by insertion, without an allocation.
    if ids.len() <= 16 {
        keys.extend(ids.iter().map(|&i| key(i)));
        for j in 1..ids.len() {
            let (k, id) = (keys[j], ids[j]);
            let mut i = j;
            while i > 0 && keys[i - 1].total_cmp(&k).then(ids[i - 1].cmp(&id)).is_gt() {
                keys[i] = keys[i - 1];
                ids[i] = ids[i - 1];
                i -= 1;
            }
            keys[i] = k;
            ids[i] = id;
        }
        return;
    }
    let mut pairs: Vec<(f32, u32)> = ids.iter().map(|&i| (key(i), i)).collect();
    pairs.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    keys.clear();
    for (slot, (k, i)) in ids.iter_mut().zip(pairs) {
        *slot = i;
        keys.push(k);
    }
}

/// Slots sorted by `keys` (their nearest projection on the rays' axis, km) and the ray's
/// `bias`: o . axis plus the rays' worst lead on the axis, so no slot is met before key - bias.
pub struct SortedSlots<'a> {
    pub slots: &'a [u32],
    pub keys: &'a [f32],
    pub bias: f32,
}

/// A hit on a mesh: the face (index in the source mesh) and where on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshHit {
    pub face: u32,
    pub tri: TriangleHit,
}

impl MeshBvh {
    pub fn build(mesh: &Mesh) -> Self {
        let start = Instant::now();
        let p = |i: u32| Vec3A::from(mesh.positions[i as usize]);
        let triangles: Vec<Triangle> =
            mesh.triangles.iter().map(|f| Triangle { v0: p(f[0]), v1: p(f[1]), v2: p(f[2]) }).collect();
        let tree = Bvh4::build(&triangles);
        let tris: Vec<[Vec3A; 3]> = tree
            .slots
            .iter()
            .map(|&i| {
                let t = &triangles[i as usize];
                [t.v0, t.v1, t.v2]
            })
            .collect();
        let facet_normals = tris.iter().map(|t| (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero()).collect();
        MeshBvh { tree, tris, facet_normals, closed: mesh.is_closed(), build_time: start.elapsed() }
    }

    /// The tree's own bytes ([`Bvh4::to_bytes`]): with the mesh they give the tree back.
    pub fn tree_bytes(&self) -> Vec<u8> {
        self.tree.to_bytes()
    }

    /// The tree over `mesh` stored by [`Self::tree_bytes`] (the set-up cache's); None unless
    /// the bytes are a tree over this many triangles.
    pub fn from_tree_bytes(mesh: &Mesh, bytes: &[u8]) -> Option<Self> {
        let start = Instant::now();
        let tree = Bvh4::from_bytes(bytes, mesh.triangles.len())?;
        let tris: Vec<[Vec3A; 3]> = tree
            .slots
            .iter()
            .map(|&i| mesh.triangles[i as usize].map(|v| Vec3A::from(mesh.positions[v as usize])))
            .collect();
        let facet_normals = tris.iter().map(|t| (t[1] - t[0]).cross(t[2] - t[0]).normalize_or_zero()).collect();
        Some(MeshBvh { tree, tris, facet_normals, closed: mesh.is_closed(), build_time: start.elapsed() })
    }

    /// Axis-aligned bounds of the mesh, km.
    pub fn bounds(&self) -> Aabb {
        self.tree.bounds
    }

    /// Bytes held by the tree and its leaf triangles.
    pub fn memory_bytes(&self) -> usize {
        self.tree.memory_bytes() + self.tris.len() * std::mem::size_of::<[Vec3A; 3]>()
    }

    /// Closest hit with t in (t_min, t_max); `dir` need not be unit (t is in its units).
    #[inline]
    pub fn intersect(&self, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> Option<MeshHit> {
        match dominant_axis(dir) {
            0 => self.closest::<0>(origin, dir, t_min, t_max),
            1 => self.closest::<1>(origin, dir, t_min, t_max),
            _ => self.closest::<2>(origin, dir, t_min, t_max),
        }
    }

    #[inline(always)]
    fn closest<const KZ: usize>(&self, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> Option<MeshHit> {
        let sheared = ShearedRay::<KZ>::new(origin, dir);
        let mut best: Option<(u32, TriangleHit)> = None;
        self.tree.closest(&BoxRay::new(origin, dir), t_min, t_max, |slot, t_far| {
            let h = sheared.intersect(&self.tris[slot as usize], t_min, t_far)?;
            best = Some((slot, h));
            Some(h.t)
        });
        best.map(|(slot, tri)| MeshHit { face: self.tree.slots[slot as usize], tri })
    }

    /// Whether anything lies on the ray with t in (t_min, t_max); stops at the first hit.
    ///
    /// Any-hit rays start outside every solid (on a surface, pushed off it along its normal,
    /// or at the camera), so on a closed mesh a face met from behind can only mean the start
    /// was pushed just inside, where a boulder meets the ground: such faces do not block.
    /// The per-pixel candidates leave these faces out too ([`Self::gather`]), and the two
    /// agree exactly.
    #[inline]
    pub fn occluded(&self, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> bool {
        match dominant_axis(dir) {
            0 => self.any::<0>(origin, dir, t_min, t_max),
            1 => self.any::<1>(origin, dir, t_min, t_max),
            _ => self.any::<2>(origin, dir, t_min, t_max),
        }
    }

    #[inline(always)]
    fn any<const KZ: usize>(&self, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> bool {
        let sheared = ShearedRay::<KZ>::new(origin, dir);
        self.tree.any(&BoxRay::new(origin, dir), t_min, t_max, |slot| self.blocks(&sheared, slot, dir, t_min, t_max))
    }

    /// Whether the triangle in `slot` blocks an any-hit ray (see [`Self::occluded`]).
    #[inline(always)]
    fn blocks<const KZ: usize>(&self, ray: &ShearedRay<KZ>, slot: u32, dir: Vec3A, t_min: f32, t_max: f32) -> bool {
        ray.intersect(&self.tris[slot as usize], t_min, t_max).is_some()
            && !(self.closed && self.facet_normals[slot as usize].dot(dir) > 0.0)
    }

    /// Slots of the triangles whose boxes `keep` accepts (see [`Bvh4::gather`]). With `facing`
    /// = (axis, sine of the rays' spread about it) and a closed mesh, triangles that every ray
    /// would meet from behind are left out: from outside a closed surface the first hit is
    /// always entering, through a face whose normal opposes the ray.
    pub fn gather(
        &self,
        keep: impl Fn(&ChildBoxes) -> u32,
        facing: Option<(Vec3A, f32)>,
        out: &mut Vec<u32>,
        limit: usize,
    ) -> bool {
        let start = out.len();
        // Collect generously (culling comes after), then trim to the limit.
        if !self.tree.gather(&keep, out, limit * 4) {
            return false;
        }
        if let (Some((axis, spread)), true) = (facing, self.closed) {
            let mut kept = start;
            for i in start..out.len() {
                let slot = out[i];
                if self.facet_normals[slot as usize].dot(axis) <= spread {
                    out[kept] = slot;
                    kept += 1;
                }
            }
            out.truncate(kept);
        }
        retain_by_box(out, start, keep, |slot| {
            let t = &self.tris[slot as usize];
            (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2]))
        });
        out.len() - start <= limit
    }

    /// Closest hit among the triangles in `slots` (from [`Self::gather`]).
    #[inline]
    pub fn intersect_slots(&self, slots: &[u32], origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> Option<MeshHit> {
        match dominant_axis(dir) {
            0 => self.closest_in::<0>(slots, origin, dir, t_min, t_max),
            1 => self.closest_in::<1>(slots, origin, dir, t_min, t_max),
            _ => self.closest_in::<2>(slots, origin, dir, t_min, t_max),
        }
    }

    #[inline(always)]
    fn closest_in<const KZ: usize>(
        &self,
        slots: &[u32],
        origin: Vec3A,
        dir: Vec3A,
        t_min: f32,
        mut t_max: f32,
    ) -> Option<MeshHit> {
        let sheared = ShearedRay::<KZ>::new(origin, dir);
        let mut best = None;
        for &slot in slots {
            if let Some(h) = sheared.intersect(&self.tris[slot as usize], t_min, t_max) {
                t_max = h.t;
                best = Some(MeshHit { face: self.tree.slots[slot as usize], tri: h });
            }
        }
        best
    }

    /// Sorts `slots` by the nearest projection of their triangles on `axis`, writing that
    /// projection (km) into `keys`: a ray along `axis` from o cannot meet slot i before
    /// t = keys[i] - o . axis (less the spread of the rays about the axis).
    pub fn sort_along(&self, slots: &mut [u32], keys: &mut Vec<f32>, axis: Vec3A) {
        let key = |s: u32| {
            let t = &self.tris[s as usize];
            t[0].dot(axis).min(t[1].dot(axis)).min(t[2].dot(axis))
        };
        sort_by_key(slots, keys, key);
    }

    /// Closest hit among sorted slots, stopping once a slot's key less `sorted.bias` exceeds
    /// the best hit (see [`Self::sort_along`]).
    #[inline]
    pub fn intersect_sorted(
        &self,
        sorted: &SortedSlots,
        origin: Vec3A,
        dir: Vec3A,
        t_min: f32,
        t_max: f32,
    ) -> Option<MeshHit> {
        #[inline(always)]
        fn run<const KZ: usize>(
            b: &MeshBvh,
            sorted: &SortedSlots,
            o: Vec3A,
            d: Vec3A,
            t_min: f32,
            mut t_max: f32,
        ) -> Option<MeshHit> {
            let sheared = ShearedRay::<KZ>::new(o, d);
            let mut best = None;
            for (&slot, &key) in sorted.slots.iter().zip(sorted.keys) {
                if key - sorted.bias > t_max {
                    break;
                }
                if let Some(h) = sheared.intersect(&b.tris[slot as usize], t_min, t_max) {
                    t_max = h.t;
                    best = Some(MeshHit { face: b.tree.slots[slot as usize], tri: h });
                }
            }
            best
        }
        match dominant_axis(dir) {
            0 => run::<0>(self, sorted, origin, dir, t_min, t_max),
            1 => run::<1>(self, sorted, origin, dir, t_min, t_max),
            _ => run::<2>(self, sorted, origin, dir, t_min, t_max),
        }
    }

    /// Whether a triangle in `slots` blocks the ray (faces met from behind do not, as in
    /// [`Self::occluded`]).
    #[inline]
    pub fn occluded_slots(&self, slots: &[u32], origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> bool {
        fn any<const KZ: usize>(b: &MeshBvh, slots: &[u32], o: Vec3A, d: Vec3A, t_min: f32, t_max: f32) -> bool {
            let sheared = ShearedRay::<KZ>::new(o, d);
            slots.iter().any(|&s| b.blocks(&sheared, s, d, t_min, t_max))
        }
        match dominant_axis(dir) {
            0 => any::<0>(self, slots, origin, dir, t_min, t_max),
            1 => any::<1>(self, slots, origin, dir, t_min, t_max),
            _ => any::<2>(self, slots, origin, dir, t_min, t_max),
        }
    }

    /// The tree over the slots.
    pub(super) fn tree(&self) -> &Bvh4 {
        &self.tree
    }

    /// The triangle in `slot` (mesh frame, km).
    pub(super) fn slot_triangle(&self, slot: u32) -> &[Vec3A; 3] {
        &self.tris[slot as usize]
    }

    /// Whether the triangle in `slot` blocks an any-hit ray (as in [`Self::occluded`]).
    #[inline]
    pub(super) fn blocks_ray(&self, slot: u32, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> bool {
        match dominant_axis(dir) {
            0 => self.blocks(&ShearedRay::<0>::new(origin, dir), slot, dir, t_min, t_max),
            1 => self.blocks(&ShearedRay::<1>::new(origin, dir), slot, dir, t_min, t_max),
            _ => self.blocks(&ShearedRay::<2>::new(origin, dir), slot, dir, t_min, t_max),
        }
    }

    /// Unit outward facet normal of the triangle in `slot`.
    pub(super) fn facet_normal(&self, slot: u32) -> Vec3A {
        self.facet_normals[slot as usize]
    }

    /// Whether the mesh is closed (faces met from behind are never a first hit from outside).
    pub(super) fn is_closed(&self) -> bool {
        self.closed
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes::potato;

    #[test]
    fn a_tree_read_back_from_its_bytes_is_the_tree_built() {
        let mesh = potato(1.0, [1.0, 0.8, 0.6], 0.3, 7, 4);
        let built = MeshBvh::build(&mesh);
        let bytes = built.tree_bytes();
        let read = MeshBvh::from_tree_bytes(&mesh, &bytes).expect("a tree over this mesh");
        assert_eq!(read.tree_bytes(), bytes);
        assert_eq!(read.tris, built.tris);
        assert_eq!(read.facet_normals, built.facet_normals);
        assert_eq!(read.closed, built.closed);
        // The same hits, bit for bit, for rays from all round.
        let mut rng = crate::hash::Rng::new(3);
        for _ in 0..2000 {
            let mut v = || Vec3A::new(rng.unit_f32() - 0.5, rng.unit_f32() - 0.5, rng.unit_f32() - 0.5);
            let (o, d) = (3.0 * v().normalize(), v());
            let key =
                |h: Option<MeshHit>| h.map(|h| (h.face, h.tri.t.to_bits(), h.tri.b1.to_bits(), h.tri.b2.to_bits()));
            let dir = d - o * 0.3;
            assert_eq!(
                key(built.intersect(o, dir, 0.0, f32::INFINITY)),
                key(read.intersect(o, dir, 0.0, f32::INFINITY))
            );
        }
    }

    #[test]
    fn bytes_that_are_not_a_tree_over_the_mesh_are_refused() {
        let mesh = potato(1.0, [1.0, 0.8, 0.6], 0.3, 7, 3);
        let bytes = MeshBvh::build(&mesh).tree_bytes();
        let other = potato(1.0, [1.0, 0.8, 0.6], 0.3, 7, 2);
        assert!(MeshBvh::from_tree_bytes(&other, &bytes).is_none(), "a tree over another triangle count");
        assert!(MeshBvh::from_tree_bytes(&mesh, &bytes[..bytes.len() - 4]).is_none(), "truncated");
        let nodes = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let slots_at = 40 + 112 * nodes;
        // A slot repeated (a triangle twice, another never).
        let mut twice = bytes.clone();
        let first: [u8; 4] = twice[slots_at..slots_at + 4].try_into().unwrap();
        twice[slots_at + 4..slots_at + 8].copy_from_slice(&first);
        assert!(MeshBvh::from_tree_bytes(&mesh, &twice).is_none(), "a repeated slot");
        // The root's first child pointing back at the root (a walk that never ends).
        let mut looped = bytes.clone();
        let child_at = 40 + 96;
        let code = u32::from_le_bytes(looped[child_at..child_at + 4].try_into().unwrap());
        assert_eq!(code & (1 << 31), 0, "the root's first child is a node");
        looped[child_at..child_at + 4].copy_from_slice(&0u32.to_le_bytes());
        assert!(MeshBvh::from_tree_bytes(&mesh, &looped).is_none(), "a loop");
        // A leaf past the slots.
        let mut past = bytes;
        let last = mesh.triangles.len() as u32 - 1;
        past[child_at..child_at + 4].copy_from_slice(&((1u32 << 31) | (2 << 27) | last).to_le_bytes());
        assert!(MeshBvh::from_tree_bytes(&mesh, &past).is_none(), "a leaf past the end");
    }
}
