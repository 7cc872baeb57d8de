//! A 4-wide BVH with full-precision boxes, traversed four child boxes at a time.
//!
//! obvhs builds the tree (PLOC with reinsertion and SAH leaf collapse); this module collapses
//! its binary tree into 4-wide nodes and traverses them itself. Why not obvhs' own CWBVH
//! traversal: its nodes store child boxes as 8-bit offsets that are converted to float one
//! byte at a time on every visit, and it culls boxes closer than a fixed 1e-4 to the ray
//! origin; measured on Bennu (196,608 faces) this layout traces camera plus shadow rays about
//! twice as fast, and it has no distance below which it goes blind. The same tree serves
//! triangles (the body, boulder prototypes) and instances (the boulder field): leaves are
//! ranges of primitive slots and the caller tests them.

use glam::{Vec3A, Vec4};
use obvhs::{Boundable, BvhBuildParams, aabb::Aabb, bvh2::Bvh2, bvh2::builder::build_bvh2};

/// Largest number of primitives in a leaf.
const MAX_LEAF: u32 = 3;
const EMPTY: u32 = u32::MAX;
const LEAF_BIT: u32 = 1 << 31;
/// Traversal stack: three entries per level is the most a 4-wide tree can leave pending.
const STACK: usize = 192;

/// Four child boxes in SoA layout and what each child is: another node, a leaf (slot range)
/// or nothing.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct Node4 {
    min: [[f32; 4]; 3],
    max: [[f32; 4]; 3],
    /// Node index, or LEAF_BIT | (count - 1) << 27 | first slot, or EMPTY.
    child: [u32; 4],
}

impl Node4 {
    const BLANK: Node4 = Node4 { min: [[f32::INFINITY; 4]; 3], max: [[f32::NEG_INFINITY; 4]; 3], child: [EMPTY; 4] };
}

/// The four child boxes of a node, structure of arrays: `min[axis]` holds that axis' lower
/// bound for children 0..4. Empty children have min = +inf, max = -inf.
pub struct ChildBoxes {
    pub min: [Vec4; 3],
    pub max: [Vec4; 3],
}

/// Keeps, of `ids[start..]`, those whose own box (`bounds(id)`: min, max) `keep` accepts,
/// four at a time and in order. Leaves hold up to [`MAX_LEAF`] primitives and their box
/// covers all of them, so this trims what [`Bvh4::gather`] let through for a leaf box; many
/// rays then test a shorter list.
pub fn retain_by_box(
    ids: &mut Vec<u32>,
    start: usize,
    keep: impl Fn(&ChildBoxes) -> u32,
    bounds: impl Fn(u32) -> (Vec3A, Vec3A),
) {
    let mut kept = start;
    let mut i = start;
    while i < ids.len() {
        let n = (ids.len() - i).min(4);
        let mut boxes = ChildBoxes { min: [Vec4::INFINITY; 3], max: [Vec4::NEG_INFINITY; 3] };
        for k in 0..n {
            let (lo, hi) = bounds(ids[i + k]);
            for a in 0..3 {
                boxes.min[a][k] = lo[a];
                boxes.max[a][k] = hi[a];
            }
        }
        let mask = keep(&boxes);
        for k in 0..n {
            if mask & (1 << k) != 0 {
                ids[kept] = ids[i + k];
                kept += 1;
            }
        }
        i += n;
    }
    ids.truncate(kept);
}

/// A ray prepared for box tests: origin, reciprocal direction, and which box planes are near.
#[derive(Clone, Copy, Debug)]
pub struct BoxRay {
    origin: [Vec4; 3],
    inv: [Vec4; 3],
    neg: [bool; 3],
}

impl BoxRay {
    #[inline(always)]
    pub fn new(origin: Vec3A, dir: Vec3A) -> Self {
        // 1/0 is +-inf, which the slab test handles; NaNs from 0 * inf are dropped by the
        // argument order of max/min below.
        let inv = Vec3A::ONE / dir;
        BoxRay {
            origin: [Vec4::splat(origin.x), Vec4::splat(origin.y), Vec4::splat(origin.z)],
            inv: [Vec4::splat(inv.x), Vec4::splat(inv.y), Vec4::splat(inv.z)],
            neg: [dir.x < 0.0, dir.y < 0.0, dir.z < 0.0],
        }
    }
}

/// Entry distances of the four children and the mask of those the ray meets in (t_min, t_max).
#[inline(always)]
fn test4(n: &Node4, r: &BoxRay, t_min: f32, t_max: f32) -> (u32, Vec4) {
    let mut lo = Vec4::splat(t_min);
    let mut hi = Vec4::splat(t_max);
    for a in 0..3 {
        let (near, far) = if r.neg[a] { (n.max[a], n.min[a]) } else { (n.min[a], n.max[a]) };
        let t0 = (Vec4::from_array(near) - r.origin[a]) * r.inv[a];
        let t1 = (Vec4::from_array(far) - r.origin[a]) * r.inv[a];
        // max/min return their second argument when the first is NaN.
        lo = t0.max(lo);
        hi = t1.min(hi);
    }
    // Widen the far distance by a few ulps so rounding never drops a box the ray grazes
    // (Ize 2013, "Robust BVH ray traversal").
    let hi = hi * (1.0 + 4.0 * f32::EPSILON);
    (lo.cmple(hi).bitmask(), lo)
}

/// The tree over primitives with boxes; primitives are referred to by slot (leaf order).
#[derive(Clone, Debug)]
pub struct Bvh4 {
    nodes: Vec<Node4>,
    /// Primitive index at each slot: leaves cover contiguous slots.
    pub slots: Vec<u32>,
    pub bounds: Aabb,
}

impl Bvh4 {
    /// Builds over `prims` (at least one). Single threaded, so always the same tree.
    pub fn build<T: Boundable>(prims: &[T]) -> Self {
        let params = BvhBuildParams { max_prims_per_leaf: MAX_LEAF, ..BvhBuildParams::medium_build() };
        let b2 = build_bvh2(prims, params, &mut Default::default());
        let mut out = Bvh4 { nodes: Vec::new(), slots: b2.primitive_indices.clone(), bounds: b2.nodes[0].aabb };
        if b2.nodes[0].is_leaf() {
            let mut root = Node4::BLANK;
            set_child(&mut root, 0, &b2.nodes[0].aabb, leaf_code(b2.nodes[0].first_index, b2.nodes[0].prim_count));
            out.nodes.push(root);
        } else {
            let depth = out.collapse(&b2, 0);
            assert!(3 * depth < STACK, "BVH too deep ({depth} levels) for the traversal stack");
        }
        out
    }

    /// The tree as bytes (for the set-up cache): node count and slot count (u64), the bounds
    /// (6 f32), each node's boxes (24 f32) and children (4 u32), the slots (u32), little-endian.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut b = Vec::with_capacity(40 + 112 * self.nodes.len() + 4 * self.slots.len());
        b.extend_from_slice(&(self.nodes.len() as u64).to_le_bytes());
        b.extend_from_slice(&(self.slots.len() as u64).to_le_bytes());
        for x in self.bounds.min.to_array().into_iter().chain(self.bounds.max.to_array()) {
            b.extend_from_slice(&x.to_le_bytes());
        }
        for node in &self.nodes {
            for x in node.min.iter().chain(&node.max).flatten() {
                b.extend_from_slice(&x.to_le_bytes());
            }
            for c in node.child {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        for s in &self.slots {
            b.extend_from_slice(&s.to_le_bytes());
        }
        b
    }

    /// [`Self::to_bytes`]'s inverse for a tree over `prims` primitives; None unless the bytes
    /// are such a tree: every slot a primitive once, every leaf within the slots, every child
    /// node after its parent (so no walk can loop), every box finite or empty.
    pub fn from_bytes(b: &[u8], prims: usize) -> Option<Self> {
        let word = |i: usize| b.get(8 * i..8 * i + 8).map(|w| u64::from_le_bytes(w.try_into().unwrap()));
        let (nodes, slots) = (usize::try_from(word(0)?).ok()?, usize::try_from(word(1)?).ok()?);
        if slots != prims
            || nodes == 0
            || b.len() != 40usize.checked_add(nodes.checked_mul(112)?)?.checked_add(4 * slots)?
        {
            return None;
        }
        let f = |at: usize| f32::from_le_bytes(b[at..at + 4].try_into().unwrap());
        let u = |at: usize| u32::from_le_bytes(b[at..at + 4].try_into().unwrap());
        let bounds = Aabb { min: Vec3A::new(f(16), f(20), f(24)), max: Vec3A::new(f(28), f(32), f(36)) };
        let mut out = Bvh4 { nodes: Vec::with_capacity(nodes), slots: Vec::with_capacity(slots), bounds };
        for n in 0..nodes {
            let at = 40 + 112 * n;
            let mut node = Node4::BLANK;
            for axis in 0..3 {
                for k in 0..4 {
                    node.min[axis][k] = f(at + 4 * (4 * axis + k));
                    node.max[axis][k] = f(at + 48 + 4 * (4 * axis + k));
                }
            }
            for k in 0..4 {
                let code = u(at + 96 + 4 * k);
                let fine = match code {
                    EMPTY => true,
                    c if c & LEAF_BIT != 0 => {
                        let (first, count) = ((c & ((1 << 27) - 1)) as usize, ((c >> 27) & 0xf) as usize + 1);
                        first + count <= slots
                    }
                    c => (c as usize) > n && (c as usize) < nodes,
                };
                let boxed = (0..3).all(|a| !node.min[a][k].is_nan() && !node.max[a][k].is_nan());
                if !(fine && boxed) {
                    return None;
                }
                node.child[k] = code;
            }
            out.nodes.push(node);
        }
        let mut seen = vec![false; prims];
        for i in 0..slots {
            let s = u(40 + 112 * nodes + 4 * i) as usize;
            if s >= prims || std::mem::replace(&mut seen[s], true) {
                return None;
            }
            out.slots.push(s as u32);
        }
        Some(out)
    }

    /// Turns the binary subtree at `n2` into 4-wide nodes; returns the depth below it.
    fn collapse(&mut self, b2: &Bvh2, n2: usize) -> usize {
        let node = &b2.nodes[n2];
        let mut kids = vec![node.first_index as usize, node.first_index as usize + 1];
        // Open the largest inner child until there are four (greedy by surface area).
        while kids.len() < 4 {
            let Some(k) = kids
                .iter()
                .enumerate()
                .filter(|(_, c)| !b2.nodes[**c].is_leaf())
                .max_by(|a, b| b2.nodes[*a.1].aabb.half_area().total_cmp(&b2.nodes[*b.1].aabb.half_area()))
                .map(|(k, _)| k)
            else {
                break;
            };
            let c = kids.remove(k);
            kids.extend([b2.nodes[c].first_index as usize, b2.nodes[c].first_index as usize + 1]);
        }
        let me = self.nodes.len();
        self.nodes.push(Node4::BLANK);
        let mut depth = 0;
        for (k, &c) in kids.iter().enumerate() {
            let cn = &b2.nodes[c];
            let code = if cn.is_leaf() {
                leaf_code(cn.first_index, cn.prim_count)
            } else {
                let idx = self.nodes.len() as u32;
                depth = depth.max(self.collapse(b2, c));
                idx
            };
            let mut n = self.nodes[me];
            set_child(&mut n, k, &cn.aabb, code);
            self.nodes[me] = n;
        }
        depth + 1
    }

    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<Node4>() + self.slots.len() * 4
    }

    /// Closest hit: `test(slot, t_max)` returns the hit distance of the primitive in that slot
    /// if it is below `t_max`. Children are visited near to far and skipped once farther than
    /// the best hit. Returns the best distance (or `t_max`).
    #[inline(always)]
    pub fn closest(
        &self,
        ray: &BoxRay,
        t_min: f32,
        mut t_max: f32,
        mut test: impl FnMut(u32, f32) -> Option<f32>,
    ) -> f32 {
        let mut stack = Stack::<(u32, f32)>::new();
        stack.push((0, t_min));
        while let Some((idx, t_enter)) = stack.pop() {
            if t_enter > t_max {
                continue;
            }
            let node = &self.nodes[idx as usize];
            let (mask, t_near) = test4(node, ray, t_min, t_max);
            if mask == 0 {
                continue;
            }
            // Hit children sorted near to far (insertion sort of at most four).
            let mut hits = [(0u32, 0f32); 4];
            let mut count = 0;
            for (k, t) in t_near.to_array().into_iter().enumerate() {
                if mask & (1 << k) != 0 {
                    let mut j = count;
                    while j > 0 && hits[j - 1].1 > t {
                        hits[j] = hits[j - 1];
                        j -= 1;
                    }
                    hits[j] = (node.child[k], t);
                    count += 1;
                }
            }
            // Leaves now, nearest first, so a near hit shortens the ray for the rest; inner
            // nodes onto the stack farthest first, so the nearest is taken next.
            for &(code, t) in &hits[..count] {
                if code & LEAF_BIT != 0 && t <= t_max {
                    let (first, n) = leaf_range(code);
                    for s in first..first + n {
                        if let Some(t_hit) = test(s, t_max) {
                            t_max = t_max.min(t_hit);
                        }
                    }
                }
            }
            for &(code, t) in hits[..count].iter().rev() {
                if code & LEAF_BIT == 0 {
                    stack.push((code, t));
                }
            }
        }
        t_max
    }

    /// Every slot in a leaf whose box `keep` accepts (a mask over a node's four children),
    /// appended to `out` in traversal order; false (and `out` unusable) once more than
    /// `limit` slots would be collected.
    pub fn gather(&self, keep: impl Fn(&ChildBoxes) -> u32, out: &mut Vec<u32>, limit: usize) -> bool {
        let mut stack = Stack::<u32>::new();
        stack.push(0);
        while let Some(idx) = stack.pop() {
            let node = &self.nodes[idx as usize];
            let boxes = ChildBoxes { min: node.min.map(Vec4::from_array), max: node.max.map(Vec4::from_array) };
            let mask = keep(&boxes);
            for k in 0..4 {
                if mask & (1 << k) == 0 || node.child[k] == EMPTY {
                    continue;
                }
                let code = node.child[k];
                if code & LEAF_BIT != 0 {
                    let (first, n) = leaf_range(code);
                    if out.len() + n as usize > limit {
                        return false;
                    }
                    out.extend(first..first + n);
                } else {
                    stack.push(code);
                }
            }
        }
        true
    }

    /// Every leaf whose box `keep` accepts, handed to `leaf` (first slot, count) as the walk
    /// finds it, nearest first: `keep` returns the mask and each child's distance, and the
    /// walk goes down the nearest kept child next (so `keep` may tighten with what `leaf` has
    /// seen).
    pub fn visit_nearest(&self, mut keep: impl FnMut(&ChildBoxes) -> (u32, Vec4), mut leaf: impl FnMut(u32, u32)) {
        let mut stack = Stack::<u32>::new();
        stack.push(0);
        while let Some(idx) = stack.pop() {
            let node = &self.nodes[idx as usize];
            let boxes = ChildBoxes { min: node.min.map(Vec4::from_array), max: node.max.map(Vec4::from_array) };
            let (mask, dist) = keep(&boxes);
            let dist = dist.to_array();
            // The kept children by distance: keys of distance bits (non-negative floats order as
            // integers) and child, sorted by a network of four without branches.
            let mut key: [u64; 4] = std::array::from_fn(|k| {
                let kept = mask & (1 << k) != 0 && node.child[k] != EMPTY;
                if kept { (u64::from(dist[k].max(0.0).to_bits()) << 2) | k as u64 } else { u64::MAX }
            });
            for (i, j) in [(0, 1), (2, 3), (0, 2), (1, 3), (1, 2)] {
                let (a, b) = (key[i].min(key[j]), key[i].max(key[j]));
                key[i] = a;
                key[j] = b;
            }
            let count = key.iter().filter(|&&k| k != u64::MAX).count();
            for &k in &key[..count] {
                let code = node.child[(k & 3) as usize];
                if code & LEAF_BIT != 0 {
                    let (first, n) = leaf_range(code);
                    leaf(first, n);
                }
            }
            for &k in key[..count].iter().rev() {
                let code = node.child[(k & 3) as usize];
                if code & LEAF_BIT == 0 {
                    stack.push(code);
                }
            }
        }
    }

    /// Any hit: `test(slot)` says whether the primitive blocks the ray; stops at the first.
    #[inline(always)]
    pub fn any(&self, ray: &BoxRay, t_min: f32, t_max: f32, mut test: impl FnMut(u32) -> bool) -> bool {
        let mut stack = Stack::<u32>::new();
        stack.push(0);
        while let Some(idx) = stack.pop() {
            let node = &self.nodes[idx as usize];
            let (mask, _) = test4(node, ray, t_min, t_max);
            for k in 0..4 {
                if mask & (1 << k) == 0 {
                    continue;
                }
                let code = node.child[k];
                if code & LEAF_BIT != 0 {
                    let (first, n) = leaf_range(code);
                    if (first..first + n).any(&mut test) {
                        return true;
                    }
                } else {
                    stack.push(code);
                }
            }
        }
        false
    }
}

/// A fixed-size traversal stack that is not cleared on creation (a zeroed 1.5 kB array per ray
/// showed up as 4 % of the frame time). The build checks that the tree's depth fits.
struct Stack<T: Copy> {
    items: [std::mem::MaybeUninit<T>; STACK],
    len: usize,
}

impl<T: Copy> Stack<T> {
    #[inline(always)]
    fn new() -> Self {
        Stack { items: [const { std::mem::MaybeUninit::uninit() }; STACK], len: 0 }
    }

    #[inline(always)]
    fn push(&mut self, v: T) {
        self.items[self.len].write(v);
        self.len += 1;
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<T> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        // SAFETY: every slot below `len` was written by `push`.
        Some(unsafe { self.items[self.len].assume_init() })
    }
}

fn leaf_code(first: u32, count: u32) -> u32 {
    assert!((1..=16).contains(&count) && first < (1 << 27), "leaf of {count} at {first} does not fit");
    LEAF_BIT | ((count - 1) << 27) | first
}

#[inline(always)]
fn leaf_range(code: u32) -> (u32, u32) {
    (code & ((1 << 27) - 1), ((code >> 27) & 0xf) + 1)
}

fn set_child(n: &mut Node4, k: usize, b: &Aabb, code: u32) {
    for a in 0..3 {
        n.min[a][k] = b.min[a];
        n.max[a][k] = b.max[a];
    }
    n.child[k] = code;
}

#[cfg(test)]
mod tests {
    use super::*;
    use obvhs::triangle::Triangle;

    fn grid(n: usize) -> Vec<Triangle> {
        // A bumpy height field of 2 n^2 triangles over [0, n]^2.
        let h = |x: usize, y: usize| ((x * 7 + y * 13) % 5) as f32 * 0.1;
        let p = |x: usize, y: usize| Vec3A::new(x as f32, y as f32, h(x, y));
        let mut t = Vec::new();
        for y in 0..n {
            for x in 0..n {
                t.push(Triangle { v0: p(x, y), v1: p(x + 1, y), v2: p(x + 1, y + 1) });
                t.push(Triangle { v0: p(x, y), v1: p(x + 1, y + 1), v2: p(x, y + 1) });
            }
        }
        t
    }

    #[test]
    fn closest_and_any_hit_agree_with_brute_force() {
        let tris = grid(24);
        let bvh = Bvh4::build(&tris);
        assert_eq!(bvh.slots.len(), tris.len());
        let mut rng = crate::hash::Rng::new(12345);
        let mut rnd = || rng.unit_f32();
        for _ in 0..2000 {
            let o = Vec3A::new(rnd() * 30.0 - 3.0, rnd() * 30.0 - 3.0, 2.0 + rnd() * 3.0);
            let d = Vec3A::new(rnd() - 0.5, rnd() - 0.5, -rnd() - 0.05).normalize();
            let t_limit = if rnd() < 0.3 { rnd() * 4.0 } else { f32::INFINITY };
            let brute = tris
                .iter()
                .filter_map(|t| super::super::triangle::intersect_triangle(o, d, &[t.v0, t.v1, t.v2], 0.0, t_limit))
                .map(|h| h.t)
                .fold(f32::INFINITY, f32::min);
            let ray = BoxRay::new(o, d);
            let got = bvh.closest(&ray, 0.0, t_limit, |s, t_max| {
                let t = &tris[bvh.slots[s as usize] as usize];
                super::super::triangle::intersect_triangle(o, d, &[t.v0, t.v1, t.v2], 0.0, t_max).map(|h| h.t)
            });
            let found = got < t_limit;
            assert_eq!(found, brute.is_finite(), "{o:?} {d:?}");
            if found {
                assert_eq!(got, brute);
            }
            let any = bvh.any(&ray, 0.0, t_limit, |s| {
                let t = &tris[bvh.slots[s as usize] as usize];
                super::super::triangle::intersect_triangle(o, d, &[t.v0, t.v1, t.v2], 0.0, t_limit).is_some()
            });
            assert_eq!(any, brute.is_finite());
        }
    }

    #[test]
    fn a_single_primitive_and_axis_parallel_rays_work() {
        let tri = [Triangle { v0: Vec3A::ZERO, v1: Vec3A::X, v2: Vec3A::Y }];
        let bvh = Bvh4::build(&tri);
        // Direction exactly along -z: x and y reciprocals are infinite.
        let ray = BoxRay::new(Vec3A::new(0.25, 0.25, 1.0), Vec3A::NEG_Z);
        let t = bvh.closest(&ray, 0.0, f32::INFINITY, |_, _| Some(1.0));
        assert_eq!(t, 1.0);
        // Origin exactly on a box plane (x = 0) and parallel to it.
        let ray = BoxRay::new(Vec3A::new(0.0, 0.25, 1.0), Vec3A::NEG_Z);
        assert!(bvh.any(&ray, 0.0, f32::INFINITY, |_| true));
        let miss = BoxRay::new(Vec3A::new(2.0, 0.25, 1.0), Vec3A::NEG_Z);
        assert!(!bvh.any(&miss, 0.0, f32::INFINITY, |_| true));
    }
}
