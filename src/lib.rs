//! regolith: synthetic navigation-camera image sequences of asteroids and comets, path traced,
//! with exact ground truth (depth, normals, masks, pose).
//!
//! The pipeline: trajectory -> scenario -> body -> accel -> camera, light, photometry, render
//! (integrator) -> optics -> detector (sensor) -> output, tied together by `sequence`.
//! (`mod` lines below are in rustfmt's alphabetical order.)

pub mod accel;
pub mod bench;
pub mod body;
pub mod camera;
pub mod cli;
pub mod detector;
pub mod error;
pub mod exposure;
pub mod geometry;
pub mod imaging;
pub mod light;
pub mod mission;
pub mod optics;
pub mod output;
pub mod photometry;
pub mod render;
pub mod scenario;
pub mod scene;
pub mod sensor;
pub mod sequence;
pub mod trajectory;
