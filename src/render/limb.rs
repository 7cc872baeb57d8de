//! The true silhouette of the body in the image, from the geometry (not the rendered image).
//!
//! Rays through every pixel corner (a grid with 1 px spacing over the image) say hit or miss;
//! marching squares links the grid edges where that changes into closed outlines, and each
//! crossing is placed by bisection along its grid edge with further rays, to 1e-6 px. Between
//! crossings the outline is straight: on a circle of radius r px that chord sits within
//! 1 / (8 r) px of the arc (0.0025 px at r = 50). Where the body runs off the image, the
//! outline follows the image border and those points are flagged.

use glam::DVec2;

use super::FrameView;
use super::camera_rays::RayCaster;
use crate::scene::{Scene, Sunlight};

/// One point of an outline, image coordinates (px; centre of the top-left pixel at (0, 0)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimbPoint {
    pub u: f64,
    pub v: f64,
    /// The surface just inside the outline faces the Sun (its shading and facet normals have a
    /// positive component towards the Sun's centre: not in attached shadow).
    pub lit: bool,
    /// It faces the Sun but another part of the body (or a boulder) casts a shadow on it.
    pub shadowed: bool,
    /// The point lies on the image border (the body continues outside): not a limb.
    pub border: bool,
}

/// Bisection steps along a 1 px grid edge: 2^-20 px.
const BISECTIONS: u32 = 20;
/// How far inside the outline the surface is probed for `lit`, px: far enough that at zero
/// phase the probed surface tilts towards the camera and so towards the Sun (a probe right on
/// the limb sees n . s = 0 there and flips a coin).
const INSIDE_PX: f64 = 0.25;

/// Every closed outline of the body in the frame, longest first (the body's outer limb), each
/// ordered with the body on its left in image coordinates (u right, v down).
pub fn outlines(scene: &Scene, view: &FrameView) -> Vec<Vec<LimbPoint>> {
    let caster = RayCaster::new(scene, view);
    let (w, h) = (view.intrinsics.width as i64, view.intrinsics.height as i64);
    let hit =
        |u: f64, v: f64| caster.ray(u, v).is_some_and(|r| scene.accel.occluded(r.origin, r.dir, 0.0, f32::INFINITY));
    // Corner (i, j) sits at (i - 0.5, j - 0.5), i in 0..=w, j in 0..=h; a ring of corners
    // outside the image counts as miss, so outlines close along the border.
    let gw = (w + 3) as usize;
    let gh = (h + 3) as usize;
    let corner_uv = |i: i64, j: i64| DVec2::new(i as f64 - 1.5, j as f64 - 1.5);
    let inside_image = |i: i64, j: i64| (1..=w + 1).contains(&i) && (1..=h + 1).contains(&j);
    let mut grid = vec![false; gw * gh];
    {
        use rayon::prelude::*;
        grid.par_chunks_mut(gw).enumerate().for_each(|(j, row)| {
            for (i, cell) in row.iter_mut().enumerate() {
                let (i, j) = (i as i64, j as i64);
                if inside_image(i, j) {
                    let p = corner_uv(i, j);
                    *cell = caster.pixel_may_see_body(p.x, p.y, caster.pixel_spread()) && hit(p.x, p.y);
                }
            }
        });
    }
    let at = |i: i64, j: i64| grid[(j as usize) * gw + i as usize];

    // A crossing on the grid edge from corner a (hit) to its neighbour b (miss).
    let crossing = |a: (i64, i64), b: (i64, i64)| -> LimbPoint {
        let (pa, pb) = (corner_uv(a.0, a.1), corner_uv(b.0, b.1));
        let border = !inside_image(b.0, b.1);
        let p = if border {
            // The body reaches the image border: the outline follows it through the corner.
            pa
        } else {
            let (mut lo, mut hi) = (0.0f64, 1.0f64); // fraction from a (hit) to b (miss)
            for _ in 0..BISECTIONS {
                let mid = 0.5 * (lo + hi);
                let q = pa + (pb - pa) * mid;
                if hit(q.x, q.y) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            pa + (pb - pa) * (0.5 * (lo + hi))
        };
        let probe = p + (pa - pb).normalize() * INSIDE_PX;
        let surface = caster.ray(probe.x, probe.y).and_then(|r| scene.intersect(r.origin, r.dir, 0.0, f32::INFINITY));
        // The shadow truth's definition (Scene::sunlight), so limbs and shadow/ agree.
        let (lit, shadowed) = match surface.map(|(_, sp)| scene.sunlight(&sp, view.sun.dir)) {
            Some(Sunlight::Lit) => (true, false),
            Some(Sunlight::Cast) => (true, true),
            Some(Sunlight::Attached) | None => (false, false),
        };
        LimbPoint { u: p.x, v: p.y, lit, shadowed, border }
    };

    // Marching squares. Edge ids: horizontal edge (i, j)-(i+1, j) = 2 * (j * gw + i),
    // vertical edge (i, j)-(i, j+1) = 2 * (j * gw + i) + 1. Each cell yields segments between
    // edge ids, oriented with the hit side on the left.
    let h_edge = |i: i64, j: i64| 2 * ((j as usize) * gw + i as usize);
    let v_edge = |i: i64, j: i64| 2 * ((j as usize) * gw + i as usize) + 1;
    let mut next: std::collections::BTreeMap<usize, usize> = std::collections::BTreeMap::new();
    for j in 0..(gh as i64 - 1) {
        for i in 0..(gw as i64 - 1) {
            // Corners counter-clockwise in image space seen with v down: a=(i,j) b=(i+1,j)
            // c=(i+1,j+1) d=(i,j+1); edges: top ab, right bc, bottom dc, left ad.
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            let (top, right, bottom, left) = (h_edge(i, j), v_edge(i + 1, j), h_edge(i, j + 1), v_edge(i, j));
            let code = (a as u8) | (b as u8) << 1 | (c as u8) << 2 | (d as u8) << 3;
            let mut seg = |from: usize, to: usize| {
                next.insert(from, to);
            };
            // Walking around the cell a -> b -> c -> d, an outline enters on an edge where
            // hit turns to miss and leaves where miss turns to hit, keeping hits on the left.
            match code {
                0 | 15 => {}
                1 => seg(top, left),
                2 => seg(right, top),
                3 => seg(right, left),
                4 => seg(bottom, right),
                6 => seg(bottom, top),
                7 => seg(bottom, left),
                8 => seg(left, bottom),
                9 => seg(top, bottom),
                11 => seg(right, bottom),
                12 => seg(left, right),
                13 => seg(top, right),
                14 => seg(left, top),
                5 | 10 => {
                    // Saddle: the cell centre decides whether the two hits connect.
                    let centre = corner_uv(i, j) + DVec2::splat(0.5);
                    let joined = inside_image(i, j) && hit(centre.x, centre.y);
                    match (code, joined) {
                        (5, false) => {
                            seg(top, left);
                            seg(bottom, right);
                        }
                        (5, true) => {
                            seg(top, right);
                            seg(bottom, left);
                        }
                        (10, false) => {
                            seg(right, top);
                            seg(left, bottom);
                        }
                        _ => {
                            seg(left, top);
                            seg(right, bottom);
                        }
                    }
                }
                _ => unreachable!("four corners give codes 0..16"),
            }
        }
    }

    // The crossing point of an edge id: its hit corner first.
    let point_of = |e: usize| -> LimbPoint {
        let cell = e / 2;
        let (i, j) = ((cell % gw) as i64, (cell / gw) as i64);
        let (p, q) = if e.is_multiple_of(2) { ((i, j), (i + 1, j)) } else { ((i, j), (i, j + 1)) };
        if at(p.0, p.1) { crossing(p, q) } else { crossing(q, p) }
    };

    let mut loops = Vec::new();
    while let Some((&start, _)) = next.iter().next() {
        let mut ids = vec![start];
        let mut e = next.remove(&start).expect("present");
        while e != start {
            ids.push(e);
            match next.remove(&e) {
                Some(n) => e = n,
                None => break, // cannot happen on a closed grid; stop rather than loop
            }
        }
        loops.push(ids);
    }
    let mut outlines: Vec<Vec<LimbPoint>> = {
        use rayon::prelude::*;
        loops.par_iter().map(|ids| ids.iter().map(|&e| point_of(e)).collect()).collect()
    };
    outlines.sort_by(|a, b| b.len().cmp(&a.len()).then_with(|| a[0].u.total_cmp(&b[0].u)));
    outlines
}

/// limbs/NNNNNN.csv: `u, v, lit, border, contour, shadowed` (contour 0 is the longest outline).
pub fn to_csv(outlines: &[Vec<LimbPoint>]) -> Vec<u8> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(["u", "v", "lit", "border", "contour", "shadowed"]).expect("memory");
    for (k, o) in outlines.iter().enumerate() {
        for p in o {
            w.write_record([
                format!("{}", p.u),
                format!("{}", p.v),
                (p.lit as u8).to_string(),
                (p.border as u8).to_string(),
                k.to_string(),
                (p.shadowed as u8).to_string(),
            ])
            .expect("memory");
        }
    }
    w.into_inner().expect("memory")
}
