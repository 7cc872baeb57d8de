//! The instruments `regolith import` reads, one file per product: what the values of a format
//! ([`formats`](super::formats)) mean for one camera, read into an [`Observation`].
//!
//! - [`rosetta_navcam`]: Rosetta NavCam FITS (`ROS_CAM1_*.FIT`);
//! - [`orex_mapcam`]: OSIRIS-REx MapCam PNGs with FITS text chunks;
//! - [`spc_sumfile`]: Gaskell SUMFILEs, the SPC geometry of any image;
//! - [`rosetta_osiris`]: Rosetta OSIRIS NAC/WAC PDS3 products, label attached (`.IMG`);
//! - [`near_msi`]: NEAR MSI PDS3 labels (`.lbl`) with the FITS file they point to;
//! - [`orex_tagcams`]: OSIRIS-REx TAGCAMS ISIS3 cubes (`.cub`) with the tables `spiceinit`
//!   attaches, and the TAGCAMS instrument kernel.
//!
//! Each is an [`Instrument`]; [`registry`](super::registry) lists them in the order tried.

pub mod near_msi;
pub mod orex_mapcam;
pub mod orex_tagcams;
pub mod rosetta_navcam;
pub mod rosetta_osiris;
pub mod spc_sumfile;

use std::path::{Path, PathBuf};

use super::observation::Observation;
use crate::error::{Error, Result};

/// One product file as given to `regolith import`: where it is (for the files its label points
/// to, and for error messages), its bytes, and the instrument kernels given with it.
#[derive(Debug, Clone)]
pub struct ProductFile {
    pub path: PathBuf,
    pub bytes: Vec<u8>,
    /// SPICE text kernels given on the command line (`--kernel`), in order, for products whose
    /// camera is in a kernel; empty: the product finds its own beside it.
    pub kernels: Vec<PathBuf>,
}

impl ProductFile {
    pub fn read(path: &Path) -> Result<ProductFile> {
        let bytes = std::fs::read(path).map_err(|e| Error::read(path, e))?;
        Ok(ProductFile { path: path.to_path_buf(), bytes, kernels: Vec::new() })
    }

    /// The file as error messages and the outputs name it.
    pub fn source(&self) -> String {
        self.path.display().to_string()
    }
}

/// One instrument's products: recognised by their content, read into an observation.
pub trait Instrument: Sync {
    /// The instrument and its product files, as the importer lists what it reads.
    fn name(&self) -> &'static str;

    /// Whether the product is this instrument's, from a cheap look at its content (the format
    /// and the keyword naming the instrument): a product broken elsewhere is still recognised,
    /// so that [`Instrument::read`] says what is wrong with it.
    fn detect(&self, product: &ProductFile) -> bool;

    /// The observation of the product (and of the files it points to); bad input is an error
    /// naming the file and the keyword or line.
    fn read(&self, product: &ProductFile) -> Result<Observation>;
}
