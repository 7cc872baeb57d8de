//! `regolith import`, per instrument: each product on the grid it stores (NEAR MSI resampled
//! to square pixels), the redundant checks computed as the product defines them (NEAR MSI's
//! at the boresight's surface point through the shape model), OCAMS SamCam and PolyCam
//! SUMFILEs paired with their image headers, and the forms refused by name (OSIRIS WAC,
//! binned OSIRIS, an MSI grid that is not the detector's).

mod common;
mod import_helpers;

use std::path::{Path, PathBuf};

use common::*;
use import_helpers::*;

fn model(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models").join(name).display().to_string()
}

/// The checks of the first frame whose name starts with `prefix`.
fn named<'a>(rec: &'a serde_json::Value, prefix: &str) -> &'a serde_json::Value {
    rec["frames"][0]["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"].as_str().unwrap().starts_with(prefix))
        .unwrap_or_else(|| panic!("no check {prefix}"))
}

#[test]
fn near_msi_checks_at_the_boresight_surface_point_with_the_model() {
    // Independent truth: the label's own PHASE_ANGLE 96.45 and SLANT_DISTANCE 356.69 km are
    // those of the boresight's intersection with the surface. Through models/eros.ply (the
    // Gaskell model) they come out 96.4375 deg and 356.6938 km; the body centre's phase is
    // 96.825 (0.37 off, which a centre-based check would report). Held at about 2x.
    let dir = scratch("instr-msi-model");
    let (rec, _) = import(&dir, &[data("m0126865998f4_2p_iof.lbl")], &["--model", &model("eros.ply")]);
    let phase = named(&rec, "phase at the boresight's surface point (shape model) = PHASE_ANGLE");
    let d = phase["difference"].as_f64().unwrap();
    assert!(phase["passes"].as_bool().unwrap() && d.abs() < 0.025, "{d}");
    let (d, ok) = check(&rec, "slant distance at the boresight's surface point");
    assert!(ok && d.abs() < 0.01, "{d}");
    // CENTER_LONGITUDE is a west longitude: 194.34 W against 194.27 computed.
    let (d, ok) = check(&rec, "west longitude at the boresight's surface point");
    assert!(ok && d.abs() < 0.15, "{d}");
    let (d, ok) = check(&rec, "latitude at the boresight's surface point");
    assert!(ok && d.abs() < 0.5, "{d}");
    // No centre-based phase beside it, and the record says which definition was used.
    assert!(
        rec["frames"][0]["checks"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| !c["name"].as_str().unwrap().starts_with("phase at the body centre"))
    );
    let notes = rec["frames"][0]["notes"].to_string();
    assert!(notes.contains("computed where the boresight meets") && notes.contains("eros.ply"), "{notes}");
    // The printed report names the definition too.
    let out = regolith(&[
        "import",
        data("m0126865998f4_2p_iof.lbl").to_str().unwrap(),
        "-o",
        dir.join("p.csv").to_str().unwrap(),
        "--model",
        &model("eros.ply"),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("phase at the boresight's surface point (shape model) = PHASE_ANGLE"), "{text}");
    // Without the model: the phase at the body centre, named so, with why it differs.
    let d0 = scratch("instr-msi-nomodel");
    let (rec0, _) = import(&d0, &[data("m0126865998f4_2p_iof.lbl")], &[]);
    let c = named(&rec0, "phase at the body centre (no --model; PHASE_ANGLE is at the boresight's surface point)");
    assert!((c["difference"].as_f64().unwrap() - 0.375).abs() < 0.01, "{c}");
    assert!(rec0["frames"][0]["notes"].to_string().contains("SLANT_DISTANCE"), "{}", rec0["frames"][0]["notes"]);
    assert_eq!(rec0["frames"][0]["grid"]["kind"], "native");
}

/// The MSI product with its lines resampled to `lines` rows (nearest row) in `dir`, the
/// label's LINES, FITS NAXIS2 and VERTICAL_PIXEL_SCALE set to match: (label path).
fn resampled_msi(dir: &Path, lines: usize, naxis2: usize) -> PathBuf {
    let fits = std::fs::read(data("m0126865998f4_2p_iof.fit")).unwrap();
    let (w, h, head) = (537usize, 244usize, 4 * 2880);
    let mut out = fits[..head].to_vec();
    let card = out.chunks(80).position(|c| c.starts_with(b"NAXIS2  =")).unwrap();
    out[card * 80 + 10..card * 80 + 30].copy_from_slice(format!("{naxis2:>20}").as_bytes());
    for l in 0..lines {
        let src = (l * h) / lines;
        out.extend_from_slice(&fits[head + src * w * 4..head + (src + 1) * w * 4]);
    }
    out.resize(out.len().div_ceil(2880) * 2880, 0);
    std::fs::write(dir.join("m0126865998f4_2p_iof.fit"), out).unwrap();
    let label = std::fs::read_to_string(data("m0126865998f4_2p_iof.lbl")).unwrap();
    let scale = 362.9 * 161.0e-6 * h as f64 / lines as f64;
    let label = label
        .replace("LINES                     = 244", &format!("LINES                     = {lines}"))
        .replace("PIXEL_GEOMETRY_CORRECTION_FLAG= N", "PIXEL_GEOMETRY_CORRECTION_FLAG= Y")
        .replace("0.058414 <km>", &format!("{scale:.6} <km>"));
    let p = dir.join("m0126865998f4_2p_iof.lbl");
    std::fs::write(&p, label).unwrap();
    p
}

#[test]
fn near_msi_resampled_to_square_pixels_is_imported_on_its_own_grid() {
    // 537 x 412: the detector's 244 lines of 161.0 urad stretched to 412 rows of 95.35 urad,
    // against 95.0 urad samples: square to 0.4 %. K: fy = 6210.9 x 412 / 244 = 10487.2,
    // cy = (121.5 + 0.5) 412 / 244 - 0.5 = 205.5 (the grid's centre).
    let dir = scratch("instr-msi-square");
    let lbl = resampled_msi(&dir, 412, 412);
    let (rec, _) = import(&dir, &[lbl], &["--model", &model("eros.ply")]);
    let cam = &rec["frames"][0]["camera"];
    let (fx, fy) = (cam["fx"].as_f64().unwrap(), cam["fy"].as_f64().unwrap());
    assert_eq!((cam["width"].as_u64(), cam["height"].as_u64()), (Some(537), Some(412)));
    assert!((fx - 10526.5).abs() < 1.0 && (fy - 6210.9 * 412.0 / 244.0).abs() < 1.0, "{fx} {fy}");
    assert!((fx / fy - 1.0).abs() < 0.005, "{fx} {fy}");
    assert!((cam["cy"].as_f64().unwrap() - 205.5).abs() < 1e-9 && (cam["cx"].as_f64().unwrap() - 268.0).abs() < 1e-9);
    let grid = &rec["frames"][0]["grid"];
    assert_eq!(grid["kind"], "resampled");
    assert_eq!(grid["detector"], serde_json::json!([537, 244]));
    assert!(grid["evidence"].as_str().unwrap().contains("537 x 412"), "{grid}");
    let (_, ok) = check(&rec, "stored pixel aspect fy / fx = 1");
    assert!(ok);
    let (d, ok) = check(&rec, "line IFOV: VERTICAL_PIXEL_SCALE / range vs the stored grid's");
    assert!(ok && d.abs() < 0.5, "{d}");
    // The geometry does not depend on the grid: the boresight's phase is the native product's.
    let (d, ok) = check(&rec, "phase at the boresight's surface point");
    assert!(ok && d.abs() < 0.025, "{d}");
    let toml = std::fs::read_to_string(dir.join("t.toml")).unwrap();
    assert!(toml.contains("height = 412") && toml.contains("focal_px = [10526."), "{toml}");
}

#[test]
fn near_msi_grids_it_cannot_relate_are_refused_by_keyword() {
    // A grid that is neither the detector's, its bins nor its lines resampled: a crop.
    let dir = scratch("instr-msi-crop");
    let lbl = resampled_msi(&dir, 200, 200);
    refused("msi-crop", &[lbl], &["m0126865998f4_2p_iof.lbl", "LINES", "537 x 200", "cropped"]);
    // The label and the FITS header disagree on the lines.
    let dir = scratch("instr-msi-naxis");
    let lbl = resampled_msi(&dir, 412, 244);
    refused("msi-naxis", &[lbl], &["m0126865998f4_2p_iof.fit", "NAXIS2", "537 x 412"]);
}

#[test]
fn osiris_wac_and_binned_osiris_are_refused_naming_the_keyword() {
    // The NAC product with its instrument keywords changed to the WAC's.
    let dir = scratch("instr-wac");
    let img = std::fs::read(data("N20140320T204855543ID20F22.IMG")).unwrap();
    let edit = |from: &str, to: &str, bytes: &[u8]| -> Vec<u8> {
        assert_eq!(from.len(), to.len());
        let at = bytes.windows(from.len()).position(|w| w == from.as_bytes()).unwrap_or_else(|| panic!("{from}"));
        let mut b = bytes.to_vec();
        b[at..at + from.len()].copy_from_slice(to.as_bytes());
        b
    };
    let wac = edit("\"OSINAC\"", "\"OSIWAC\"", &img);
    let wac = edit("OSIRIS - NARROW ANGLE CAMERA", "OSIRIS - WIDE ANGLE CAMERA  ", &wac);
    let p = dir.join("W20140320T204855543ID20F22.IMG");
    std::fs::write(&p, wac).unwrap();
    refused("osiris-wac", &[p], &["W20140320T204855543ID20F22.IMG", "INSTRUMENT_ID", "OSIWAC", "distortion"]);
    let binned = edit("HARDWARE_BINNING_ID = \"1x1\"", "HARDWARE_BINNING_ID = \"2x2\"", &img);
    let p = dir.join("binned.IMG");
    std::fs::write(&p, binned).unwrap();
    refused("osiris-binned", &[p], &["binned.IMG", "ROSETTA:HARDWARE_BINNING_ID", "2x2"]);
    // The NAC itself: a window of the detector, recorded so.
    let d2 = scratch("instr-nac-grid");
    let (rec, _) = import(&d2, &[data("N20140320T204855543ID20F22.IMG")], &[]);
    assert_eq!(rec["frames"][0]["grid"]["kind"], "window");
    assert_eq!(rec["frames"][0]["camera"]["cx"].as_f64(), Some(1023.5 - 960.0));
}

/// CRC-32 (ISO-HDLC, as PNG chunks use).
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// The MapCam PNG with its `fits:cameraid` text set to `id` (the chunk's CRC redone).
fn png_of_camera(id: u8) -> Vec<u8> {
    let mut b = std::fs::read(data("ocams20190314t190123s972_map_iofl2pan_77236.png")).unwrap();
    let key = b"tEXtfits:cameraid\0";
    let at = b.windows(key.len()).position(|w| w == key).unwrap();
    let len = u32::from_be_bytes(b[at - 4..at].try_into().unwrap()) as usize;
    b[at + key.len()] = b'0' + id;
    let crc = crc32(&b[at..at + 4 + len]);
    b[at + 4 + len..at + 8 + len].copy_from_slice(&crc.to_be_bytes());
    b
}

#[test]
fn ocams_samcam_and_polycam_sumfiles_pair_with_their_headers() {
    // Synthetic pairs from the MapCam ones: the header's CAMERAID (1 Sam, 2 Poly, as its own
    // comment defines) and the SUMFILE's letter and MMFL (SPC's OCAMS set-up: SamCam 24.0 mm,
    // PolyCam 611.0 mm at 117.647 px/mm).
    let sum = std::fs::read_to_string(data("M605862153F5.SUM")).unwrap();
    for (id, letter, mmfl, name) in [(1u8, "S", 24.0f64, "OSIRIS-REx SamCam"), (2, "P", 611.0, "OSIRIS-REx PolyCam")] {
        let dir = scratch(&format!("instr-ocams-{letter}"));
        let png = dir.join(format!("ocams20190314t190123s972_{letter}.png"));
        std::fs::write(&png, png_of_camera(id)).unwrap();
        let s = dir.join(format!("{letter}605862153F5.SUM"));
        let text = sum
            .replacen("M605862153F5", &format!("{letter}605862153F5"), 1)
            .replace("    1.2519630000e+02", &format!("    {mmfl:.10e}"));
        std::fs::write(&s, text).unwrap();
        let (rec, row) = import(&dir, &[png.clone(), s.clone()], &[]);
        let f = &rec["frames"][0];
        assert_eq!(rec["frames"].as_array().unwrap().len(), 1, "{letter}: not paired");
        assert_eq!(f["instrument"], name);
        assert_eq!(f["sources"].as_array().unwrap().len(), 2);
        // The pair's time and Sun range are the header's, the camera the SUMFILE's own.
        assert_eq!(field(&row, "time"), "2019-03-14T19:01:23.973");
        let sun = (num(&row, "sun_x").powi(2) + num(&row, "sun_y").powi(2) + num(&row, "sun_z").powi(2)).sqrt();
        assert!((sun - 152_499_351.5).abs() < 10.0, "{sun}");
        assert!((f["camera"]["fx"].as_f64().unwrap() - mmfl * 117.647).abs() < 1e-6);
        let (_, ok) = check(&rec, &format!("MMFL vs the {name} nominal focal length"));
        assert!(ok);
        // A SUMFILE of one camera does not pair with the header of another.
        let other = dir.join("map.png");
        std::fs::write(&other, png_of_camera(0)).unwrap();
        refused(&format!("ocams-mismatch-{letter}"), &[other, s], &["map.png", "BENNURA", "SUMFILE"]);
    }
    // A CAMERAID that names no OCAMS camera.
    let dir = scratch("instr-ocams-bad");
    let p = dir.join("bad.png");
    std::fs::write(&p, png_of_camera(7)).unwrap();
    refused("ocams-bad-id", &[p, data("M605862153F5.SUM")], &["bad.png", "CAMERAID", "7"]);
}
