//! Shape-model files: [`load_mesh`] reads one by its extension (one file per format: `obj`,
//! `ply`) and hands the raw positions and triangles to [`Mesh::from_raw`], the one place where
//! every mesh is checked and cleaned (welding, degenerate faces, orientation); [`load_model`]
//! also reads the albedo the file carries ([`ModelAlbedo`]), which follows the faces through
//! the cleaning.
//!
//! Coordinates are taken as they are: km, in the body-fixed frame of the model.

mod obj;
mod ply;

pub use ply::write_ply;

use std::path::{Path, PathBuf};

use super::albedo::{ModelAlbedo, Texture};
use super::mesh::{Mesh, MeshReport};
use crate::error::{Error, Result};

/// Load OBJ or PLY (chosen by extension, case-insensitive; anything else is an error listing
/// the two), km, body frame; then [`Mesh::from_raw`].
pub fn load_mesh(path: &Path) -> Result<(Mesh, MeshReport)> {
    load_model(path, &AlbedoRequest::default()).map(|(mesh, report, _)| (mesh, report))
}

/// Which albedo to read from a model file: the scenario's `model.vertex_albedo` (a PLY's
/// per-vertex `albedo` or colour, an OBJ's vertex colours) and `model.albedo_texture` (a PNG
/// on an OBJ's texture coordinates).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AlbedoRequest {
    pub vertex: bool,
    pub texture: Option<PathBuf>,
}

/// [`load_mesh`], with the albedo `albedo` asks for on the cleaned mesh's faces (None when it
/// asks for none). Errors name the file, and the key that asked.
pub fn load_model(path: &Path, albedo: &AlbedoRequest) -> Result<(Mesh, MeshReport, Option<ModelAlbedo>)> {
    let source = path.display().to_string();
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let texture = match &albedo.texture {
        Some(t) if ext.as_deref() == Some("obj") => Some(Texture::from_png(t, "model.albedo_texture")?),
        Some(_) => {
            return Err(Error::input(
                source,
                "model.albedo_texture: a texture needs texture coordinates, read from an OBJ's `vt`; this model \
                 is not an OBJ (a PLY's albedo comes per vertex: model.vertex_albedo)",
            ));
        }
        None => None,
    };
    let (positions, triangles, corners) = match ext.as_deref() {
        Some("ply") => {
            let bytes = std::fs::read(path).map_err(|e| Error::read(path, e))?;
            let (p, t, a) = ply::parse_ply_albedo(&bytes, &source, albedo.vertex)?;
            let corners = a.map(|a| ModelAlbedo::Factors(t.iter().map(|f| f.map(|v| a[v as usize])).collect()));
            (p, t, corners)
        }
        Some("obj") => obj::read_obj_albedo(path, albedo.vertex, texture)?,
        _ => {
            let found = ext.map_or("no extension".to_string(), |e| format!("extension `.{e}`"));
            return Err(Error::input(source, format!("unknown shape-model format ({found}): expected .obj or .ply")));
        }
    };
    let (mesh, report, kept) = Mesh::from_raw_traced(positions, triangles, &source)?;
    Ok((mesh, report, corners.map(|c| c.kept(&kept, report.flipped))))
}

/// A shape model the project ships in `models/` (provenance and licence in models/README.md),
/// for the unit tests of the modules that load real bodies.
#[cfg(test)]
pub(crate) fn shipped_model(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(name)
}

#[cfg(test)]
mod tests {
    //! `input_message` serves the tests of both formats.
    use super::*;
    use crate::geometry::shapes::icosphere;
    use std::time::Instant;

    pub(super) fn input_message<T>(r: Result<T>) -> String {
        match r {
            Ok(_) => panic!("expected an error"),
            Err(e) => {
                assert!(e.is_input(), "expected an input error, got {e}");
                e.to_string()
            }
        }
    }

    #[test]
    fn every_shared_model_loads_closed_outward_with_the_readme_counts() {
        // (file, faces, vertices as in the README, unused vertices, bounding radius range km).
        // 67p.ply carries one vertex (number 9201) that no face uses: V = F/2 + 2 for a closed
        // genus-0 mesh says 48,419, and the cleaned mesh has exactly that.
        let table = [
            ("67p.ply", 96_834, 48_420, 1, 2.5..3.5),
            ("bennu.ply", 196_608, 98_306, 0, 0.25..0.30),
            ("didymos.ply", 49_152, 24_578, 0, 0.35..0.50),
            ("lutetia.ply", 47_784, 23_894, 0, 55.0..70.0),
            ("itokawa_12k.obj", 12_288, 6_146, 0, 0.25..0.40),
            ("itokawa_768.obj", 768, 386, 0, 0.25..0.40),
        ];
        for (name, faces, vertices, unused, radius) in table {
            let path = shipped_model(name);
            let (raw_p, raw_t) = if name.ends_with(".ply") {
                ply::parse_ply(&std::fs::read(&path).unwrap(), name).unwrap()
            } else {
                obj::read_obj(&path).unwrap()
            };
            assert_eq!((raw_t.len(), raw_p.len()), (faces, vertices), "{name}: raw counts");
            let start = Instant::now();
            let (m, report) = load_mesh(&path).unwrap();
            let ms = start.elapsed().as_secs_f64() * 1e3;
            let r = m.bounding_radius();
            let outward = m.normals.iter().zip(&m.positions).filter(|(n, p)| n.dot(**p) > 0.0).count() as f64
                / m.vertex_count() as f64;
            println!(
                "{name}: {} faces, {} vertices, bounding radius {r:.4} km, volume {:.6} km^3, \
                 area {:.5} km^2, outward normals {:.4}%, {report:?}, {ms:.1} ms",
                m.face_count(),
                m.vertex_count(),
                m.signed_volume(),
                m.area(),
                100.0 * outward
            );
            assert_eq!((m.face_count(), m.vertex_count()), (faces, vertices - unused), "{name}");
            assert_eq!((report.welded_vertices, report.dropped_faces), (0, 0), "{name}");
            assert_eq!(m.vertex_count(), m.face_count() / 2 + 2, "{name}: Euler characteristic of a sphere");
            assert!(report.closed && m.is_closed(), "{name} not closed");
            assert!(!report.flipped, "{name}");
            assert!(m.signed_volume() > 0.0, "{name}");
            assert!(radius.contains(&r), "{name}: bounding radius {r}");
            assert_eq!(m.normals.len(), m.vertex_count());
            assert!(m.normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-5), "{name}: normals not unit");
            // Bennu is star-shaped: essentially every normal points away from the centre. The
            // others have concavities (67P's neck) but are still outward by a wide margin.
            let min_outward = if name == "bennu.ply" { 0.999 } else { 0.9 };
            assert!(outward > min_outward, "{name}: only {outward} of normals outward");
        }
    }

    #[test]
    fn several_million_faces_load() {
        let level = 9; // 5,242,880 faces
        let start = Instant::now();
        let sphere = icosphere(1.0, level);
        let made = start.elapsed();
        let path = std::env::temp_dir().join(format!("regolith_big_{}.ply", std::process::id()));
        let mut file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        write_ply(&sphere, &mut file).unwrap();
        file.into_inner().unwrap().sync_all().unwrap();
        let start = Instant::now();
        let result = load_mesh(&path);
        let loaded = start.elapsed();
        std::fs::remove_file(&path).unwrap();
        let (m, report) = result.unwrap();
        println!(
            "icosphere level {level}: {} faces, generated in {:.2} s, load_mesh {:.2} s",
            m.face_count(),
            made.as_secs_f64(),
            loaded.as_secs_f64()
        );
        assert_eq!(m.face_count(), 20 << (2 * level));
        assert_eq!(m.positions, sphere.positions);
        assert!(report.closed && report.welded_vertices == 0 && report.dropped_faces == 0);
    }

    #[test]
    fn file_level_errors_name_the_file() {
        let dir = std::env::temp_dir().join(format!("regolith_load_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |name: &str, text: &str| {
            let p = dir.join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let cases = [
            (dir.join("absent.ply"), vec!["absent.ply", "cannot read"]),
            (dir.join("absent.OBJ"), vec!["absent.OBJ", "cannot read"]),
            (write("shape.stl", "solid"), vec!["shape.stl", "unknown shape-model format", ".obj or .ply"]),
            (write("noext", "v 0 0 0"), vec!["noext", "no extension", ".obj or .ply"]),
            (write("empty.ply", ""), vec!["empty.ply", "empty file"]),
            (write("empty.obj", ""), vec!["empty.obj", "no vertices"]),
            (write("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"), vec!["range.obj", "out of bounds"]),
            (write("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"), vec!["nan.obj: vertex 1", "non-finite"]),
        ];
        let results: Vec<_> = cases.iter().map(|(p, _)| load_mesh(p).map(|_| ())).collect();
        std::fs::remove_dir_all(&dir).unwrap();
        for ((_, wanted), result) in cases.iter().zip(results) {
            let msg = input_message(result);
            for w in wanted {
                assert!(msg.contains(w), "`{msg}` lacks `{w}`");
            }
        }
    }

    /// A PLY square in z = 0 (two faces sharing the diagonal 0-2) with `props` after x, y, z
    /// and each vertex's values `vals` (ASCII).
    fn square_ply(props: &str, vals: [&str; 4]) -> String {
        let corners = ["-1 -1 0", "1 -1 0", "1 1 0", "-1 1 0"];
        let rows: Vec<String> = corners.iter().zip(vals).map(|(c, v)| format!("{c} {v}")).collect();
        format!(
            "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n{props}\
             element face 2\nproperty list uchar int vertex_indices\nend_header\n{}\n3 0 1 2\n3 0 2 3\n",
            rows.join("\n")
        )
    }

    #[test]
    fn ply_vertex_albedo_and_colour_reach_the_face_corners() {
        let dir = std::env::temp_dir().join(format!("regolith_ply_albedo_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |name: &str, text: String| {
            let p = dir.join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let vertex = AlbedoRequest { vertex: true, texture: None };
        let cases = [
            (
                "albedo.ply",
                square_ply("property float albedo\n", ["0.5", "1", "1.5", "2"]),
                [[0.5, 1.0, 1.5], [0.5, 1.5, 2.0]],
            ),
            (
                "rgb.ply",
                square_ply(
                    "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n",
                    ["255 0 0 9", "0 255 0 9", "0 0 255 9", "255 255 255 0"],
                ),
                [[0.2126, 0.7152, 0.0722], [0.2126, 0.0722, 1.0]],
            ),
            (
                "rgb16.ply",
                square_ply(
                    "property ushort red\nproperty float green\nproperty ushort blue\n",
                    ["65535 0 0", "0 0.5 0", "0 0 65535", "0 2 0"],
                ),
                [[0.2126, 0.3576, 0.0722], [0.2126, 0.0722, 1.4304]],
            ),
        ];
        for (name, text, want) in cases {
            let path = write(name, text);
            let (mesh, _, albedo) = load_model(&path, &vertex).unwrap();
            assert_eq!(mesh.face_count(), 2);
            let Some(crate::geometry::albedo::ModelAlbedo::Factors(c)) = albedo else { panic!("{name}: no factors") };
            for (got, want) in c.iter().flatten().zip(want.iter().flatten()) {
                assert!((got - want).abs() < 1e-6, "{name}: {c:?} vs {want:?}");
            }
            // Unasked, the same file gives the mesh alone.
            assert!(load_model(&path, &AlbedoRequest::default()).unwrap().2.is_none());
        }
        let bad = [
            (
                "int.ply",
                square_ply("property uchar albedo\n", ["1", "1", "1", "1"]),
                vec!["int.ply", "vertex property `albedo`", "is uchar", "float or double", "model.vertex_albedo"],
            ),
            (
                "neg.ply",
                square_ply("property float albedo\n", ["1", "-0.2", "1", "1"]),
                vec!["neg.ply: vertex 1", "-0.2", ">= 0"],
            ),
            (
                "nan.ply",
                square_ply("property double albedo\n", ["1", "1", "nan", "1"]),
                vec!["nan.ply: vertex 2", "finite"],
            ),
            (
                "none.ply",
                square_ply("property float nx\n", ["1", "1", "1", "1"]),
                vec!["none.ply", "no `albedo` property", "red, green, blue"],
            ),
            (
                "short.ply",
                square_ply("property short red\nproperty short green\nproperty short blue\n", ["1 1 1"; 4]),
                vec!["vertex property `red`", "uchar, ushort"],
            ),
        ];
        let mut messages = Vec::new();
        for (name, text, wanted) in bad {
            let path = write(name, text);
            messages.push((input_message(load_model(&path, &vertex)), wanted));
        }
        std::fs::remove_dir_all(&dir).unwrap();
        for (msg, wanted) in messages {
            for w in wanted {
                assert!(msg.contains(w), "`{msg}` lacks `{w}`");
            }
        }
    }

    #[test]
    fn obj_texture_coordinates_reach_the_face_corners_and_missing_ones_are_refused() {
        let dir = std::env::temp_dir().join(format!("regolith_obj_texture_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let png = dir.join("t.png");
        image::GrayImage::from_raw(2, 1, vec![0, 255]).unwrap().save(&png).unwrap();
        let plate = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n";
        let write = |name: &str, text: String| {
            let p = dir.join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let good = write("plate.obj", format!("{plate}f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n"));
        let textured = AlbedoRequest { vertex: false, texture: Some(png.clone()) };
        let (mesh, _, albedo) = load_model(&good, &textured).unwrap();
        let Some(crate::geometry::albedo::ModelAlbedo::Texture { uv, texture }) = albedo else { panic!("no texture") };
        assert_eq!((texture.width, texture.height, texture.texels.clone()), (2, 1, vec![0.0, 1.0]));
        // Each corner's uv is its position mapped from [-1, 1] to [0, 1].
        for (t, c) in mesh.triangles.iter().zip(&uv) {
            for k in 0..3 {
                let p = mesh.positions[t[k] as usize];
                assert_eq!(c[k], glam::Vec2::new(0.5 * (p.x + 1.0), 0.5 * (p.y + 1.0)));
            }
        }
        // A quad is triangulated with its corners' uvs.
        let quad = write("quad.obj", format!("{plate}f 1/1 2/2 3/3 4/4\n"));
        assert_eq!(load_model(&quad, &textured).unwrap().0.face_count(), 2);
        let cases = [
            (
                write("gap.obj", format!("{plate}f 1/1 2/2 3/3\nf 1/1 3 4/4\n")),
                textured.clone(),
                vec!["gap.obj: line 10", "`3`", "model.albedo_texture"],
            ),
            (
                write("nouv.obj", format!("{plate}f 1 2 3\n")),
                textured.clone(),
                vec!["nouv.obj: line 9", "model.albedo_texture"],
            ),
            (
                good.clone(),
                AlbedoRequest { vertex: false, texture: Some(dir.join("absent.png")) },
                vec!["absent.png", "cannot read"],
            ),
            (
                good.clone(),
                AlbedoRequest { vertex: false, texture: Some(good.clone()) },
                vec!["plate.obj", "model.albedo_texture", "not a readable PNG"],
            ),
            (
                write("plate.ply", square_ply("", ["", "", "", ""])),
                textured.clone(),
                vec!["plate.ply", "model.albedo_texture", "not an OBJ"],
            ),
            (
                good.clone(),
                AlbedoRequest { vertex: true, texture: None },
                vec!["plate.obj", "model.vertex_albedo", "no colour"],
            ),
        ];
        let messages: Vec<_> = cases.iter().map(|(p, r, w)| (input_message(load_model(p, r)), w.clone())).collect();
        // OBJ vertex colours: v x y z r g b.
        let coloured = write("colour.obj", "v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n".into());
        let (_, _, c) = load_model(&coloured, &AlbedoRequest { vertex: true, texture: None }).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        for (msg, wanted) in messages {
            for w in wanted {
                assert!(msg.contains(w), "`{msg}` lacks `{w}`");
            }
        }
        let Some(crate::geometry::albedo::ModelAlbedo::Factors(c)) = c else { panic!("no factors") };
        assert_eq!(c, vec![[0.2126, 0.7152, 0.0722]]);
    }
}
