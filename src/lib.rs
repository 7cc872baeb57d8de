//! regolith: synthetic navigation-camera image sequences of asteroids and comets, path traced,
//! with exact ground truth (depth, normals, masks, pose).
//!
//! The pipeline (how data flows): trajectory -> scenario -> body -> accel -> camera, light,
//! photometry, render (integrator) -> optics -> detector (sensor) -> imaging, exposure ->
//! output, driven by `sequence`, with `cli` and `bench` above it.
//!
//! The modules in dependency order, lowest first: each uses only the modules before it, never
//! one after it (`tests/layers.rs` checks every `crate::` path in src/ against this order):
//!
//! error -> hash -> geometry -> trajectory -> accel -> body -> camera -> light -> photometry ->
//! coma -> scene -> render -> truth -> optics -> detector -> sensor -> scenario -> imaging ->
//! exposure -> output -> mission -> sequence -> simulator -> export -> merge -> cluster -> serve ->
//! bench -> cli
//!
//! Two places differ from the pipeline: `accel` sits below `body`, because placing boulders
//! casts rays at the surface's tree (the tree knows nothing of bodies); and `scenario` sits
//! above the stages it configures, composing their own config types (`ModelConfig`,
//! `CameraConfig`, `SunConfig`, `OpticsConfig`, ...), and below those that take a whole
//! scenario (`imaging`, `exposure`, `output`). Stages get their inputs from the one that
//! drives them as arguments; none reaches back up. `mission` (real products in: `regolith
//! import`, `trajectory spice`) writes trajectories and images through `output`.
//! (`mod` lines below are in rustfmt's alphabetical order.)

pub mod accel;
pub mod bench;
pub mod body;
pub mod camera;
pub mod cli;
pub mod cluster;
pub mod coma;
pub mod detector;
pub mod error;
pub mod export;
pub mod exposure;
pub mod geometry;
pub mod hash;
pub mod imaging;
pub mod light;
pub mod merge;
pub mod mission;
pub mod optics;
pub mod output;
pub mod photometry;
pub mod render;
pub mod scenario;
pub mod scene;
pub mod sensor;
pub mod sequence;
pub mod serve;
pub mod simulator;
pub mod trajectory;
pub mod truth;
