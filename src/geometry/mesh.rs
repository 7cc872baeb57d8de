//! The triangle mesh every body is made of, and the clean-up that makes a file's raw triangles
//! safe to render: validation, welding, degenerate-face removal, orientation, normals.
//!
//! Frame and unit throughout: the body-fixed frame of the shape model, origin at the body
//! centre, km.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use glam::{DVec3, Vec3};

use crate::error::{Error, Result};

/// Vertices closer than this fraction of the bounding-box diagonal are one vertex. About one
/// f32 ulp at the body's size: it joins copies that a writer duplicated (OBJ groups, per-face
/// vertices) and rounding twins, and never two vertices a real model means to keep apart.
pub const WELD_TOLERANCE: f64 = 1e-7;

/// A triangle mesh in the body-fixed frame: positions in km, origin at the body centre.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Vertex positions, body frame, km.
    pub positions: Vec<Vec3>,
    /// Unit vertex normals (for smooth shading), body frame; same length as positions.
    pub normals: Vec<Vec3>,
    /// Faces as vertex indices, counter-clockwise seen from outside (right-hand normal points out).
    pub triangles: Vec<[u32; 3]>,
}

/// What [`Mesh::from_raw`] changed, for the log: a clean file reports all zeros and `false`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MeshReport {
    /// Input vertices merged into an earlier vertex at the same position.
    pub welded_vertices: usize,
    /// Faces removed because welding left them with a repeated vertex or zero area.
    pub dropped_faces: usize,
    /// Every face was reversed because the closed mesh had negative volume (inside out).
    pub flipped: bool,
    /// The cleaned mesh is closed (see [`Mesh::is_closed`]).
    pub closed: bool,
}

impl Mesh {
    /// Validate and clean raw data: refuse empty input, non-finite coordinates, indices out of
    /// range (Err naming `source` and the first offending vertex/face number, counted from 0);
    /// weld duplicate vertices (Euclidean distance at most [`WELD_TOLERANCE`] times the
    /// bounding-box diagonal, via a spatial hash, O(n), each vertex joining the first-seen
    /// vertex it is near); drop faces that become degenerate (repeated index or zero area);
    /// remove vertices no remaining face uses (so that the bounding radius and the normals see
    /// only the surface; not counted in the report); refuse if no face remains; if the mesh is closed and its
    /// signed volume is negative, flip every face (inside-out files exist); compute normals.
    ///
    /// `positions` are body frame, km. Output order is input order with removals (no hash
    /// order leaks into it), so the same input always gives the same mesh.
    pub fn from_raw(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>, source: &str) -> Result<(Mesh, MeshReport)> {
        Self::from_raw_traced(positions, triangles, source).map(|(mesh, report, _)| (mesh, report))
    }

    /// [`Self::from_raw`], with the input face each face of the mesh comes from (its corners
    /// in the input's order, or with corners 1 and 2 swapped when the report says `flipped`):
    /// what values a file gives per face corner follow the faces through it.
    pub fn from_raw_traced(
        positions: Vec<Vec3>,
        triangles: Vec<[u32; 3]>,
        source: &str,
    ) -> Result<(Mesh, MeshReport, Vec<u32>)> {
        if positions.is_empty() {
            return Err(Error::input(source, "the mesh has no vertices"));
        }
        if triangles.is_empty() {
            return Err(Error::input(source, "the mesh has no faces"));
        }
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            let p = positions[i];
            return Err(Error::input_at(
                source,
                format!("vertex {i}"),
                format!("non-finite coordinate ({}, {}, {})", p.x, p.y, p.z),
            ));
        }
        let n = positions.len();
        for (f, t) in triangles.iter().enumerate() {
            if let Some(&v) = t.iter().find(|&&v| v as usize >= n) {
                return Err(Error::input_at(
                    source,
                    format!("face {f}"),
                    format!("vertex index {v} out of range: the mesh has {n} vertices (numbered from 0)"),
                ));
            }
        }

        // The tolerance scales with the surface, so only vertices faces use may set it.
        let mut used = vec![false; n];
        for t in &triangles {
            for &v in t {
                used[v as usize] = true;
            }
        }
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for (p, _) in positions.iter().zip(&used).filter(|(_, u)| **u) {
            lo = lo.min(p.as_dvec3());
            hi = hi.max(p.as_dvec3());
        }
        let diagonal = (hi - lo).length();
        if !(diagonal > 0.0 && diagonal.is_finite()) {
            return Err(Error::input(source, "the mesh has zero area: all its vertices coincide"));
        }
        let eps = WELD_TOLERANCE * diagonal;
        let (remap, welded_positions) = weld(&positions, &used, lo, diagonal, eps);
        let used_count = used.iter().filter(|&&u| u).count();
        let welded_vertices = used_count - welded_positions.len();

        // Twice the area below eps^2 is zero at the resolution we weld at: such a face has no
        // usable normal.
        let min_twice_area = eps * eps;
        let mut kept = Vec::with_capacity(triangles.len());
        let mut sources = Vec::with_capacity(triangles.len());
        for (f, t) in triangles.iter().enumerate() {
            let t = t.map(|v| remap[v as usize]);
            if t[0] == t[1] || t[1] == t[2] || t[2] == t[0] {
                continue;
            }
            let [a, b, c] = t.map(|v| welded_positions[v as usize].as_dvec3());
            if (b - a).cross(c - a).length() <= min_twice_area {
                continue;
            }
            kept.push(t);
            sources.push(f as u32);
        }
        let dropped_faces = triangles.len() - kept.len();
        if kept.is_empty() {
            return Err(Error::input(
                source,
                format!("no face remains: all {} faces are degenerate (repeated vertex or zero area)", triangles.len()),
            ));
        }

        // Drop the vertices no kept face uses, keeping the order of the rest.
        let mut keep = vec![u32::MAX; welded_positions.len()];
        for t in &kept {
            for &v in t {
                keep[v as usize] = 0;
            }
        }
        let mut final_positions = Vec::with_capacity(welded_positions.len());
        for (slot, p) in keep.iter_mut().zip(&welded_positions) {
            if *slot == 0 {
                *slot = final_positions.len() as u32;
                final_positions.push(*p);
            }
        }
        for t in &mut kept {
            *t = t.map(|v| keep[v as usize]);
        }

        let mut mesh = Mesh { positions: final_positions, normals: Vec::new(), triangles: kept };
        let closed = mesh.is_closed();
        // Only a closed mesh has a meaningful inside; an open one keeps the file's orientation.
        let flipped = closed && mesh.signed_volume() < 0.0;
        if flipped {
            for t in &mut mesh.triangles {
                t.swap(1, 2);
            }
        }
        mesh.compute_normals();
        let report = MeshReport { welded_vertices, dropped_faces, flipped, closed };
        Ok((mesh, report, sources))
    }

    /// Angle-weighted vertex normals from face normals (robust to irregular tessellation: a
    /// vertex's normal does not tilt towards wherever the file happened to put more triangles).
    /// Unit vectors, body frame. A vertex whose weights cancel (none on a clean mesh) gets its
    /// radial direction, or +z at the origin.
    pub fn compute_normals(&mut self) {
        let mut sum = vec![DVec3::ZERO; self.positions.len()];
        for t in &self.triangles {
            let p = t.map(|v| self.positions[v as usize].as_dvec3());
            let Some(normal) = (p[1] - p[0]).cross(p[2] - p[0]).try_normalize() else {
                continue;
            };
            for k in 0..3 {
                let a = p[(k + 1) % 3] - p[k];
                let b = p[(k + 2) % 3] - p[k];
                // atan2 stays accurate for the very small and very obtuse angles acos loses.
                let angle = a.cross(b).length().atan2(a.dot(b));
                sum[t[k] as usize] += normal * angle;
            }
        }
        self.normals = sum
            .iter()
            .zip(&self.positions)
            .map(|(s, p)| match s.try_normalize() {
                Some(nrm) => nrm.as_vec3(),
                None => p.try_normalize().unwrap_or(Vec3::Z),
            })
            .collect();
    }

    /// Largest distance of a vertex from the origin (the body centre), km.
    pub fn bounding_radius(&self) -> f32 {
        self.positions.iter().map(|p| p.length()).fold(0.0, f32::max)
    }

    /// Signed enclosed volume, km^3: positive for a closed mesh with outward faces. Accumulated
    /// in f64 because millions of small tetrahedra of both signs cancel.
    pub fn signed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| self.positions[v as usize].as_dvec3());
                a.dot(b.cross(c))
            })
            .sum::<f64>()
            / 6.0
    }

    /// Surface area, km^2 (f64 accumulation).
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| self.positions[v as usize].as_dvec3());
                (b - a).cross(c - a).length()
            })
            .sum::<f64>()
            / 2.0
    }

    /// Every undirected edge is shared by exactly two faces that traverse it in opposite
    /// directions (so the surface has no holes, no flaps and one consistent orientation).
    /// False for a mesh without faces or with a face that repeats a vertex.
    pub fn is_closed(&self) -> bool {
        if self.triangles.is_empty() {
            return false;
        }
        // Each vertex's outgoing directed edges, grouped (CSR) and sorted: the reverse of an
        // edge is then a binary search among its end vertex's few edges. O(F log degree),
        // without a global sort or a hash map.
        let n = self.positions.len();
        let mut start = vec![0usize; n + 1];
        for t in &self.triangles {
            for &v in t {
                start[v as usize + 1] += 1;
            }
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut to = vec![0u32; 3 * self.triangles.len()];
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k] as usize, t[(k + 1) % 3]);
                if a == b as usize {
                    return false;
                }
                to[fill[a]] = b;
                fill[a] += 1;
            }
        }
        for a in 0..n {
            to[start[a]..start[a + 1]].sort_unstable();
        }
        for a in 0..n {
            let out = &to[start[a]..start[a + 1]];
            // A directed edge used twice means two faces on the same side of it.
            if out.windows(2).any(|w| w[0] == w[1]) {
                return false;
            }
            for &b in out {
                let b = b as usize;
                if to[start[b]..start[b + 1]].binary_search(&(a as u32)).is_err() {
                    return false;
                }
            }
        }
        true
    }

    /// Unit geometric normal of face `f` (right-hand rule on its vertex order), body frame;
    /// zero for a degenerate face.
    pub fn face_normal(&self, f: usize) -> Vec3 {
        let [a, b, c] = self.triangles[f].map(|v| self.positions[v as usize].as_dvec3());
        (b - a).cross(c - a).normalize_or_zero().as_vec3()
    }

    pub fn face_count(&self) -> usize {
        self.triangles.len()
    }

    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }
}

/// Welds the used vertices: returns, for every input vertex, its new index (`u32::MAX` for an
/// unused one) and the new positions in first-seen order.
///
/// Spatial hash on a grid aligned to the bounding box's low corner `lo`. The cell is a few
/// times finer than the typical vertex spacing, so a cell holds about one vertex; at least
/// 2 eps, so the eps-ball of a point touches at most two cells per axis; and at most 2^20 cells
/// per axis, so a cell packs into one u64 key. The map is only looked up, never iterated, so
/// its order cannot reach the output.
fn weld(positions: &[Vec3], used: &[bool], lo: DVec3, diagonal: f64, eps: f64) -> (Vec<u32>, Vec<Vec3>) {
    let used_count = used.iter().filter(|&&u| u).count();
    let spacing = diagonal / (used_count as f64).sqrt();
    let cell = (spacing / 8.0).max(2.0 * eps).max(diagonal / f64::from(1u32 << 20));
    let inv = 1.0 / cell;
    let max_cell = (diagonal * inv).ceil() as i64 + 1;
    let cell_of = |x: f64| ((x * inv).floor() as i64).clamp(0, max_cell);
    let key = |c: [i64; 3]| c[0] as u64 | (c[1] as u64) << 21 | (c[2] as u64) << 42;
    // Widened a little so floor() rounding at a cell boundary cannot hide a neighbour.
    let reach = eps * (1.0 + 1e-9) + diagonal * 1e-15;

    let mut heads: FastMap<u64, u32> = FastMap::with_capacity_and_hasher(used_count, Default::default());
    let mut next: Vec<u32> = Vec::with_capacity(used_count);
    let mut out: Vec<Vec3> = Vec::with_capacity(used_count);
    let mut remap = vec![u32::MAX; positions.len()];
    for (i, p) in positions.iter().enumerate() {
        if !used[i] {
            continue;
        }
        let q = p.as_dvec3() - lo;
        let lo_c = [q.x - reach, q.y - reach, q.z - reach].map(cell_of);
        let hi_c = [q.x + reach, q.y + reach, q.z + reach].map(cell_of);
        let mut best = u32::MAX;
        for cx in lo_c[0]..=hi_c[0] {
            for cy in lo_c[1]..=hi_c[1] {
                for cz in lo_c[2]..=hi_c[2] {
                    let mut r = heads.get(&key([cx, cy, cz])).copied().unwrap_or(u32::MAX);
                    while r != u32::MAX {
                        if r < best && (out[r as usize].as_dvec3() - p.as_dvec3()).length() <= eps {
                            best = r;
                        }
                        r = next[r as usize];
                    }
                }
            }
        }
        if best == u32::MAX {
            best = out.len() as u32;
            out.push(*p);
            let k = key([q.x, q.y, q.z].map(cell_of));
            next.push(heads.insert(k, best).unwrap_or(u32::MAX));
        }
        remap[i] = best;
    }
    (remap, out)
}

/// A hash map for integer keys that the geometry code only looks up: a fixed, fast mixer
/// instead of SipHash (no untrusted keys here, and no iteration order ever reaches output).
pub(crate) type FastMap<K, V> = HashMap<K, V, BuildHasherDefault<KeyHasher>>;

/// The murmur3 64-bit finalizer over the written words.
#[derive(Default, Clone, Copy)]
pub(crate) struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    fn write_u64(&mut self, x: u64) {
        let mut h = self.0.rotate_left(29) ^ x;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        h ^= h >> 33;
        self.0 = h;
    }

    fn write_u32(&mut self, x: u32) {
        self.write_u64(u64::from(x));
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube, 8 shared vertices, 12 outward faces.
    fn cube() -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let p = (0..8).map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32) - 0.5).collect();
        #[rustfmt::skip]
        let t = vec![
            [0, 2, 1], [1, 2, 3], // z = -0.5
            [4, 5, 6], [5, 7, 6], // z = +0.5
            [0, 1, 4], [1, 5, 4], // y = -0.5
            [2, 6, 3], [3, 6, 7], // y = +0.5
            [0, 4, 2], [2, 4, 6], // x = -0.5
            [1, 3, 5], [3, 7, 5], // x = +0.5
        ];
        (p, t)
    }

    fn input_message(e: Error) -> String {
        assert!(e.is_input(), "expected an input error, got {e}");
        e.to_string()
    }

    #[test]
    fn clean_cube_is_closed_outward_and_unchanged() {
        let (p, t) = cube();
        let (m, r) = Mesh::from_raw(p.clone(), t.clone(), "cube").unwrap();
        assert_eq!(r, MeshReport { closed: true, ..Default::default() });
        assert_eq!((m.positions, m.triangles.clone()), (p, t));
        let m = Mesh::from_raw(cube().0, cube().1, "cube").unwrap().0;
        assert!((m.signed_volume() - 1.0).abs() < 1e-12);
        assert!((m.area() - 6.0).abs() < 1e-12);
        assert_eq!(m.face_normal(0), Vec3::NEG_Z);
        assert_eq!(m.face_normal(11), Vec3::X);
        assert!((m.bounding_radius() - 0.75f32.sqrt()).abs() < 1e-6);
        // Angle weighting: each face of a corner contributes 90° (one right angle or two
        // 45° halves, whichever way its square is split), so the normal is the diagonal.
        for (n, p) in m.normals.iter().zip(&m.positions) {
            assert!((*n - p.normalize()).length() < 1e-6, "{n} vs {p}");
        }
    }

    #[test]
    fn welding_restores_shared_vertices_and_closedness() {
        // OBJ-like: every face with its own three vertices.
        let (p, t) = cube();
        let mut soup = Vec::new();
        let mut tris = Vec::new();
        for f in &t {
            let base = soup.len() as u32;
            soup.extend(f.iter().map(|&v| p[v as usize]));
            tris.push([base, base + 1, base + 2]);
        }
        // One copy off by a rounding error must join too.
        soup[5].x += 1e-8;
        let before = Mesh { positions: soup.clone(), normals: vec![], triangles: tris.clone() };
        assert!(!before.is_closed());
        let (m, r) = Mesh::from_raw(soup, tris, "soup").unwrap();
        assert_eq!(m.vertex_count(), 8);
        assert_eq!(m.face_count(), 12);
        assert_eq!(r.welded_vertices, 36 - 8);
        assert!(r.closed && m.is_closed() && !r.flipped);
        assert!((m.signed_volume() - 1.0).abs() < 1e-6);
        // First-seen order: vertex 0 of the soup is vertex 0 of the mesh, etc.
        assert_eq!(m.triangles[0], [0, 1, 2]);
    }

    #[test]
    fn inside_out_closed_mesh_is_flipped_back() {
        let (p, mut t) = cube();
        for f in &mut t {
            f.swap(0, 1);
        }
        let raw = Mesh { positions: p.clone(), normals: vec![], triangles: t.clone() };
        assert!(raw.is_closed() && raw.signed_volume() < 0.0);
        let (m, r) = Mesh::from_raw(p, t, "inverted").unwrap();
        assert!(r.flipped && r.closed);
        assert!(m.signed_volume() > 0.0);
        assert!(m.normals.iter().zip(&m.positions).all(|(n, p)| n.dot(*p) > 0.0));
    }

    #[test]
    fn open_square_keeps_orientation() {
        let p = vec![Vec3::new(-1., -1., 0.), Vec3::new(1., -1., 0.), Vec3::new(1., 1., 0.), Vec3::new(-1., 1., 0.)];
        let t = vec![[0, 2, 1], [0, 3, 2]]; // normal -z
        let (m, r) = Mesh::from_raw(p, t, "square").unwrap();
        assert!(!r.closed && !r.flipped);
        assert!(m.normals.iter().all(|n| *n == Vec3::NEG_Z));
    }

    #[test]
    fn degenerate_faces_and_their_vertices_are_dropped() {
        let (mut p, mut t) = cube();
        p.push(Vec3::new(0.25, -0.5, -0.5)); // 8: on edge 0-1
        p.push(Vec3::new(5.0, 5.0, 5.0)); // 9: never used
        p.push(p[3]); // 10: copy of 3
        t.push([0, 1, 8]); // zero area (collinear)
        t.push([2, 2, 3]); // repeated index
        t.push([3, 10, 1]); // repeated after welding
        let (m, r) = Mesh::from_raw(p, t, "dirty").unwrap();
        assert_eq!(r.dropped_faces, 3);
        assert_eq!(r.welded_vertices, 1);
        assert_eq!((m.vertex_count(), m.face_count()), (8, 12));
        assert!(r.closed);
        assert!((m.bounding_radius() - 0.75f32.sqrt()).abs() < 1e-6, "the stray vertex is gone");
    }

    #[test]
    fn bad_input_is_refused_with_source_and_place() {
        let (p, t) = cube();
        let msg = input_message(Mesh::from_raw(vec![], t.clone(), "a.obj").unwrap_err());
        assert!(msg.contains("a.obj") && msg.contains("no vertices"), "{msg}");
        let msg = input_message(Mesh::from_raw(p.clone(), vec![], "a.obj").unwrap_err());
        assert!(msg.contains("no faces"), "{msg}");
        let mut q = p.clone();
        q[6].y = f32::NAN;
        let msg = input_message(Mesh::from_raw(q, t.clone(), "a.obj").unwrap_err());
        assert!(msg.contains("a.obj: vertex 6") && msg.contains("non-finite"), "{msg}");
        let mut u = t.clone();
        u[4][2] = 8;
        let msg = input_message(Mesh::from_raw(p.clone(), u, "a.obj").unwrap_err());
        assert!(msg.contains("face 4") && msg.contains("index 8 out of range"), "{msg}");
        let msg = input_message(Mesh::from_raw(vec![Vec3::ONE; 3], vec![[0, 1, 2]], "b").unwrap_err());
        assert!(msg.contains("zero area"), "{msg}");
        let line = vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
        let msg = input_message(Mesh::from_raw(line, vec![[0, 1, 2]], "c").unwrap_err());
        assert!(msg.contains("no face remains"), "{msg}");
    }

    #[test]
    fn closedness_rejects_holes_flaps_and_mixed_orientation() {
        let (p, t) = cube();
        let mesh = |t: Vec<[u32; 3]>| Mesh { positions: p.clone(), normals: vec![], triangles: t };
        assert!(mesh(t.clone()).is_closed());
        assert!(!mesh(t[1..].to_vec()).is_closed(), "hole");
        let mut mixed = t.clone();
        mixed[3].swap(0, 1);
        assert!(!mesh(mixed).is_closed(), "one face reversed");
        let mut flap = t.clone();
        flap.push(t[0]);
        assert!(!mesh(flap).is_closed(), "an edge with three faces");
    }

    #[test]
    fn welding_is_deterministic_and_first_seen() {
        // Three points within tolerance of each other in a chain: each joins the first-seen
        // representative it is near, whatever the hash map does.
        let d = 1e-7f32;
        let p = vec![Vec3::ZERO, Vec3::new(0.6 * d, 0., 0.), Vec3::X, Vec3::Y, Vec3::new(0.3 * d, 0., 0.)];
        let t = vec![[0, 2, 3], [1, 2, 3], [4, 2, 3]];
        let (m, r) = Mesh::from_raw(p, t, "chain").unwrap();
        assert_eq!(r.welded_vertices, 2);
        assert_eq!(m.positions[0], Vec3::ZERO);
    }
}
