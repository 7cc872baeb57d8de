//! Wavefront OBJ shape models, read through tobj: positions (km, body frame) and faces, and
//! when asked for the albedo they carry (vertex colours, or texture coordinates for a texture).

use std::io::BufReader;
use std::path::Path;

use glam::{Vec2, Vec3};

use crate::error::{Error, Result};
use crate::geometry::albedo::{ModelAlbedo, Texture, grey};

/// Positions (km, body frame), triangles, and the albedo on the triangles' corners.
type RawModel = (Vec<Vec3>, Vec<[u32; 3]>, Option<ModelAlbedo>);

/// Read a Wavefront OBJ with tobj: positions (km, body frame) and faces, polygons
/// triangulated, all objects and groups concatenated. Materials, normals and texture
/// coordinates are ignored. tobj numbers each object's vertices in order of first use, so
/// vertex numbers in later errors follow that order, not the file's lines.
#[cfg(test)]
pub(super) fn read_obj(path: &Path) -> Result<(Vec<Vec3>, Vec<[u32; 3]>)> {
    read_obj_albedo(path, false, None).map(|(p, t, _)| (p, t))
}

/// [`read_obj`], with the albedo of its face corners: with `vertex_colours` each corner's
/// vertex colour (`v x y z r g b`, as stored) through [`grey`]; with a `texture`, each corner's
/// texture coordinates (`vt`, every face corner must have one: `f v/vt ...`) and the texture.
pub fn read_obj_albedo(path: &Path, vertex_colours: bool, texture: Option<Texture>) -> Result<RawModel> {
    let source = path.display().to_string();
    // Read here rather than by tobj, whose error drops the reason (missing, permission).
    let bytes = std::fs::read(path).map_err(|e| Error::read(path, e))?;
    if texture.is_some() {
        every_corner_has_texture_coordinates(&bytes, &source)?;
    }
    let options =
        tobj::LoadOptions { triangulate: true, ignore_points: true, ignore_lines: true, ..Default::default() };
    // Materials are not needed: never look for a .mtl file.
    let (models, _) = tobj::load_obj_buf(&mut BufReader::new(&bytes[..]), &options, |_| Ok(Default::default()))
        .map_err(|e| Error::input(&source, format!("not a readable OBJ file: {e}")))?;
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let mut factors: Vec<[f32; 3]> = Vec::new();
    let mut uv: Vec<[Vec2; 3]> = Vec::new();
    for model in &models {
        let m = &model.mesh;
        let base = positions.len() as u32;
        positions.extend(m.positions.chunks_exact(3).map(Vec3::from_slice));
        triangles.extend(m.indices.chunks_exact(3).map(|c| [c[0] + base, c[1] + base, c[2] + base]));
        if vertex_colours {
            if m.vertex_color.len() != m.positions.len() {
                return Err(Error::input(
                    &source,
                    format!(
                        "model.vertex_albedo: the vertices of object `{}` carry no colour (`v x y z r g b`)",
                        model.name
                    ),
                ));
            }
            let grey_of = |v: u32| {
                let c = &m.vertex_color[3 * v as usize..3 * v as usize + 3];
                grey(c[0], c[1], c[2])
            };
            factors.extend(m.indices.chunks_exact(3).map(|c| [grey_of(c[0]), grey_of(c[1]), grey_of(c[2])]));
        }
        if texture.is_some() {
            if m.texcoords.is_empty() || m.texcoord_indices.len() != m.indices.len() {
                return Err(Error::input(
                    &source,
                    format!("model.albedo_texture: object `{}` has no texture coordinates (`vt`)", model.name),
                ));
            }
            let at = |i: u32| {
                let k = 2 * i as usize;
                Vec2::new(m.texcoords[k], m.texcoords[k + 1])
            };
            uv.extend(m.texcoord_indices.chunks_exact(3).map(|c| [at(c[0]), at(c[1]), at(c[2])]));
        }
    }
    let albedo = match texture {
        Some(texture) => Some(ModelAlbedo::Texture { uv, texture }),
        None if vertex_colours => {
            if let Some((f, v)) = factors.iter().flatten().enumerate().find(|(_, v)| !(v.is_finite() && **v >= 0.0)) {
                return Err(Error::input_at(
                    &source,
                    format!("face {}", f / 3),
                    format!("model.vertex_albedo: vertex colour gives the factor {v}; expected a finite factor >= 0"),
                ));
            }
            Some(ModelAlbedo::Factors(factors))
        }
        None => None,
    };
    Ok((positions, triangles, albedo))
}

/// Refuses a face with a corner that has no texture coordinate (tobj would quietly lend it
/// the previous corner's), naming its line.
fn every_corner_has_texture_coordinates(bytes: &[u8], source: &str) -> Result<()> {
    for (n, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let line = String::from_utf8_lossy(line);
        let mut words = line.split_whitespace();
        if words.next() != Some("f") {
            continue;
        }
        for corner in words {
            let vt = corner.split('/').nth(1).unwrap_or("");
            if vt.is_empty() {
                return Err(Error::input_at(
                    source,
                    format!("line {}", n + 1),
                    format!(
                        "model.albedo_texture: face corner `{corner}` has no texture coordinate; a texture needs \
                         `f v/vt ...` at every corner"
                    ),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::load_mesh;
    use super::*;

    #[test]
    fn obj_groups_are_concatenated_and_welded() {
        // Two groups sharing an edge; each face in a separate `o`, so tobj duplicates vertices.
        let dir = std::env::temp_dir().join(format!("regolith_obj_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("Two.Obj");
        std::fs::write(&path, "mtllib none.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\no a\nf 1 2 3\no b\nf 1 3 4\n")
            .unwrap();
        let raw = read_obj(&path);
        let loaded = load_mesh(&path);
        std::fs::remove_dir_all(&dir).unwrap();
        let (p, t) = raw.unwrap();
        assert_eq!((p.len(), t.len()), (6, 2));
        let (m, r) = loaded.unwrap();
        assert_eq!((m.vertex_count(), r.welded_vertices, r.closed), (4, 2, false));
        assert!((m.area() - 1.0).abs() < 1e-12);
    }
}
