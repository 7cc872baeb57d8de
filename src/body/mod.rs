//! The body to render: a shape model from a file or one the program generates itself, then
//! refined procedurally the way the PoliMi minor-body generator does it in Blender, but as
//! geometry: subdivision, relief, craters (with the mesh refined under them where the camera
//! will resolve them), and boulders placed as instances of a rock library.
//!
//! Order: load (and measure the model's resolution) -> subdivide (models under
//! `subdivide_below_vertices`) -> craters drawn on that surface -> local refinement ->
//! displacement by relief and craters along the normals -> normals -> boulders on the final
//! surface -> what absolute populations leave to the photometry -> the albedo factors (the
//! file's, split with the faces; the field's at the final vertices; the boulders' draws). A
//! family adds detail only below a model file's resolution (`scale`); absolute populations draw
//! as geometry only what the camera resolves at the trajectory's closest approach and fold the
//! rest into a roughness (`unresolved`). Every random choice derives from the scenario seed, so
//! the same seed gives the same body bit for bit.

pub mod albedo;
pub mod boulders;
pub mod catalogue;
pub mod config;
pub mod craters;
pub mod families;
pub mod noise;
pub mod population;
pub mod refine;
pub mod relief;
pub mod rocks;
pub mod scale;
pub mod subdivide;
pub mod unresolved;

use std::path::Path;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::accel::blas::MeshBvh;
use crate::accel::instances::InstanceField;
use crate::error::Result;
use crate::geometry::albedo::{ModelAlbedo, split_corners};
use crate::geometry::load::{AlbedoRequest, load_model};
use crate::geometry::mesh::{Mesh, MeshReport};
use crate::geometry::shapes;
use crate::hash::{GOLDEN_GAMMA, mix64, sha256_hex};
use albedo::{AlbedoField, SurfaceAlbedo};
use boulders::Boulder;
use config::BodyConfig;
use craters::{Crater, CraterField};
use population::Bounds;
use relief::Relief;
use scale::ScaleCut;
use unresolved::Unresolved;

/// The scenario's `model` table: the shape model, a file (OBJ or PLY, km, body frame) or a body the program generates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    /// OBJ or PLY path; empty: generate `shape`.
    pub file: String,
    /// Generated shape: `potato` (lumpy asteroid), `sphere`, `ellipsoid`, `square` (flat plate
    /// in z = 0 facing +z).
    pub shape: String,
    /// Radius of `potato` and `sphere`, half the side of `square`, km.
    pub radius_km: f64,
    /// Semi-axes of `ellipsoid` along body x, y, z, km.
    pub radii_km: [f64; 3],
    /// Axis ratios of `potato`.
    pub elongation: [f64; 3],
    /// Relief of `potato` as a fraction of its radius.
    pub lumpiness: f64,
    /// Icosphere subdivision levels of generated shapes (20 * 4^n faces).
    pub subdivisions: u32,
    /// Read the file's per-vertex albedo factors: a PLY's `albedo` (or `red, green, blue`), an
    /// OBJ's vertex colours.
    pub vertex_albedo: bool,
    /// PNG of albedo factors on an OBJ's texture coordinates; empty: none.
    pub albedo_texture: String,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            file: String::new(),
            shape: "potato".into(),
            radius_km: 0.5,
            radii_km: [0.6, 0.45, 0.35],
            elongation: [1.3, 1.0, 0.8],
            lumpiness: 0.12,
            subdivisions: 6,
            vertex_albedo: false,
            albedo_texture: String::new(),
        }
    }
}

/// The body as rendered: plain data for the manifest and body.json.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BodyInfo {
    /// The model file, or `generated:<shape>`.
    pub source: String,
    /// SHA-256 of the model file's bytes (absent for generated bodies).
    pub source_sha256: Option<String>,
    pub faces: usize,
    pub vertices: usize,
    /// Largest distance of the surface from the body centre, km.
    pub bounding_radius_km: f64,
    pub welded_vertices: usize,
    pub dropped_faces: usize,
    pub flipped: bool,
    pub closed: bool,
    /// Procedural family and what it added.
    pub family: String,
    pub subdivision_levels: u32,
    /// Edges split by the local refinement under craters, and whether it hit its face cap.
    pub refine_splits: usize,
    pub refine_capped: bool,
    pub craters: usize,
    pub boulders: usize,
    /// Relief octaves carried by the shading normal rather than the mesh.
    pub bump_octaves: u32,
    /// The shape model's resolution the families stay under, m (none for a generated shape).
    pub model_resolution_m: Option<f64>,
    /// A pixel's footprint on the surface at the trajectory's closest approach, m.
    pub ground_sample_m: Option<f64>,
    /// Hapke mean slope of the craters and boulders too small to draw, folded into the
    /// photometry, deg (0: none).
    pub unresolved_theta_bar_deg: f64,
    /// Share of the ground the folded boulders cover.
    pub unresolved_boulder_cover: f64,
}

/// The shape model as loaded (and subdivided), before any procedural feature.
pub struct BaseBody {
    /// Body frame, km.
    pub mesh: Mesh,
    pub info: BodyInfo,
    /// The albedo factors the model file carries, on the mesh's faces.
    pub albedo: Option<ModelAlbedo>,
    /// The resolution the families stay under (None: a generated shape without
    /// `body.model_resolution_m`).
    pub cut: Option<ScaleCut>,
}

/// The finished body.
pub struct Body {
    /// The refined, displaced surface without boulders, body frame, km.
    pub mesh: Mesh,
    pub info: BodyInfo,
    /// Octaves finer than the mesh, for the shading normal.
    pub relief: Option<Relief>,
    pub craters: Vec<Crater>,
    pub boulders: Vec<Boulder>,
    /// The rock library the boulders instance (prototype frame, longest extent 1).
    pub prototypes: Vec<Mesh>,
    /// The surface's tree, when boulder placement needed it (the scene reuses it).
    pub tree: Option<MeshBvh>,
    /// The albedo factor over the surface and the boulders.
    pub albedo: SurfaceAlbedo,
    /// The detail too small to draw, for the photometry ([`Unresolved::theta_bar`]).
    pub unresolved: Unresolved,
}

impl Body {
    /// The boulders as a second-level acceleration structure.
    pub fn instance_field(&self) -> Option<InstanceField> {
        (!self.boulders.is_empty())
            .then(|| InstanceField::new(self.prototypes.clone(), self.boulders.iter().map(|b| b.placement()).collect()))
    }

    /// Whether there is a feature catalogue to write.
    pub fn has_features(&self) -> bool {
        !self.craters.is_empty() || !self.boulders.is_empty()
    }
}

/// Loads or generates the model `m` (a generated one from `seed`) and subdivides it if it is
/// coarse (by `cfg`).
pub fn load(m: &ModelConfig, cfg: &BodyConfig, seed: u64) -> Result<BaseBody> {
    let (mut mesh, report, source, source_sha256, mut albedo) = if m.file.is_empty() {
        let mesh = generate(m, seed);
        let report = MeshReport { welded_vertices: 0, dropped_faces: 0, flipped: false, closed: mesh.is_closed() };
        (mesh, report, format!("generated:{}", m.shape), None, None)
    } else {
        let path = Path::new(&m.file);
        let bytes = std::fs::read(path).map_err(|e| crate::error::Error::read(path, e))?;
        let request = AlbedoRequest {
            vertex: m.vertex_albedo,
            texture: (!m.albedo_texture.is_empty()).then(|| m.albedo_texture.clone().into()),
        };
        let (mesh, report, albedo) = load_model(path, &request)?;
        (mesh, report, m.file.clone(), Some(sha256_hex(&bytes)), albedo)
    };
    // The model's resolution, before subdivision adds faces without information; a generated
    // shape is exact.
    let resolution_km = if cfg.model_resolution_m > 0.0 {
        Some(cfg.model_resolution_m as f32 * 1e-3)
    } else {
        (!m.file.is_empty()).then(|| scale::median_edge_km(&mesh)).filter(|e| *e > 0.0)
    };
    let mut subdivided = 0;
    if mesh.vertex_count() < cfg.subdivide_below_vertices && cfg.subdivision_levels > 0 {
        mesh = subdivide::subdivide(&mesh, cfg.subdivision_levels);
        subdivided = cfg.subdivision_levels;
        albedo = albedo.map(|a| a.split(|c| split_corners(c, subdivided, &[])));
    }
    let info = BodyInfo {
        source,
        source_sha256,
        faces: mesh.face_count(),
        vertices: mesh.vertex_count(),
        bounding_radius_km: mesh.bounding_radius() as f64,
        welded_vertices: report.welded_vertices,
        dropped_faces: report.dropped_faces,
        flipped: report.flipped,
        closed: report.closed,
        family: cfg.family.clone(),
        subdivision_levels: subdivided,
        model_resolution_m: resolution_km.map(|r| f64::from(r) * 1e3),
        ..BodyInfo::default()
    };
    Ok(BaseBody { mesh, info, albedo, cut: resolution_km.map(|resolution_km| ScaleCut { resolution_km }) })
}

fn generate(m: &ModelConfig, seed: u64) -> Mesh {
    let r = m.radius_km as f32;
    match m.shape.as_str() {
        "sphere" => shapes::icosphere(r, m.subdivisions),
        "ellipsoid" => shapes::ellipsoid(m.radii_km.map(|x| x as f32), m.subdivisions),
        "square" => shapes::square(r),
        // Validation admits only the four names.
        _ => shapes::potato(r, m.elongation.map(|x| x as f32), m.lumpiness as f32, seed, m.subdivisions),
    }
}

/// Mean edge length of a mesh, km.
/// Refines `mesh` under the craters where the camera will resolve them, then moves it along the
/// normals by the relief and the craters; the file's albedo factors are split with its faces.
fn shape_surface(
    mut mesh: Mesh,
    relief: Option<&Relief>,
    field: &CraterField,
    cfg: &BodyConfig,
    pixel_km: Option<f32>,
    mut file_albedo: Option<ModelAlbedo>,
) -> (Shaped, Option<ModelAlbedo>) {
    let (mut splits, mut capped) = (0, false);
    if let Some(px) = pixel_km.filter(|_| !field.craters.is_empty()) {
        let min_d = cfg.refine.crater_min_px as f32 * px;
        let per_d = cfg.refine.edges_per_diameter as f32;
        let target = |p| field.target_edge(p, min_d, per_d).map(|t: f32| t.max(0.5 * px));
        let (refined, report, split) =
            refine::refine_logged(&mesh, target, cfg.refine.max_faces, file_albedo.is_some());
        mesh = refined;
        (splits, capped) = (report.splits, report.capped);
        file_albedo = file_albedo.map(|a| a.split(|c| split_corners(c, 0, &split)));
    }
    if relief.is_some() || !field.craters.is_empty() {
        // Relief along the vertex normals, craters along their own normals.
        let moves: Vec<glam::Vec3> = mesh
            .positions
            .par_iter()
            .zip(&mesh.normals)
            .map(|(&p, &n)| n * relief.map_or(0.0, |r| r.geometry_height(p)) + field.displacement(p))
            .collect();
        for (p, d) in mesh.positions.iter_mut().zip(moves) {
            *p += d;
        }
        mesh.compute_normals();
    }
    (Shaped { mesh, refine_splits: splits, refine_capped: capped }, file_albedo)
}

fn mean_edge_km(mesh: &Mesh) -> f32 {
    let sum: f64 = mesh
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
            (a.distance(b) + b.distance(c) + c.distance(a)) as f64
        })
        .sum();
    (sum / (3 * mesh.triangles.len().max(1)) as f64) as f32
}

/// Adds the procedural features of `cfg` to `base`. `pixel_km` is the footprint of one pixel
/// on the surface at the trajectory's closest approach (None: no local refinement, and
/// absolute populations drawn down to their smallest size).
pub fn refine(base: BaseBody, cfg: &BodyConfig, seed: u64, pixel_km: Option<f32>) -> Body {
    refine_with(base, cfg, seed, pixel_km, |build| build(), MeshBvh::build)
}

/// The costly part of [`refine`] (the local refinement under the craters and the displacement
/// by relief and craters), a function of the base mesh, `cfg`, the seed and `pixel_km` alone:
/// what the set-up cache keeps.
#[derive(Debug, Clone, PartialEq)]
pub struct Shaped {
    /// The refined, displaced surface without boulders, body frame, km.
    pub mesh: Mesh,
    pub refine_splits: usize,
    pub refine_capped: bool,
}

/// [`refine`], with the surface's shaping handed to `shape` along with the build, which it may
/// call or answer for (the set-up cache). Asked only when there is shaping to do and the model
/// carries no albedo of its own (the file's factors are split with the faces as they are
/// refined, so that body is always shaped here). `tree_of` gives the finished surface's tree
/// when boulder placement needs it.
pub fn refine_with(
    base: BaseBody,
    cfg: &BodyConfig,
    seed: u64,
    pixel_km: Option<f32>,
    shape: impl FnOnce(&mut dyn FnMut() -> Shaped) -> Shaped,
    tree_of: impl FnOnce(&Mesh) -> MeshBvh,
) -> Body {
    let BaseBody { mesh, mut info, albedo: file_albedo, cut } = base;
    let radius = mesh.bounding_radius();
    let seed_of = |salt: u64| mix64(seed ^ salt.wrapping_mul(GOLDEN_GAMMA));
    let finest = pixel_km.map_or(0.0, |px| 0.5 * px);
    let base_edge_km = mean_edge_km(&mesh);
    let bounds = Bounds::new(&mesh, cut, pixel_km);
    let relief = Relief::new(&cfg.roughness, radius, base_edge_km, finest, seed_of(11), cut);
    let craters = craters::generate(&mesh, &cfg.craters, &bounds, cfg.refine.crater_min_px, seed_of(12));
    let field = CraterField::new(craters.clone());

    let (shaped, albedo_after) = if file_albedo.is_none() && (relief.is_some() || !craters.is_empty()) {
        let mut unshaped = Some(mesh);
        let mut build = || {
            let mesh = unshaped.take().expect("the surface is shaped once");
            shape_surface(mesh, relief.as_ref(), &field, cfg, pixel_km, None).0
        };
        (shape(&mut build), None)
    } else {
        shape_surface(mesh, relief.as_ref(), &field, cfg, pixel_km, file_albedo)
    };
    let Shaped { mesh, refine_splits, refine_capped } = shaped;
    let file_albedo = albedo_after;
    info.refine_splits = refine_splits;
    info.refine_capped = refine_capped;

    let absolute_boulders = unresolved::boulders_absolute(cfg, &bounds);
    let rocks = (boulder_count(cfg, absolute_boulders.as_ref()) > 0 || absolute_boulders.is_some())
        .then(|| rocks::RockLibrary::new(seed_of(13), cfg.boulders.prototypes));
    let (tree, mut boulders, placed_any) = match &rocks {
        Some(rocks) if boulder_count(cfg, absolute_boulders.as_ref()) > 0 => {
            let tree = tree_of(&mesh);
            let coarse_below_km = pixel_km.map_or(0.0, |px| cfg.boulders.coarse_below_px as f32 * px);
            let placed = boulders::place(
                &mesh,
                &tree,
                rocks,
                coarse_below_km,
                &cfg.boulders,
                &bounds,
                absolute_boulders.as_ref(),
                seed_of(14),
            );
            (Some(tree), placed, true)
        }
        _ => (None, Vec::new(), false),
    };
    // Salts 15 and 16 seed the albedo field and the boulders' albedo draws below.
    let exposed = rocks
        .as_ref()
        .map_or(rocks::ExposedRock { footprint: 0.0, tan_area: 0.0 }, |r| r.exposed(cfg.boulders.sink, seed_of(17)));
    let unresolved = Unresolved::of(cfg, &bounds, &exposed);
    let boulder_albedo = if cfg.albedo.boulder_sigma > 0.0 {
        albedo::boulder_factors(boulders.len(), cfg.albedo.boulder_sigma, seed_of(16))
    } else {
        Vec::new()
    };
    for (b, a) in boulders.iter_mut().zip(&boulder_albedo) {
        b.albedo = *a;
    }
    let albedo_field = AlbedoField::new(&cfg.albedo, radius, base_edge_km, finest, seed_of(15));
    let albedo = SurfaceAlbedo::new(&mesh, file_albedo, albedo_field, boulder_albedo);
    info.faces = mesh.face_count();
    info.vertices = mesh.vertex_count();
    info.bounding_radius_km = mesh.bounding_radius() as f64;
    info.craters = craters.len();
    info.boulders = boulders.len();
    info.bump_octaves = relief.as_ref().map_or(0, |r| r.octaves - r.split);
    info.ground_sample_m = pixel_km.map(|px| f64::from(px) * 1e3);
    info.unresolved_theta_bar_deg = f64::from(unresolved.theta_bar()).to_degrees();
    info.unresolved_boulder_cover = unresolved.boulder_cover;
    let prototypes = if placed_any { rocks.map(|r| r.meshes).unwrap_or_default() } else { Vec::new() };
    Body {
        mesh,
        info,
        relief: relief.filter(Relief::has_bump),
        craters,
        boulders,
        prototypes,
        tree,
        unresolved,
        albedo,
    }
}

/// Boulders the config asks for (an absolute population: those it draws).
fn boulder_count(cfg: &BodyConfig, absolute: Option<&population::Absolute>) -> u32 {
    let b = &cfg.boulders;
    match b.distribution.as_str() {
        "power-law" => b.power_law_count,
        "density" => absolute.map_or(0, |a| a.count),
        _ => b.small.count[1] + b.medium.count[1] + b.large.count[1],
    }
}
