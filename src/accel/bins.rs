//! Primitives binned once per frame where the frame's rays cross them: by the pixels their
//! projection covers ([`PixelBins`], for camera rays) and by the cells of a grid across the
//! Sun's direction ([`SunGrid`], for shadow rays), so that rays find their candidates by a
//! lookup instead of a walk of the tree.
//!
//! Camera rays.
//! Through a pinhole every camera ray through image point (u, v) that meets a triangle does so
//! where (u, v) lies inside the triangle's projection, hence inside the box of its projected
//! corners; a boulder placement is met only inside the projection of its box. Each is listed
//! in every pixel its box (widened by a hundredth of a pixel and the rays' rounding) overlaps,
//! and on a closed mesh the faces that every camera ray would meet from behind are left out
//! (from outside, the first hit on a closed surface always enters it). A pixel's list is then
//! a superset of what its rays can meet first, exactly as [`super::Accel::gather`]'s is, and
//! the closest hit among it is the closest of all. One pass over the triangles replaces a walk
//! of the tree per pixel (or per 2 x 2 block): measured in the module that uses it,
//! `render::render_frame`.
//!
//! Shadow rays. Every shadow ray towards the solar disk runs within the disk's half-angle of
//! the Sun's direction s, and inside the bounding sphere for at most its diameter, so it stays
//! within a drift d (that length times the half-angle) of its origin's projection on the plane
//! across s. A triangle can block it only if the box of the triangle's projection, widened by
//! d, holds the origin's projection, and only if the triangle reaches above the origin along s.
//! Each cell of a grid across s lists the faces (and boulder boxes) whose widened box overlaps
//! it, highest first, so a ray reads its cell's list down to its own height and stops: a sunlit
//! point tests only what rises between it and the Sun. Faces that every shadow ray meets from
//! behind do not block on a closed mesh ([`super::blas::MeshBvh::occluded`]) and are left out.

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use super::{Accel, Candidates};
use glam::Vec3A;

/// A pinhole camera in the body frame: what the bins are projected through.
#[derive(Debug, Clone, Copy)]
pub struct PinholeView {
    /// Camera centre, body frame, km.
    pub cam_body_km: DVec3,
    /// Rotation from body axes to camera axes (OpenCV: x right, y down, z forward).
    pub cam_from_body: DMat3,
    /// Focal lengths and principal point, px (pixel (x, y) spans x - 0.5 to x + 0.5).
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
}

/// Bands of rows that [`Rows::build`] fills in parallel.
const BANDS: u32 = 8;

/// Inclusive pixel ranges [x0, x1] x [y0, y1].
type PixelBox = [u32; 4];

/// Lists of ids per cell (compressed rows): cell c holds `ids[start[c]..start[c + 1]]`, in
/// increasing id order.
struct Rows {
    start: Vec<u32>,
    ids: Vec<u32>,
}

impl Rows {
    /// Lists every box's id in each cell it covers, in the order of `boxes`. Bands of rows are
    /// filled in parallel; the lists are those one pass would make, whatever the threads.
    fn build(cells: usize, width: u32, boxes: &[(u32, PixelBox)]) -> Rows {
        let height = (cells / width.max(1) as usize) as u32;
        let band_rows = height.div_ceil(BANDS).max(1);
        let bands: Vec<(u32, u32)> =
            (0..height.div_ceil(band_rows)).map(|b| (b * band_rows, ((b + 1) * band_rows).min(height))).collect();
        // Visits the cells of band (r0, r1) that each box covers, in box order.
        let visit = |(r0, r1): (u32, u32), f: &mut dyn FnMut(usize, u32)| {
            for &(id, [x0, x1, y0, y1]) in boxes {
                for y in y0.max(r0)..=y1.min(r1 - 1) {
                    let row = ((y - r0) * width) as usize;
                    for x in x0..=x1 {
                        f(row + x as usize, id);
                    }
                }
            }
        };
        let counts: Vec<Vec<u32>> = bands
            .par_iter()
            .map(|&band| {
                let mut start = vec![0u32; ((band.1 - band.0) * width) as usize + 1];
                visit(band, &mut |c, _| start[c + 1] += 1);
                for c in 1..start.len() {
                    start[c] += start[c - 1];
                }
                start
            })
            .collect();
        let total: usize = counts.iter().map(|c| *c.last().unwrap_or(&0) as usize).sum();
        let mut ids = vec![0u32; total];
        let mut slices = Vec::with_capacity(bands.len());
        let mut rest = ids.as_mut_slice();
        for c in &counts {
            let (mine, more) = rest.split_at_mut(*c.last().unwrap_or(&0) as usize);
            slices.push(mine);
            rest = more;
        }
        // Each band's starts serve as its cursors: cell c's cursor ends where cell c + 1
        // begins, so the starts come back shifted by one.
        let mut counts = counts;
        counts.par_iter_mut().zip(&bands).zip(slices).for_each(|((cursor, &band), out)| {
            visit(band, &mut |c, id| {
                out[cursor[c] as usize] = id;
                cursor[c] += 1;
            });
        });
        let mut start = Vec::with_capacity(cells + 1);
        start.push(0);
        let mut offset = 0u32;
        for c in &counts {
            // Now c[k] is where cell k ends; its last entry repeats the band's total.
            start.extend(c[..c.len() - 1].iter().map(|&k| k + offset));
            offset += c.last().copied().unwrap_or(0);
        }
        Rows { start, ids }
    }

    #[inline]
    fn of(&self, cell: usize) -> &[u32] {
        &self.ids[self.start[cell] as usize..self.start[cell + 1] as usize]
    }

    fn bytes(&self) -> usize {
        4 * (self.start.len() + self.ids.len())
    }
}

/// Body triangle slots and boulder placements by pixel, for one frame's camera rays.
pub struct PixelBins {
    width: u32,
    body: Rows,
    boulders: Rows,
}

impl PixelBins {
    /// Bins everything `accel` holds for the camera `view`; `margin_km`: the rays' rounding
    /// allowance at the body (the ray offset). None when some triangle or boulder box reaches
    /// behind the camera's plane (a camera among the rocks): its projection is unbounded, and
    /// the caller gathers by walking the tree instead.
    pub fn build(accel: &Accel, view: &PinholeView, margin_km: f64) -> Option<Self> {
        let body = &accel.body;
        let closed = body.is_closed();
        let boxes: Option<Vec<(u32, PixelBox)>> = (0..body.len() as u32)
            .into_par_iter()
            .filter_map(|slot| {
                let t = body.slot_triangle(slot);
                let corners = t.map(|p| p.as_dvec3());
                if closed {
                    // n . (x - cam) is the same for every point x of the face's plane: its sign
                    // says from which side every ray meets it.
                    let to = corners[0] - view.cam_body_km;
                    if body.facet_normal(slot).as_dvec3().dot(to) > 1e-5 * to.length() {
                        return None;
                    }
                }
                project_box(view, &corners, margin_km).map(|b| b.map(|b| (slot, b))).transpose()
            })
            .collect::<Result<_, Behind>>()
            .ok();
        let boxes = boxes?;
        let placements: Vec<(u32, PixelBox)> = match &accel.boulders {
            Some(field) => (0..field.len() as u32)
                .into_par_iter()
                .filter_map(|i| {
                    let corners = box_corners(field.placement_box(i));
                    project_box(view, &corners, margin_km).map(|b| b.map(|b| (i, b))).transpose()
                })
                .collect::<Result<_, Behind>>()
                .ok()?,
            None => Vec::new(),
        };
        let cells = (view.width * view.height) as usize;
        Some(PixelBins {
            width: view.width,
            body: Rows::build(cells, view.width, &boxes),
            boulders: Rows::build(cells, view.width, &placements),
        })
    }

    /// The candidates of pixel (x, y) into `out` (unsorted); false (and `out` incomplete) when
    /// either list is longer than `limit`.
    #[inline]
    pub fn fill(&self, x: u32, y: u32, limit: usize, out: &mut Candidates) -> bool {
        let c = (y * self.width + x) as usize;
        let (body, boulders) = (self.body.of(c), self.boulders.of(c));
        out.body.clear();
        out.boulders.clear();
        out.sorted = None;
        out.complete = body.len() <= limit && boulders.len() <= limit;
        if out.complete {
            out.body.extend_from_slice(body);
            out.boulders.extend_from_slice(boulders);
        }
        out.complete
    }

    pub fn memory_bytes(&self) -> usize {
        self.body.bytes() + self.boulders.bytes()
    }
}

/// Body faces and boulder placements across the Sun's direction, for one frame's shadow rays.
pub struct SunGrid {
    /// Axes of the grid's plane and the Sun's direction, body frame.
    e1: Vec3A,
    e2: Vec3A,
    axis: Vec3A,
    /// Half-width of the grid, km, its side in cells, and cells per km.
    extent: f32,
    side: u32,
    per_km: f32,
    /// Rounding allowance on heights and positions, km.
    margin: f32,
    /// Listed faces, highest first: slot and height (largest projection of a corner on the axis).
    body: Rows,
    body_slot: Vec<u32>,
    body_top: Vec<f32>,
    boulders: Rows,
    boulder_id: Vec<u32>,
    boulder_top: Vec<f32>,
}

/// Grid cells at most on a side (4 M cells).
const MAX_SIDE: u32 = 2048;

impl SunGrid {
    /// Whether a grid pays for a mesh of `faces` under a disk of `half_angle` (rad): its cells
    /// are at least the drift wide, so when faces are much smaller than that a cell lists many
    /// of them above a sunlit point, each tested (12.6 M-face Bennu at 1 au ran twice as slow).
    /// Up to a drift of two faces' projections: 570,000 faces at 1 au.
    pub fn pays(faces: usize, half_angle: f64) -> bool {
        (4.0 * std::f64::consts::PI / faces.max(1) as f64).sqrt() >= 1.01 * half_angle
    }

    /// The grid for rays towards a disk of `half_angle` (rad) about unit `axis`, from origins
    /// inside a sphere of `radius_km` about the body centre that holds every surface;
    /// `margin_km`: the rays' rounding allowance (the ray offset).
    pub fn build(accel: &Accel, axis: DVec3, half_angle: f64, radius_km: f64, margin_km: f64) -> Self {
        Self::with_cell(accel, axis, half_angle, radius_km, margin_km, None)
    }

    /// [`Self::build`] with cells of `cell_km` on a side (None: about the drift, or two faces'
    /// projections when those are larger); the tests make them small to make the drift count.
    fn with_cell(
        accel: &Accel,
        axis: DVec3,
        half_angle: f64,
        radius_km: f64,
        margin_km: f64,
        cell_km: Option<f64>,
    ) -> Self {
        let axis = axis.normalize();
        let (e1, e2) = axis.any_orthonormal_pair();
        let margin = 4.0 * margin_km + 1e-6 * radius_km;
        let extent = radius_km * (1.0 + 1e-4) + margin;
        // Within the sphere a ray runs at most its diameter; a direction within the half-angle
        // of the axis leaves it by at most that angle per km.
        let drift = 2.02 * radius_km * (half_angle * 1.001 + 1e-6) + margin;
        // A ray climbs at least cos(half-angle) per km along the axis, from no lower than
        // -extent: to meet anything at height `top` it runs at most (top + extent) / cos, so it
        // drifts at most that times the sine. Faces low on the axis (the night side, where
        // most of the faces that can block are) drift little.
        let (sin_h, cos_h) = (half_angle.sin() * 1.001 + 1e-6, half_angle.cos());
        let drift_to = |top: f64| (((top + extent) / cos_h).max(0.0) * sin_h + margin).min(drift);
        let body = &accel.body;
        // Cells about the drift, or about two faces' projections on a side when those are larger.
        let faces = body.len().max(1) as f64;
        let cell = cell_km.unwrap_or(drift.max(extent * (4.0 * std::f64::consts::PI / faces).sqrt()));
        let side = ((2.0 * extent / cell).ceil() as u32).clamp(1, MAX_SIDE);
        let per_km = side as f64 / (2.0 * extent);
        let cells_of = |lo: [f64; 2], hi: [f64; 2], drift: f64| -> PixelBox {
            let c = |v: f64| ((v + extent) * per_km).floor().clamp(0.0, side as f64 - 1.0) as u32;
            [c(lo[0] - drift), c(hi[0] + drift), c(lo[1] - drift), c(hi[1] + drift)]
        };
        let project = |corners: &[DVec3]| {
            let (mut lo, mut hi, mut top) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2], f64::NEG_INFINITY);
            for &c in corners {
                let (a, b) = (c.dot(e1), c.dot(e2));
                lo = [lo[0].min(a), lo[1].min(b)];
                hi = [hi[0].max(a), hi[1].max(b)];
                top = top.max(c.dot(axis));
            }
            (cells_of(lo, hi, drift_to(top)), top)
        };
        let spread = half_angle.sin() * 1.001 + 1e-4;
        let closed = body.is_closed();
        let mut faces: Vec<(f32, u32, PixelBox)> = (0..body.len() as u32)
            .into_par_iter()
            .filter_map(|slot| {
                if closed && body.facet_normal(slot).as_dvec3().dot(axis) > spread {
                    return None;
                }
                let (cells, top) = project(&body.slot_triangle(slot).map(|p| p.as_dvec3()));
                Some((top as f32, slot, cells))
            })
            .collect();
        let mut rocks: Vec<(f32, u32, PixelBox)> = match &accel.boulders {
            Some(field) => (0..field.len() as u32)
                .into_par_iter()
                .map(|i| {
                    let corners = box_corners(field.placement_box(i));
                    let (cells, top) = project(&corners);
                    (top as f32, i, cells)
                })
                .collect(),
            None => Vec::new(),
        };
        // Highest first (ties by id), so each cell's list is too.
        let order = |a: &(f32, u32, PixelBox), b: &(f32, u32, PixelBox)| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1));
        faces.par_sort_unstable_by(order);
        rocks.par_sort_unstable_by(order);
        let rows = |items: &[(f32, u32, PixelBox)]| {
            let boxes: Vec<(u32, PixelBox)> = items.iter().enumerate().map(|(k, it)| (k as u32, it.2)).collect();
            Rows::build((side * side) as usize, side, &boxes)
        };
        // Heights rounded up into f32, so none is below the true one.
        let up = |t: f32| t + t.abs() * 2e-7 + margin as f32;
        SunGrid {
            e1: e1.as_vec3a(),
            e2: e2.as_vec3a(),
            axis: axis.as_vec3a(),
            extent: extent as f32,
            side,
            per_km: per_km as f32,
            margin: margin as f32,
            body: rows(&faces),
            body_slot: faces.iter().map(|f| f.1).collect(),
            body_top: faces.iter().map(|f| up(f.0)).collect(),
            boulders: rows(&rocks),
            boulder_id: rocks.iter().map(|r| r.1).collect(),
            boulder_top: rocks.iter().map(|r| up(r.0)).collect(),
        }
    }

    /// Whether anything blocks the shadow ray from `origin` along unit `dir` (within the disk)
    /// with t in (t_min, t_max), as [`Accel::occluded`] would say; None when the origin lies
    /// off the grid (the caller traverses the trees).
    #[inline]
    pub fn occluded(&self, accel: &Accel, origin: Vec3A, dir: Vec3A, t_min: f32, t_max: f32) -> Option<bool> {
        let (a, b) = (origin.dot(self.e1), origin.dot(self.e2));
        let cell = |v: f32| {
            let c = ((v + self.extent) * self.per_km).floor();
            (c >= 0.0 && c < self.side as f32).then_some(c as u32)
        };
        let c = (cell(b)? * self.side + cell(a)?) as usize;
        // A blocker reaches above the origin along the axis (the ray climbs towards the Sun).
        let floor = origin.dot(self.axis) - self.margin;
        for &k in self.body.of(c) {
            if self.body_top[k as usize] < floor {
                break;
            }
            if accel.body.blocks_ray(self.body_slot[k as usize], origin, dir, t_min, t_max) {
                return Some(true);
            }
        }
        if let Some(field) = &accel.boulders {
            for &k in self.boulders.of(c) {
                if self.boulder_top[k as usize] < floor {
                    break;
                }
                if field.occluded_listed(&[self.boulder_id[k as usize]], origin, dir, t_min, t_max) {
                    return Some(true);
                }
            }
        }
        Some(false)
    }

    pub fn memory_bytes(&self) -> usize {
        self.body.bytes() + self.boulders.bytes() + 8 * (self.body_slot.len() + self.boulder_id.len())
    }
}

/// The eight corners of a box (min, max), f64.
fn box_corners((lo, hi): (Vec3A, Vec3A)) -> [DVec3; 8] {
    std::array::from_fn(|k| {
        let pick = |bit: usize, a: f32, b: f32| f64::from(if k & bit == 0 { a } else { b });
        DVec3::new(pick(1, lo.x, hi.x), pick(2, lo.y, hi.y), pick(4, lo.z, hi.z))
    })
}

/// A primitive reaching behind the camera's plane.
struct Behind;

/// The pixels the projection of the convex hull of `corners` (body frame, km) may touch:
/// Ok(None) when it lies wholly outside the image or behind the camera, Err when it straddles
/// the camera's plane.
fn project_box(view: &PinholeView, corners: &[DVec3], margin_km: f64) -> Result<Option<PixelBox>, Behind> {
    let (mut u0, mut u1, mut v0, mut v1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let (mut z_min, mut behind) = (f64::INFINITY, 0usize);
    for &c in corners {
        let p = view.cam_from_body * (c - view.cam_body_km);
        if p.z <= 0.0 {
            behind += 1;
            continue;
        }
        z_min = z_min.min(p.z);
        let (u, v) = (view.fx * p.x / p.z + view.cx, view.fy * p.y / p.z + view.cy);
        (u0, u1, v0, v1) = (u0.min(u), u1.max(u), v0.min(v), v1.max(v));
    }
    if behind == corners.len() {
        return Ok(None); // camera rays only go forwards
    }
    if behind > 0 {
        return Err(Behind);
    }
    // A hundredth of a pixel, and the rays' rounding at the nearest corner's depth, four times over.
    let m = 0.01 + 4.0 * margin_km * view.fx.max(view.fy) / z_min;
    // Pixel x spans [x - 0.5, x + 0.5].
    let lo = |a: f64| (a - m - 0.5).ceil().max(0.0);
    let hi = |a: f64, n: u32| (a + m + 0.5).floor().min(n as f64 - 1.0);
    let (x0, x1, y0, y1) = (lo(u0), hi(u1, view.width), lo(v0), hi(v1, view.height));
    if !(x0 <= x1 && y0 <= y1) {
        return Ok(None);
    }
    Ok(Some([x0 as u32, x1 as u32, y0 as u32, y1 as u32]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::shapes::icosphere;

    /// A unit sphere 4 radii away on the camera's axis, 64 x 64 px.
    fn view() -> PinholeView {
        PinholeView {
            cam_body_km: DVec3::new(0.0, 0.0, -4.0),
            cam_from_body: DMat3::IDENTITY,
            fx: 120.0,
            fy: 120.0,
            cx: 31.5,
            cy: 31.5,
            width: 64,
            height: 64,
        }
    }

    #[test]
    fn every_camera_ray_finds_its_first_hit_among_its_pixels_candidates() {
        let accel = Accel::build(&icosphere(1.0, 3), None, None);
        let v = view();
        let bins = PixelBins::build(&accel, &v, 4e-6).expect("the sphere is in front");
        let mut rng = crate::hash::Rng::new(3);
        let mut c = Candidates::default();
        let (mut hits, mut listed) = (0, 0usize);
        for y in 0..v.height {
            for x in 0..v.width {
                assert!(bins.fill(x, y, usize::MAX, &mut c));
                listed += c.body.len();
                for _ in 0..16 {
                    let (u, w) = (x as f64 + rng.unit_f32() as f64 - 0.5, y as f64 + rng.unit_f32() as f64 - 0.5);
                    let d = DVec3::new((u - v.cx) / v.fx, (w - v.cy) / v.fy, 1.0).normalize();
                    let (o, d) = (v.cam_body_km.as_vec3a(), d.as_vec3a());
                    let full = accel.intersect(o, d, 0.0, f32::INFINITY);
                    assert_eq!(full, accel.intersect_in(&c, o, d, 0.0, f32::INFINITY), "pixel ({x}, {y})");
                    hits += full.is_some() as u32;
                }
            }
        }
        // The sphere covers about a third of the image; the far side is left out, so a pixel
        // lists a few faces, not the two layers a box test would keep.
        assert!(hits > 4000, "{hits}");
        let covered = (0..v.height * v.width).filter(|&i| !bins.body.of(i as usize).is_empty()).count();
        let mean = listed as f64 / covered as f64;
        eprintln!("{covered} pixels with candidates, {mean:.2} each");
        assert!(mean < 8.0, "{mean}");
    }

    #[test]
    fn a_face_behind_the_camera_plane_is_refused_and_one_behind_the_camera_dropped() {
        let v = view();
        let straddle = [DVec3::new(0.0, 0.0, -5.0), DVec3::new(1.0, 0.0, -3.0), DVec3::new(0.0, 1.0, -3.0)];
        assert!(project_box(&v, &straddle, 0.0).is_err());
        let behind = straddle.map(|p| p - DVec3::Z * 3.0);
        assert!(matches!(project_box(&v, &behind, 0.0), Ok(None)));
        // A face seen on the axis covers the centre pixels.
        let ahead = [DVec3::new(-0.01, -0.01, 0.0), DVec3::new(0.01, -0.01, 0.0), DVec3::new(0.0, 0.01, 0.0)];
        let Ok(Some([x0, x1, y0, y1])) = project_box(&v, &ahead, 0.0) else { panic!("in view") };
        assert!(x0 <= 31 && x1 >= 32 && y0 <= 31 && y1 >= 32 && x1 - x0 <= 2, "{x0} {x1} {y0} {y1}");
    }

    #[test]
    fn shadow_rays_from_the_grid_agree_with_the_full_trees() {
        // A bumpy sphere (ridges that shadow their neighbours) with boulders on it.
        let mut m = icosphere(1.0, 5);
        for p in &mut m.positions {
            *p *= 1.0 + 0.04 * (9.0 * p.x).sin() * (7.0 * p.y).cos();
        }
        let mut rng = crate::hash::Rng::new(5);
        let field = crate::accel::instances::scattered_on_unit_sphere(200, 0.02, 0.05, &mut rng);
        let radius = field.bounding_radius_km.max(m.bounding_radius()) as f64;
        let accel = Accel::build(&m, None, Some(field));
        let offset = 4e-6 * radius as f32;
        // The Sun's disk at 1 au, and a disk ten times as wide (more drift).
        // Cells a quarter of the drift wide, so that rays cross into neighbouring cells.
        for half_angle in [4.65e-3f64, 0.1] {
            let axis = DVec3::new(0.3, -0.5, 0.8).normalize();
            let cell = 0.5 * radius * half_angle;
            let grid = SunGrid::with_cell(&accel, axis, half_angle, radius, offset as f64, Some(cell));
            let (t1, t2) = axis.as_vec3a().any_orthonormal_pair();
            let (mut blocked, mut agreed) = (0, 0);
            for _ in 0..200_000 {
                let f = (rng.unit_f32() * m.triangles.len() as f32) as usize % m.triangles.len();
                let t = m.triangles[f].map(|i| Vec3A::from(m.positions[i as usize]));
                let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
                // Near the terminator, where shadows are long and drift the most.
                if n.dot(axis.as_vec3a()).abs() > 0.3 {
                    continue;
                }
                let (mut a, mut b) = (rng.unit_f32(), rng.unit_f32());
                if a + b > 1.0 {
                    (a, b) = (1.0 - a, 1.0 - b);
                }
                let o = t[0] + (t[1] - t[0]) * a + (t[2] - t[0]) * b + n * offset;
                // A direction within the disk, out to its rim.
                let r = (half_angle as f32) * rng.unit_f32().sqrt();
                let phi = std::f32::consts::TAU * rng.unit_f32();
                let d = (axis.as_vec3a() + (t1 * phi.cos() + t2 * phi.sin()) * r.tan()).normalize();
                let full = accel.occluded(o, d, 0.0, f32::INFINITY);
                assert_eq!(grid.occluded(&accel, o, d, 0.0, f32::INFINITY), Some(full), "face {f}, {d:?}");
                blocked += full as u32;
                agreed += 1;
            }
            eprintln!("half-angle {half_angle}: {blocked} of {agreed} shadow rays blocked, grid side {}", grid.side);
            // Near the terminator about half the points face away from the Sun; ridges and
            // boulders shadow some of the rest.
            assert!(agreed > 20_000 && blocked > agreed / 4 && blocked < agreed * 9 / 10, "{blocked} of {agreed}");
        }
    }
}
