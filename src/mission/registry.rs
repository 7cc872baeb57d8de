//! The instruments `regolith import` reads, in the order it tries them: the first whose
//! [`detect`](Instrument::detect) takes a product reads it. A product none takes is an error
//! naming the file, what it is (its container, and where that names the instrument) and what
//! is supported. A new instrument is one file under `instruments/` and one line here.

use std::path::{Path, PathBuf};

use super::formats::Container;
use super::instruments::{
    Instrument, ProductFile, near_msi::NearMsi, orex_mapcam::OrexMapcam, orex_tagcams::OrexTagcams,
    rosetta_navcam::RosettaNavcam, rosetta_osiris::RosettaOsiris, spc_sumfile::SpcSumfile,
};
use super::observation::Observation;
use crate::error::{Error, Result};

/// Cheapest look first: FITS, PNG text, SUMFILE, then the labels (which parse): PDS3, ISIS.
pub static INSTRUMENTS: &[&dyn Instrument] =
    &[&RosettaNavcam, &OrexMapcam, &SpcSumfile, &RosettaOsiris, &NearMsi, &OrexTagcams];

/// Reads one product file into an observation, by the instrument its content names;
/// `kernels`: the instrument kernels given with it (`--kernel`).
pub fn read_product(path: &Path, kernels: &[PathBuf]) -> Result<Observation> {
    let product = ProductFile { kernels: kernels.to_vec(), ..ProductFile::read(path)? };
    match INSTRUMENTS.iter().find(|i| i.detect(&product)) {
        Some(instrument) => instrument.read(&product),
        None => Err(unsupported(&product)),
    }
}

/// The error for a product no instrument takes.
fn unsupported(product: &ProductFile) -> Error {
    let supported = INSTRUMENTS.iter().map(|i| i.name()).collect::<Vec<_>>().join("; ");
    match Container::of(&product.bytes) {
        Some(c) => {
            let what = match c.instrument_named(&product.bytes) {
                Some(i) => format!("a {} of `{i}`, an instrument this importer does not read", c.name()),
                None => format!("a {} naming no instrument this importer reads", c.name()),
            };
            Error::input_at(product.source(), c.instrument_field(), format!("{what}; it reads: {supported}"))
        }
        None => {
            let ext = product.path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
            Error::input(
                product.source(),
                format!("not a product this importer reads (extension `{ext}`); it reads: {supported}"),
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn product(name: &str, bytes: &[u8]) -> ProductFile {
        ProductFile { path: name.into(), bytes: bytes.to_vec(), kernels: Vec::new() }
    }

    fn data(name: &str) -> ProductFile {
        ProductFile::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data/real").join(name)).unwrap()
    }

    #[test]
    fn each_shipped_product_is_taken_by_its_instrument_alone() {
        for (file, want) in [
            ("ROS_CAM1_20141024T113435F.FIT", "Rosetta NavCam"),
            ("ocams20190314t190123s972_map_iofl2pan_77236.png", "OSIRIS-REx MapCam"),
            ("M605862153F5.SUM", "SPC"),
            ("N20140320T204855543ID20F22.IMG", "Rosetta OSIRIS"),
            ("m0126865998f4_2p_iof.lbl", "NEAR MSI"),
            ("20200303T213031S138_ncm_L0-reduced.cub", "OSIRIS-REx TAGCAMS"),
        ] {
            let p = data(file);
            let takers: Vec<&str> = INSTRUMENTS.iter().filter(|i| i.detect(&p)).map(|i| i.name()).collect();
            assert!(takers.len() == 1 && takers[0].starts_with(want), "{file}: {takers:?}");
        }
    }

    #[test]
    fn an_unknown_product_names_the_file_its_container_and_what_is_read() {
        // The MSI's FITS file alone: a FITS file, but not NavCam's.
        let e = unsupported(&data("m0126865998f4_2p_iof.fit")).to_string();
        assert!(e.contains("m0126865998f4_2p_iof.fit") && e.contains("INSTRUME") && e.contains("NEAR MSI"), "{e}");
        let label = b"PDS_VERSION_ID = PDS3\nINSTRUMENT_ID = HRIV\nEND\n";
        let p = product("x.lbl", label);
        assert!(INSTRUMENTS.iter().all(|i| !i.detect(&p)));
        let e = unsupported(&p).to_string();
        assert!(e.contains("x.lbl") && e.contains("INSTRUMENT_ID") && e.contains("`HRIV`"), "{e}");
        // An ISIS cube of another camera.
        let cube =
            b"Object = IsisCube\n  Group = Instrument\n    InstrumentName = HiRISE\n  End_Group\nEnd_Object\nEnd\n";
        let p = product("x.cub", cube);
        assert!(INSTRUMENTS.iter().all(|i| !i.detect(&p)));
        let e = unsupported(&p).to_string();
        assert!(
            e.contains("x.cub") && e.contains("ISIS3 cube") && e.contains("InstrumentName") && e.contains("`HiRISE`"),
            "{e}"
        );
        let e = unsupported(&product("junk.bin", b"hello")).to_string();
        assert!(e.contains("junk.bin") && e.contains("`bin`") && e.contains("SUMFILE"), "{e}");
    }
}
