//! Geometry: frames and poses, triangle meshes, shape-model files and the albedo they carry,
//! generated shapes.

pub mod albedo;
pub mod bounding_ellipsoid;
pub mod frames;
pub mod load;
pub mod mesh;
pub mod shapes;
