//! File formats of mission products: bytes to values (cards, labels, numbers, pixels), with no
//! knowledge of any instrument. What the values mean for one camera is in
//! [`instruments`](super::instruments); no file here names it (tests/layers.rs checks).
//!
//! - [`fits`]: FITS headers (80-character cards, `CONTINUE`, `HIERARCH`, malformed cards kept
//!   until asked for), TAN WCS numbers, and image arrays (`fits::image`: the primary array or
//!   the first IMAGE extension; tile-compressed images refused);
//! - [`odl`]: the PDS3 label grammar (Object Description Language), its values and the units
//!   they carry (`odl::units`);
//! - [`pds3`]: PDS3 keyword conventions over it: data pointers, durations, `START_TIME`
//!   (calendar or day-of-year), and IMAGE objects to pixels (`pds3::image`: every integer and
//!   real sample type, scaling, line prefixes and suffixes, bands, special constants);
//! - [`sumfile`]: Gaskell SUMFILE text;
//! - [`png_text`]: PNGs with FITS cards in their text chunks;
//! - [`isis`]: ISIS3 cubes (PVL label, Core pixels, Tables, `AlphaCube`), and
//!   [`isis_tables`]: the tables `spiceinit` attaches, as time series;
//! - [`spice_kernel`]: SPICE text kernels (`\begindata` assignments).

pub mod fits;
pub mod isis;
pub mod isis_tables;
pub mod odl;
pub mod pds3;
pub mod png_text;
pub mod spice_kernel;
pub mod sumfile;

use std::path::{Path, PathBuf};

/// The container formats, told apart by their first bytes: what a file is before what took it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Container {
    Fits,
    PngFitsText,
    Sumfile,
    Pds3Label,
    IsisCube,
}

impl Container {
    /// The container of `bytes`, if it is one of these.
    pub fn of(bytes: &[u8]) -> Option<Container> {
        if fits::is_fits(bytes) {
            Some(Container::Fits)
        } else if png_text::has_fits_text(bytes) {
            Some(Container::PngFitsText)
        } else if sumfile::is_sumfile(bytes) {
            Some(Container::Sumfile)
        } else if odl::is_label(bytes) {
            Some(Container::Pds3Label)
        } else if isis::is_cube(bytes) {
            Some(Container::IsisCube)
        } else {
            None
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Container::Fits => "FITS file",
            Container::PngFitsText => "PNG with FITS text chunks",
            Container::Sumfile => "Gaskell SUMFILE",
            Container::Pds3Label => "PDS3 label",
            Container::IsisCube => "ISIS3 cube",
        }
    }

    /// The instrument the container names, where a cheap look finds it (FITS's `INSTRUME`, a
    /// PDS3 label's `INSTRUMENT_ID`).
    pub fn instrument_named(self, bytes: &[u8]) -> Option<String> {
        match self {
            Container::Fits => fits::peek_text(bytes, "INSTRUME"),
            Container::Pds3Label => pds3::instrument_id(&odl::parse_prefix(bytes, "")).ok(),
            Container::IsisCube => {
                let cube = isis::Cube::parse_prefix(bytes, "");
                let group = cube.isis_cube().ok()?.opt_group("Instrument")?;
                group.get("InstrumentName").or_else(|| group.get("InstrumentId"))?.as_str().map(str::to_string)
            }
            Container::PngFitsText | Container::Sumfile => None,
        }
    }

    /// Where the container names the instrument that took the image.
    pub fn instrument_field(self) -> &'static str {
        match self {
            Container::Fits | Container::PngFitsText => "keyword INSTRUME",
            Container::Sumfile => "line 1 (the image name)",
            Container::Pds3Label => "keyword INSTRUMENT_ID",
            Container::IsisCube => "Object IsisCube > Group Instrument, keyword InstrumentName",
        }
    }
}

/// A file named `name` in `dir`, matched without regard to case (archives are unpacked in
/// either case, labels name files in one).
pub fn file_beside(dir: &Path, name: &str) -> Option<PathBuf> {
    let exact = dir.join(name);
    if exact.is_file() {
        return Some(exact);
    }
    std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .find(|e| e.file_name().to_string_lossy().eq_ignore_ascii_case(name))
        .map(|e| e.path())
}

/// The folder a product file is in (`.` for a bare name).
pub fn folder_of(path: &Path) -> &Path {
    path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."))
}
