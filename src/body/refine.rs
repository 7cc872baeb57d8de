//! Conforming local refinement of a shape model by longest-edge bisection (Rivara's LEPP
//! algorithm), so that craters smaller than the model's resolution get a finer mesh around
//! them and nowhere else.
//!
//! Frame and unit throughout: the body-fixed frame of the shape model, origin at the body
//! centre, km.

use glam::{DVec3, Vec3};

use crate::geometry::mesh::{FastMap, Mesh};

/// What [`refine`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RefineReport {
    /// Edges bisected, which is the number of vertices added.
    pub splits: usize,
    /// Faces in the result.
    pub faces: usize,
    /// Refinement stopped because the next split would have exceeded `max_faces`.
    pub capped: bool,
    /// Faces of the result that still have an edge longer than its target: 0 unless `capped`,
    /// or unless the refinement ran into an edge it must not split (one shared by more than
    /// two faces, whose other faces it cannot follow, or one too short for an f32 midpoint).
    pub unresolved: usize,
}

/// Neighbour marks in place of a face index: no face across (a boundary edge; splitting it
/// needs no partner), or several (a non-manifold edge, never split).
const BOUNDARY: u32 = u32::MAX;
const LOCKED: u32 = u32::MAX - 1;

/// Splits edges until every edge whose midpoint m satisfies `target(m)` = `Some(len)` is no
/// longer than `len` (km; m in km, body frame; `None`: no demand there), by longest-edge
/// bisection: a face with an edge that is too long has its *longest* edge split at the
/// midpoint, together with the face on the other side of that edge; if that edge is not the
/// longest of the other face, the other face's longest edge is split first, and so on along
/// the longest-edge propagation path (Rivara 1997). So the mesh stays conforming (no
/// T-junctions; closed stays closed), every face keeps its orientation, and no angle falls
/// below half the smallest input angle (Rosenberg and Stenger 1975). Paths run only a face or
/// two beyond the region on a reasonably even mesh.
///
/// The demand is read at edge midpoints only: a region narrower than the edges around it can
/// fall between midpoints and be missed, so widen it by the local edge length.
///
/// Ties between edges of equal length are broken by vertex index, so the longest edge of a
/// face is the same seen from either side and the propagation always terminates.
///
/// New vertices sit at the edge midpoints (computed in f64, rounded to nearest f32; the caller
/// displaces afterwards), so the surface, its area and its enclosed volume are the input's up
/// to that rounding: half an ulp off the facets, about 1e-11 relative in volume on a real
/// model, up to 1e-8 when a very coarse mesh is refined tenfold. Their normals are the
/// normalized mean of the edge's end normals (the caller recomputes later); if the input has
/// no normals (a length other than the positions'), the result gets angle-weighted ones
/// ([`Mesh::compute_normals`]). Old vertices keep their indices and new ones are appended; a
/// split face keeps its index for one half and the other half is appended, so faces that were
/// not split keep their index too.
///
/// `max_faces` bounds the result: refinement stops before the split that would exceed it
/// (`capped` in the report; the mesh is conforming after every split, so also then). If the
/// input already has `max_faces` faces or more, nothing is split. Nothing depends on hash-map
/// order: the same input and target give bit-identical output.
///
/// Faces are checked in index order, then the halves as they are made; each check evaluates
/// `target` at the face's three edge midpoints, so `target` should be cheap (it is called
/// from this thread only; `Sync` leaves room for a parallel scan). An edge shared by more than
/// two faces, and every edge of a face that repeats a vertex, is never split (the report
/// counts the faces that leaves too coarse).
pub fn refine(mesh: &Mesh, target: impl Fn(Vec3) -> Option<f32> + Sync, max_faces: usize) -> (Mesh, RefineReport) {
    let (mesh, report, _) = refine_logged(mesh, target, max_faces, false);
    (mesh, report)
}

/// One face split by [`refine`]: face `.0` had its edge `.1` (corners k, k + 1) bisected, its
/// half with corner k + 1 appended as the next face. Replayed in order, these split what a
/// file gives per face corner the way the faces were split
/// ([`crate::geometry::albedo::split_corners`]).
pub type Bisection = (u32, u8);

/// [`refine`], and with `log` the faces it split, in order (empty without).
pub fn refine_logged(
    mesh: &Mesh,
    target: impl Fn(Vec3) -> Option<f32> + Sync,
    max_faces: usize,
    log: bool,
) -> (Mesh, RefineReport, Vec<Bisection>) {
    let (v0, f0) = (mesh.positions.len(), mesh.triangles.len());
    // Face and vertex indices must stay below the neighbour marks; each split adds a vertex
    // and at least one face, so vertices stay within v0 + (faces - f0).
    let limit = max_faces.min(LOCKED as usize - 1).min(f0 + (LOCKED as usize - 1).saturating_sub(v0));
    let with_normals = mesh.normals.len() == v0;
    let mut r = Refiner {
        positions: mesh.positions.clone(),
        normals: if with_normals { mesh.normals.clone() } else { Vec::new() },
        with_normals,
        nbr: neighbours(&mesh.triangles),
        triangles: mesh.triangles.clone(),
        target: &target,
        queue: Vec::new(),
        queued: vec![false; f0],
        path: Vec::new(),
        limit,
        log: log.then(Vec::new),
    };
    for t in 0..f0 as u32 {
        if r.needs_split(t) {
            r.enqueue(t);
        }
    }

    // FIFO: the original faces in index order, then the halves in the order they are made.
    let (mut head, mut capped, mut blocked) = (0, false, false);
    while head < r.queue.len() {
        let t = r.queue[head];
        head += 1;
        r.queued[t as usize] = false;
        if !r.needs_split(t) {
            continue;
        }
        match r.bisect_along_path(t) {
            // Its halves are queued already.
            Outcome::Done => {}
            Outcome::Blocked => blocked = true,
            Outcome::Capped => {
                capped = true;
                break;
            }
        }
        // Memory: drop the processed prefix now and then.
        if head > 1 << 16 && head * 2 > r.queue.len() {
            r.queue.drain(..head);
            head = 0;
        }
    }

    // Without a cap or a blocked path every face was checked after its last change.
    let unresolved =
        if capped || blocked { (0..r.triangles.len() as u32).filter(|&t| r.needs_split(t)).count() } else { 0 };
    let report = RefineReport { splits: r.positions.len() - v0, faces: r.triangles.len(), capped, unresolved };
    let mut out = Mesh { positions: r.positions, normals: r.normals, triangles: r.triangles };
    if !with_normals {
        out.compute_normals();
    }
    (out, report, r.log.unwrap_or_default())
}

enum Outcome {
    /// The face was bisected.
    Done,
    /// The path ran into an edge that must not be split; the face stays as it is.
    Blocked,
    /// The next split would exceed the face limit.
    Capped,
}

/// The mesh being refined: faces as vertex triples, and for each face the face across each of
/// its edges `k` = (v_k, v_k+1) (or a mark).
struct Refiner<'a, F> {
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    with_normals: bool,
    triangles: Vec<[u32; 3]>,
    nbr: Vec<[u32; 3]>,
    target: &'a F,
    /// Faces to check, with a flag so that a face waits in the queue at most once.
    queue: Vec<u32>,
    queued: Vec<bool>,
    /// The longest-edge propagation path being followed (reused buffer).
    path: Vec<u32>,
    limit: usize,
    /// Every face split, in order, when asked for.
    log: Option<Vec<Bisection>>,
}

impl<F: Fn(Vec3) -> Option<f32>> Refiner<'_, F> {
    fn pos(&self, v: u32) -> DVec3 {
        self.positions[v as usize].as_dvec3()
    }

    /// The midpoint as it will be stored (exact in f64, rounded once), so the target sees the
    /// point the new vertex gets; symmetric in a and b.
    fn midpoint(&self, a: u32, b: u32) -> Vec3 {
        ((self.pos(a) + self.pos(b)) * 0.5).as_vec3()
    }

    fn needs_split(&self, t: u32) -> bool {
        let v = self.triangles[t as usize];
        (0..3).any(|k| {
            let (a, b) = (v[k], v[(k + 1) % 3]);
            match (self.target)(self.midpoint(a, b)) {
                Some(len) => self.pos(a).distance(self.pos(b)) > f64::from(len),
                None => false,
            }
        })
    }

    /// Local index of the longest edge of face `t`. Length ties go to the edge with the
    /// larger (smaller end, larger end) index pair: an order on edges, not on faces, so both
    /// faces of an edge agree on it and propagation paths strictly ascend.
    fn longest(&self, t: u32) -> usize {
        let v = self.triangles[t as usize];
        let key = |k: usize| {
            let (a, b) = (v[k], v[(k + 1) % 3]);
            (self.pos(a).distance_squared(self.pos(b)), u64::from(a.min(b)) << 32 | u64::from(a.max(b)))
        };
        let (k0, k1, k2) = (key(0), key(1), key(2));
        let greater = |x: &(f64, u64), y: &(f64, u64)| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).is_gt();
        if greater(&k0, &k1) {
            if greater(&k0, &k2) { 0 } else { 2 }
        } else if greater(&k1, &k2) {
            1
        } else {
            2
        }
    }

    /// Local index of the edge {a, b} of face `t` whose neighbour is `from`.
    fn edge_towards(&self, t: u32, a: u32, b: u32, from: u32) -> usize {
        let v = self.triangles[t as usize];
        (0..3)
            .find(|&k| {
                let (p, q) = (v[k], v[(k + 1) % 3]);
                ((p, q) == (a, b) || (p, q) == (b, a)) && self.nbr[t as usize][k] == from
            })
            .expect("face adjacency is symmetric")
    }

    fn enqueue(&mut self, t: u32) {
        if !self.queued[t as usize] {
            self.queued[t as usize] = true;
            self.queue.push(t);
        }
    }

    /// Bisects face `t` at its longest edge, first bisecting along its longest-edge
    /// propagation path until the edge is the longest of the faces on both sides.
    fn bisect_along_path(&mut self, t: u32) -> Outcome {
        self.path.clear();
        self.path.push(t);
        while let Some(&cur) = self.path.last() {
            let k = self.longest(cur);
            let v = self.triangles[cur as usize];
            let (a, b) = (v[k], v[(k + 1) % 3]);
            let other = self.nbr[cur as usize][k];
            if other == LOCKED {
                return Outcome::Blocked;
            }
            let (partner, added) = if other == BOUNDARY {
                (None, 1)
            } else {
                let j = self.edge_towards(other, a, b, cur);
                if self.longest(other) != j {
                    // Lengths strictly ascend along the path, so it cannot loop, and `other`
                    // is not on it yet.
                    self.path.push(other);
                    continue;
                }
                (Some((other, j)), 2)
            };
            if self.triangles.len() + added > self.limit {
                return Outcome::Capped;
            }
            let Some(m) = self.new_vertex(a, b) else { return Outcome::Blocked };
            let (ta, tb) = self.bisect_face(cur, k, m);
            match partner {
                None => {
                    self.nbr[ta as usize][0] = BOUNDARY;
                    self.nbr[tb as usize][0] = BOUNDARY;
                }
                Some((u, j)) => {
                    let same_way = self.triangles[u as usize][j] == a;
                    let (ua, ub) = self.bisect_face(u, j, m);
                    // Pair the halves that share an end of the split edge.
                    let (ua, ub) = if same_way { (ua, ub) } else { (ub, ua) };
                    self.nbr[ta as usize][0] = ua;
                    self.nbr[ua as usize][0] = ta;
                    self.nbr[tb as usize][0] = ub;
                    self.nbr[ub as usize][0] = tb;
                }
            }
            self.path.pop();
        }
        Outcome::Done
    }

    /// Appends the midpoint of edge (a, b), with the normalized mean of the end normals;
    /// None if the edge is too short for the midpoint to differ from both ends in f32.
    fn new_vertex(&mut self, a: u32, b: u32) -> Option<u32> {
        let m = self.midpoint(a, b);
        let (pa, pb) = (self.positions[a as usize], self.positions[b as usize]);
        if m == pa || m == pb {
            return None;
        }
        self.positions.push(m);
        if self.with_normals {
            let (na, nb) = (self.normals[a as usize], self.normals[b as usize]);
            self.normals.push((na + nb).try_normalize().unwrap_or(na));
        }
        Some((self.positions.len() - 1) as u32)
    }

    /// Splits face `t` = (a, b, c), where (a, b) is its edge `k`, at vertex `m` on that edge
    /// into (a, m, c), kept at index `t`, and (m, b, c), appended; both keep t's orientation and
    /// are queued. Their edge 0 is the half of (a, b); the caller links it. Returns (the half
    /// with a, the half with b).
    fn bisect_face(&mut self, t: u32, k: usize, m: u32) -> (u32, u32) {
        let v = self.triangles[t as usize];
        let n = self.nbr[t as usize];
        let (a, b, c) = (v[k], v[(k + 1) % 3], v[(k + 2) % 3]);
        let (n_bc, n_ca) = (n[(k + 1) % 3], n[(k + 2) % 3]);
        let tb = self.triangles.len() as u32;
        if let Some(log) = &mut self.log {
            log.push((t, k as u8));
        }
        self.triangles[t as usize] = [a, m, c];
        self.nbr[t as usize] = [BOUNDARY, tb, n_ca];
        self.triangles.push([m, b, c]);
        self.nbr.push([BOUNDARY, n_bc, t]);
        self.queued.push(false);
        if n_bc < LOCKED {
            let j = self.edge_towards(n_bc, b, c, t);
            self.nbr[n_bc as usize][j] = tb;
        }
        self.enqueue(t);
        self.enqueue(tb);
        (t, tb)
    }
}

/// For each face and each of its edges k = (v_k, v_k+1), the face across it: the other face
/// of an edge with exactly two (whichever way it traverses the edge), [`BOUNDARY`] for an edge
/// of one face, [`LOCKED`] for an edge of three or more, or any edge of a face that repeats a
/// vertex. The map is only looked up, never iterated.
fn neighbours(triangles: &[[u32; 3]]) -> Vec<[u32; 3]> {
    /// The first two faces of an edge and how many faces use it.
    struct Slot {
        faces: [u32; 2],
        count: u32,
    }
    let key = |a: u32, b: u32| u64::from(a.min(b)) << 32 | u64::from(a.max(b));
    let degenerate = |v: &[u32; 3]| v[0] == v[1] || v[1] == v[2] || v[2] == v[0];
    let mut slots: FastMap<u64, Slot> = FastMap::with_capacity_and_hasher(triangles.len() * 3 / 2, Default::default());
    for (t, v) in triangles.iter().enumerate() {
        for k in 0..3 {
            let slot = slots.entry(key(v[k], v[(k + 1) % 3])).or_insert(Slot { faces: [BOUNDARY; 2], count: 0 });
            if slot.count < 2 {
                slot.faces[slot.count as usize] = t as u32;
            }
            // A face that repeats a vertex has no proper edges: lock every edge it touches.
            slot.count += if degenerate(v) { 3 } else { 1 };
        }
    }
    triangles
        .iter()
        .enumerate()
        .map(|(t, v)| {
            std::array::from_fn(|k| {
                let slot = &slots[&key(v[k], v[(k + 1) % 3])];
                match slot.count {
                    1 => BOUNDARY,
                    2 if slot.faces[0] == t as u32 => slot.faces[1],
                    2 => slot.faces[0],
                    _ => LOCKED,
                }
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::load::{load_mesh, shipped_model};
    use crate::geometry::shapes::{icosphere, square};

    use std::time::Instant;

    fn edges(m: &Mesh) -> impl Iterator<Item = (u32, u32)> + '_ {
        m.triangles.iter().flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
    }

    /// Every edge whose midpoint has a target is no longer than it; returns the longest ratio.
    fn worst_ratio(m: &Mesh, target: &impl Fn(Vec3) -> Option<f32>) -> f64 {
        let mut worst = 0.0f64;
        for (a, b) in edges(m) {
            let (pa, pb) = (m.positions[a as usize].as_dvec3(), m.positions[b as usize].as_dvec3());
            if let Some(len) = target(((pa + pb) * 0.5).as_vec3()) {
                worst = worst.max(pa.distance(pb) / f64::from(len));
            }
        }
        worst
    }

    /// Smallest interior angle of any face, degrees.
    fn min_angle_deg(m: &Mesh) -> f64 {
        let mut lo = f64::MAX;
        for t in &m.triangles {
            let p = t.map(|v| m.positions[v as usize].as_dvec3());
            for k in 0..3 {
                let (u, w) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
                lo = lo.min(u.cross(w).length().atan2(u.dot(w)).to_degrees());
            }
        }
        lo
    }

    /// Every bit of the mesh: positions, normals, then the faces.
    fn bits(m: &Mesh) -> Vec<u32> {
        let floats = m.positions.iter().chain(&m.normals).flat_map(|p| p.to_array().map(f32::to_bits));
        floats.chain(m.triangles.iter().flatten().copied()).collect()
    }

    fn mean_edge(m: &Mesh) -> f64 {
        let (sum, n) = edges(m).fold((0.0, 0usize), |(s, n), (a, b)| {
            (s + m.positions[a as usize].distance(m.positions[b as usize]) as f64, n + 1)
        });
        sum / n as f64
    }

    /// Closed, same orientation (volume) and same surface (area) as `before`, to `tol`
    /// relative: the new vertices are the edge midpoints rounded to f32, off the facets by up
    /// to half an ulp of the coordinates (3e-8 R), each changing the volume by about that times
    /// the area of the two faces it splits.
    fn assert_same_surface_to(before: &Mesh, after: &Mesh, tol: f64) -> (f64, f64) {
        assert!(after.is_closed(), "no longer closed");
        let dv = after.signed_volume() / before.signed_volume() - 1.0;
        let da = after.area() / before.area() - 1.0;
        assert!(dv.abs() < tol, "volume changed by {dv:e} (relative)");
        assert!(da.abs() < tol, "area changed by {da:e} (relative)");
        assert!((0..after.face_count()).all(|f| after.face_normal(f) != Vec3::ZERO), "a degenerate face");
        (dv, da)
    }

    fn assert_same_surface(before: &Mesh, after: &Mesh) -> (f64, f64) {
        assert_same_surface_to(before, after, 1e-9)
    }

    #[test]
    fn cap_region_meets_the_target_and_the_rest_is_untouched() {
        let m = icosphere(1.0, 3);
        let h = mean_edge(&m);
        let target = |p: Vec3| (p.normalize().z > 0.8).then_some((h / 6.0) as f32);
        let (out, report) = refine(&m, target, usize::MAX);
        println!("icosphere 3 ({} faces, edge {h:.4}): cap to h/6 -> {report:?}", m.face_count());
        assert!(!report.capped && report.unresolved == 0);
        assert_eq!(report.faces, out.face_count());
        assert_eq!(report.splits, out.vertex_count() - m.vertex_count());
        let worst = worst_ratio(&out, &target);
        assert!(worst <= 1.0, "an edge {worst} times its target");
        assert!(worst > 0.4, "refined much further than asked: {worst}");
        let (dv, da) = assert_same_surface(&m, &out);
        println!("relative change: volume {dv:.2e}, area {da:.2e}");
        // Old vertices and faces keep their indices; faces away from the cap were not split:
        // the propagation paths reach only a few faces out (a split face's vertices within
        // three edge lengths of the cap).
        assert_eq!(out.positions[..m.vertex_count()], m.positions[..]);
        let cap_angle = 0.8f64.acos();
        let (mut changed, mut reach) = (0, 0.0f64);
        for (old, new) in m.triangles.iter().zip(&out.triangles) {
            if old != new {
                changed += 1;
                for v in old {
                    let angle = f64::from(m.positions[*v as usize].normalize().z).acos();
                    reach = reach.max((angle - cap_angle) / h);
                }
            }
        }
        println!("{changed} input faces split, reaching {reach:.2} edge lengths beyond the cap");
        assert!(changed > 0 && reach < 3.5, "refinement spread {reach} edges beyond the cap");
        // Everything beyond that is as it was: no face index there changed.
        assert!(m.triangles.len() - changed > m.triangles.len() * 3 / 4);
        // New normals: unit, between their ends (here close to radial).
        for (p, n) in out.positions.iter().zip(&out.normals).skip(m.vertex_count()) {
            assert!((n.length() - 1.0).abs() < 1e-6 && n.dot(p.normalize()) > 0.999);
        }
    }

    #[test]
    fn volume_and_area_exact_when_midpoints_are() {
        // A cube of side 2: every midpoint is a short binary fraction, exact in f32, so the
        // refined surface is exactly the cube.
        let p: Vec<Vec3> = (0..8)
            .map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32) * 2.0 - 1.0)
            .collect();
        #[rustfmt::skip]
        let t = vec![
            [0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
            [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5],
        ];
        let m = Mesh { positions: p, normals: vec![Vec3::Z; 8], triangles: t };
        let (out, report) = refine(&m, |p: Vec3| (p.x > 0.2).then_some(0.05), usize::MAX);
        println!("cube: {report:?}");
        assert!(out.is_closed() && report.splits > 1000);
        assert_eq!((out.signed_volume(), out.area()), (8.0, 24.0));
    }

    #[test]
    fn no_target_changes_nothing() {
        let m = load_mesh(&shipped_model("itokawa_768.obj")).unwrap().0;
        let (out, report) = refine(&m, |_| None, usize::MAX);
        assert_eq!(report, RefineReport { splits: 0, faces: 768, capped: false, unresolved: 0 });
        assert_eq!(bits(&out), bits(&m));
        // Targets longer than every edge: nothing to do either.
        let (out, report) = refine(&m, |_| Some(1.0), usize::MAX);
        assert_eq!((report.splits, bits(&out)), (0, bits(&m)));
    }

    #[test]
    fn smallest_angle_stays_bounded() {
        // Rivara: iterated longest-edge bisection keeps every angle at least half the
        // smallest input angle.
        let m = icosphere(1.0, 2);
        let h = mean_edge(&m);
        let (out, report) = refine(&m, |p: Vec3| (p.normalize().x > 0.5).then_some((h / 20.0) as f32), usize::MAX);
        let (before, after) = (min_angle_deg(&m), min_angle_deg(&out));
        println!("icosphere 2 -> {report:?}: smallest angle {before:.2} -> {after:.2} deg");
        assert!(report.faces > 50 * m.face_count() / 4);
        assert!(after >= 0.5 * before - 1e-6, "{after} < half of {before}");
        // 80 faces of 0.04 km^2 bisected ten generations deep: the f32 midpoints of the first
        // generations, on faces of that size, move the volume by 1e-8 (measured -1.1e-8).
        let (dv, da) = assert_same_surface_to(&m, &out, 3e-8);
        println!("relative change: volume {dv:.2e}, area {da:.2e}");
    }

    #[test]
    fn cap_is_respected_and_leaves_a_closed_mesh() {
        let m = load_mesh(&shipped_model("itokawa_768.obj")).unwrap().0;
        let target = |_: Vec3| Some(0.01f32);
        for cap in [0, 768, 769, 1000, 1501] {
            let (out, report) = refine(&m, target, cap);
            assert!(report.capped, "cap {cap}");
            assert!(out.face_count() <= cap.max(768), "cap {cap}: {}", out.face_count());
            assert!(out.face_count() + 2 > cap.max(768), "stopped early at {}", out.face_count());
            assert!(report.unresolved > 0);
            assert_same_surface(&m, &out);
        }
        // Uncapped for comparison: the capped runs are prefixes of the same sequence.
        let (full, report) = refine(&m, target, usize::MAX);
        assert!(!report.capped && report.unresolved == 0 && worst_ratio(&full, &target) <= 1.0);
        let (part, _) = refine(&m, target, 1000);
        assert_eq!(part.positions[..], full.positions[..part.vertex_count()]);
    }

    #[test]
    fn deterministic() {
        let m = load_mesh(&shipped_model("itokawa_12k.obj")).unwrap().0;
        let c = m.positions[0];
        let target = move |p: Vec3| (p.distance(c) < 0.1).then_some(0.002f32);
        let (a, ra) = refine(&m, target, usize::MAX);
        let (b, rb) = refine(&m.clone(), target, usize::MAX);
        assert_eq!(ra, rb);
        assert_eq!(bits(&a), bits(&b));
        println!("itokawa_12k, 100 m ball to 2 m: {ra:?}");
        assert_same_surface(&m, &a);
    }

    #[test]
    fn open_square_stays_conforming_and_flat() {
        let m = square(1.0);
        // A demand is read at edge midpoints only, so the disk must be wider than the edges
        // around it to be seen at all.
        let target = |p: Vec3| (p.distance(Vec3::new(1.0, 0.0, 0.0)) < 0.8).then_some(0.05f32);
        let (out, report) = refine(&m, target, usize::MAX);
        println!("square: {report:?}");
        assert!(report.splits > 100 && report.unresolved == 0);
        assert!(worst_ratio(&out, &target) <= 1.0);
        assert!(out.positions.iter().all(|p| p.z == 0.0));
        assert!((0..out.face_count()).all(|f| out.face_normal(f) == Vec3::Z), "flipped or degenerate");
        assert!((out.area() - 4.0).abs() < 1e-12);
        assert!(out.normals.iter().all(|n| *n == Vec3::Z));
        // Conforming: each edge has one face (then it lies on the outline) or two faces
        // traversing it in opposite directions. A T-junction would leave an inner edge with
        // one face.
        let mut directed: FastMap<(u32, u32), u32> = FastMap::default();
        for (a, b) in edges(&out) {
            *directed.entry((a, b)).or_default() += 1;
        }
        for (&(a, b), &n) in &directed {
            assert_eq!(n, 1, "directed edge used twice");
            if !directed.contains_key(&(b, a)) {
                let (p, q) = (out.positions[a as usize], out.positions[b as usize]);
                let outline = (p.x.abs() == 1.0 && p.x == q.x) || (p.y.abs() == 1.0 && p.y == q.y);
                assert!(outline, "open edge {p} - {q} inside the square");
            }
        }
    }

    #[test]
    fn non_manifold_edge_is_left_alone() {
        // Three triangles on one edge (0, 1): that edge is never split, the others may be.
        let p =
            vec![Vec3::ZERO, Vec3::X, Vec3::new(0.5, 1.0, 0.0), Vec3::new(0.5, -1.0, 0.0), Vec3::new(0.5, 0.0, 1.0)];
        let m = Mesh { positions: p, normals: vec![], triangles: vec![[0, 1, 2], [1, 0, 3], [1, 0, 4]] };
        let (out, report) = refine(&m, |_| Some(0.3), 1000);
        println!("non-manifold: {report:?}");
        assert!(!report.capped && report.unresolved > 0);
        assert_eq!(out.normals.len(), out.positions.len());
        assert!((out.area() / m.area() - 1.0).abs() < 1e-9);
        let on_edge = |a: u32| out.positions[a as usize].y == 0.0 && out.positions[a as usize].z == 0.0;
        assert_eq!(out.positions.iter().filter(|p| p.y == 0.0 && p.z == 0.0).count(), 2);
        assert_eq!(edges(&out).filter(|&(a, b)| on_edge(a) && on_edge(b)).count(), 3);
    }

    #[test]
    fn bennu_large_region_timing() {
        // A 200,000-face model, edges 4x finer over 10 % of its surface: the faces whose
        // centroids lie beyond the plane x = x0 that cuts off 10 % of the area.
        let m = load_mesh(&shipped_model("bennu.ply")).unwrap().0;
        let h = mean_edge(&m);
        let mut by_x: Vec<(f32, f64)> = (0..m.face_count())
            .map(|f| {
                let t = m.triangles[f].map(|v| m.positions[v as usize].as_dvec3());
                let area = (t[1] - t[0]).cross(t[2] - t[0]).length() / 2.0;
                (((t[0] + t[1] + t[2]) / 3.0).x as f32, area)
            })
            .collect();
        by_x.sort_by(|a, b| b.0.total_cmp(&a.0));
        let total = m.area();
        let mut acc = 0.0;
        let x0 = by_x.iter().find(|(_, a)| {
            acc += a;
            acc >= 0.1 * total
        });
        let x0 = x0.unwrap().0;
        let target = move |p: Vec3| (p.x > x0).then_some((h / 4.0) as f32);
        let start = Instant::now();
        let (same, _) = refine(&m, |_| None, usize::MAX);
        let overhead = start.elapsed().as_secs_f64();
        assert_eq!(same.triangles, m.triangles);
        let start = Instant::now();
        let (out, report) = refine(&m, target, usize::MAX);
        let secs = start.elapsed().as_secs_f64();
        println!(
            "bennu {} faces, mean edge {:.2} m, 10 % of the area (x > {x0:.4} km) to {:.2} m: {report:?} in {secs:.3} s \
             (copy, adjacency and one scan: {overhead:.3} s)",
            m.face_count(),
            h * 1e3,
            h * 250.0
        );
        assert!(!report.capped && worst_ratio(&out, &target) <= 1.0);
        assert_same_surface(&m, &out);
    }

    #[test]
    fn bennu_crater_disk() {
        // A disk of 30 m radius around the surface point nearest +x, to 0.5 m edges.
        let m = load_mesh(&shipped_model("bennu.ply")).unwrap().0;
        let c = *m.positions.iter().max_by(|a, b| a.x.total_cmp(&b.x)).unwrap();
        let target = move |p: Vec3| (p.distance(c) < 0.030).then_some(0.0005f32);
        let start = Instant::now();
        let (out, report) = refine(&m, target, 5_000_000);
        let secs = start.elapsed().as_secs_f64();
        println!(
            "bennu: 30 m disk at {c} to 0.5 m edges: {} -> {} faces, {report:?} in {secs:.3} s",
            m.face_count(),
            out.face_count()
        );
        assert!(!report.capped && worst_ratio(&out, &target) <= 1.0);
        let (dv, da) = assert_same_surface(&m, &out);
        println!("bennu disk: relative change volume {dv:.2e}, area {da:.2e}");
        assert!(min_angle_deg(&out) >= 0.5 * min_angle_deg(&m) - 1e-6);
    }
}
