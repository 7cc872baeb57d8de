//! Albedo a shape-model file carries ([`ModelAlbedo`]): a factor at every face corner (a PLY's
//! per-vertex `albedo` or colour, an OBJ's vertex colours), or texture coordinates at every
//! face corner and the image they index ([`Texture`]). Values are factors on the photometric
//! law's albedo parameter (1: the law's own), read as linear numbers: 8-bit values over 255,
//! 16-bit over 65535, floats as stored, a colour through [`grey`].
//!
//! Per face corner rather than per vertex, so that what the file gives two faces at one
//! position (a texture seam, a colour edge) survives the welding of their vertices; subdivision
//! and refinement split the corners with their faces ([`split_corners`]).

use std::path::Path;

use glam::Vec2;

use crate::error::{Error, Result};

/// The albedo of a shape model, on its faces (in the order of the mesh's triangles).
#[derive(Debug, Clone, PartialEq)]
pub enum ModelAlbedo {
    /// A factor at each corner of each face, interpolated barycentrically.
    Factors(Vec<[f32; 3]>),
    /// Texture coordinates at each corner of each face (interpolated barycentrically) and the
    /// image of factors they index (bilinear).
    Texture { uv: Vec<[Vec2; 3]>, texture: Texture },
}

impl ModelAlbedo {
    /// Corner values for the faces `faces` of the input, in the order the mesh keeps them
    /// (`Mesh::from_raw_traced`'s face sources), corners 1 and 2 swapped when it flipped them.
    pub fn kept(self, faces: &[u32], flipped: bool) -> Self {
        fn pick<T: Copy>(corners: &[[T; 3]], faces: &[u32], flipped: bool) -> Vec<[T; 3]> {
            faces
                .iter()
                .map(|&f| {
                    let c = corners[f as usize];
                    if flipped { [c[0], c[2], c[1]] } else { c }
                })
                .collect()
        }
        match self {
            ModelAlbedo::Factors(c) => ModelAlbedo::Factors(pick(&c, faces, flipped)),
            ModelAlbedo::Texture { uv, texture } => ModelAlbedo::Texture { uv: pick(&uv, faces, flipped), texture },
        }
    }

    /// The corners after a mesh operation that splits faces, through `split` (see
    /// [`split_corners`]); each new corner at the midpoint of two old ones.
    pub fn split(self, split: impl Fn(&mut dyn CornerValues)) -> Self {
        match self {
            ModelAlbedo::Factors(mut c) => {
                split(&mut c);
                ModelAlbedo::Factors(c)
            }
            ModelAlbedo::Texture { mut uv, texture } => {
                split(&mut uv);
                ModelAlbedo::Texture { uv, texture }
            }
        }
    }

    /// The factor at barycentric coordinates (b0, b1, b2) of face `f`.
    #[inline]
    pub fn at(&self, f: usize, b0: f32, b1: f32, b2: f32) -> f32 {
        match self {
            ModelAlbedo::Factors(c) => {
                let c = c[f];
                c[0] * b0 + c[1] * b1 + c[2] * b2
            }
            ModelAlbedo::Texture { uv, texture } => {
                let c = uv[f];
                texture.bilinear(c[0] * b0 + c[1] * b1 + c[2] * b2)
            }
        }
    }

    /// The smallest and largest factor anywhere (barycentric and bilinear interpolation stay
    /// within the values interpolated).
    pub fn range(&self) -> (f32, f32) {
        let fold =
            |it: &mut dyn Iterator<Item = f32>| it.fold((f32::INFINITY, 0.0f32), |(lo, hi), x| (lo.min(x), hi.max(x)));
        match self {
            ModelAlbedo::Factors(c) => fold(&mut c.iter().flatten().copied()),
            ModelAlbedo::Texture { texture, .. } => fold(&mut texture.texels.iter().copied()),
        }
    }

    /// Memory held, bytes.
    pub fn memory_bytes(&self) -> usize {
        match self {
            ModelAlbedo::Factors(c) => 12 * c.len(),
            ModelAlbedo::Texture { uv, texture } => 24 * uv.len() + 4 * texture.texels.len(),
        }
    }
}

/// Per-face-corner values that a face split interpolates: the corner values of a new vertex
/// on an edge are the midpoint of the edge's two corners on that face.
pub trait CornerValues {
    /// Face `t` = corners (A, B, C), its edge `k` = (corner k, corner k + 1) split at its
    /// midpoint M: face `t` becomes (A, M, C) and (M, B, C) is appended (corners in the order
    /// k, k + 1, k + 2 of the old face).
    fn bisect(&mut self, t: usize, k: usize);
    /// Every face (A, B, C) becomes the four (A, AB, CA), (AB, B, BC), (CA, BC, C), (AB, BC,
    /// CA), faces 4f..4f+4 (Loop subdivision's order), with AB the midpoint of A and B.
    fn quarter(&mut self);
}

impl<T: Midpoint> CornerValues for Vec<[T; 3]> {
    fn bisect(&mut self, t: usize, k: usize) {
        let c = self[t];
        let (a, b, c) = (c[k], c[(k + 1) % 3], c[(k + 2) % 3]);
        let m = a.midpoint(b);
        self[t] = [a, m, c];
        self.push([m, b, c]);
    }

    fn quarter(&mut self) {
        let old = std::mem::take(self);
        self.reserve(4 * old.len());
        for [a, b, c] in old {
            let (ab, bc, ca) = (a.midpoint(b), b.midpoint(c), c.midpoint(a));
            self.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
    }
}

/// Values halfway between two corners.
pub trait Midpoint: Copy {
    fn midpoint(self, other: Self) -> Self;
}

impl Midpoint for f32 {
    fn midpoint(self, other: f32) -> f32 {
        0.5 * (self + other)
    }
}

impl Midpoint for Vec2 {
    fn midpoint(self, other: Vec2) -> Vec2 {
        0.5 * (self + other)
    }
}

/// Replays splits on corner values: `levels` of quartering (Loop subdivision) or a list of
/// bisections (local refinement), as the mesh operations did them to the faces.
pub fn split_corners(corners: &mut dyn CornerValues, quarters: u32, bisections: &[(u32, u8)]) {
    for _ in 0..quarters {
        corners.quarter();
    }
    for &(t, k) in bisections {
        corners.bisect(t as usize, k as usize);
    }
}

/// The grey value of a colour (linear R, G, B): CIE luminance Y with the Rec. 709 / sRGB
/// primaries' weights, 0.2126 R + 0.7152 G + 0.0722 B: the brightness a panchromatic
/// camera sees of it to the accuracy a display colour allows.
#[inline]
pub fn grey(r: f32, g: f32, b: f32) -> f32 {
    0.2126 * r + 0.7152 * g + 0.0722 * b
}

/// An image of albedo factors, row 0 at the top as stored, for [`Self::bilinear`] lookup.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    /// Row-major, row 0 the image's top row.
    pub texels: Vec<f32>,
}

impl Texture {
    /// Reads a PNG (grey, grey + alpha, RGB or RGBA; 8 or 16 bits; alpha ignored): each texel
    /// its value over 255 (65535), a colour through [`grey`]. Errors name the file; `key` is
    /// the scenario key that named it.
    pub fn from_png(path: &Path, key: &str) -> Result<Self> {
        let source = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| Error::read(path, e))?;
        let image = image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
            .map_err(|e| Error::input(&source, format!("{key}: not a readable PNG image: {e}")))?;
        let (width, height) = (image.width(), image.height());
        let rgb = image.into_rgb32f();
        let texels = rgb.pixels().map(|p| grey(p[0], p[1], p[2])).collect();
        Ok(Texture { width, height, texels })
    }

    /// The factor at texture coordinates `uv` as OBJ and Blender state them: u along the
    /// image's columns from its left edge, v along its rows from its bottom edge, both 0 to 1
    /// across the image; outside [0, 1) the image repeats (wraps). Bilinear between texel
    /// centres, wrapping across the edges.
    #[inline]
    pub fn bilinear(&self, uv: Vec2) -> f32 {
        let (w, h) = (self.width as i64, self.height as i64);
        // Texel (i, j) has its centre at u = (i + 0.5) / w, v = 1 - (j + 0.5) / h.
        let x = uv.x as f64 * w as f64 - 0.5;
        let y = (1.0 - uv.y as f64) * h as f64 - 0.5;
        if !(x.is_finite() && y.is_finite()) {
            return self.texels[0];
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let (i0, j0) = ((x0 as i64).rem_euclid(w), (y0 as i64).rem_euclid(h));
        let (i1, j1) = ((i0 + 1) % w, (j0 + 1) % h);
        let t = |i: i64, j: i64| self.texels[(j * w + i) as usize];
        let top = t(i0, j0) + fx * (t(i1, j0) - t(i0, j0));
        let bottom = t(i0, j1) + fx * (t(i1, j1) - t(i0, j1));
        top + fy * (bottom - top)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2 x 2 texture: top row 0.1, 0.2; bottom row 0.3, 0.4.
    fn quad() -> Texture {
        Texture { width: 2, height: 2, texels: vec![0.1, 0.2, 0.3, 0.4] }
    }

    #[test]
    fn texel_centres_read_their_texel_with_v_up_from_the_bottom() {
        let t = quad();
        let at = |u: f32, v: f32| t.bilinear(Vec2::new(u, v));
        // Bottom-left texel (row 1, column 0) sits at u = 0.25, v = 0.25.
        assert!((at(0.25, 0.25) - 0.3).abs() < 1e-6);
        assert!((at(0.75, 0.25) - 0.4).abs() < 1e-6);
        assert!((at(0.25, 0.75) - 0.1).abs() < 1e-6);
        assert!((at(0.75, 0.75) - 0.2).abs() < 1e-6);
        // Halfway between two texel centres: their mean; the image's centre: all four.
        assert!((at(0.5, 0.25) - 0.35).abs() < 1e-6);
        assert!((at(0.5, 0.5) - 0.25).abs() < 1e-6);
        // The edges wrap: u = 0 is halfway between the right and left columns.
        assert!((at(0.0, 0.25) - 0.35).abs() < 1e-6);
        assert!((at(1.25, -0.75) - 0.3).abs() < 1e-6, "repeats beyond [0, 1)");
        assert!(at(f32::NAN, 0.5).is_finite());
    }

    #[test]
    fn corner_splits_put_midpoints_where_the_faces_split() {
        // Corner values that are a linear function of the corner: every split corner must be
        // that function at the split point.
        let mut c: Vec<[f32; 3]> = vec![[0.0, 1.0, 2.0]];
        split_corners(&mut c, 1, &[(0, 1), (4, 2)]);
        assert_eq!(c[1], [0.5, 1.0, 1.5]);
        assert_eq!(c[3], [0.5, 1.5, 1.0]);
        // Face 0 = (0, 0.5, 1): its edge 1 = (0.5, 1) bisected: (0.5, 0.75, 0) kept at 0 and
        // (0.75, 1, 0) appended as face 4, which is split again at its edge 2 = (0, 0.75).
        assert_eq!(c[0], [0.5, 0.75, 0.0]);
        assert_eq!(c[5], [0.375, 0.75, 1.0]);
        assert_eq!(c[4], [0.0, 0.375, 1.0]);
        assert_eq!(c.len(), 6);
    }

    #[test]
    fn kept_faces_follow_the_mesh_and_its_flip() {
        let m = ModelAlbedo::Factors(vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        assert_eq!(m.clone().kept(&[1], false), ModelAlbedo::Factors(vec![[4.0, 5.0, 6.0]]));
        assert_eq!(m.kept(&[1, 0], true), ModelAlbedo::Factors(vec![[4.0, 6.0, 5.0], [1.0, 3.0, 2.0]]));
        assert_eq!(grey(1.0, 1.0, 1.0), 1.0);
        assert!((grey(1.0, 0.0, 0.0) - 0.2126).abs() < 1e-7 && (grey(0.0, 0.0, 1.0) - 0.0722).abs() < 1e-7);
    }
}
