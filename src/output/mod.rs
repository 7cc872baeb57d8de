//! What a run writes: image and truth files, frames.csv, manifest.json, atomically, and the
//! bookkeeping that lets several writers share a folder.

pub mod claim;
pub mod encode;
pub mod folder;
pub mod frame_writer;
pub mod frames_csv;
pub mod manifest;
pub mod npy;
