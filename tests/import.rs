//! `regolith import` on every real product in data/real: the rows against the headers' own
//! numbers, the redundant checks, the fragment rendering the same camera; and bad input of each
//! format (exit 2, the file and the keyword named, nothing written).

mod common;
mod import_helpers;

use common::*;
use import_helpers::*;

#[test]
fn navcam_fits_rows_and_checks() {
    let dir = scratch("import-navcam");
    let (rec, row) =
        import(&dir, &[data("ROS_CAM1_20141024T113435F.FIT")], &["--image-out", dir.join("real").to_str().unwrap()]);
    assert_eq!(field(&row, "time"), "2014-10-24T11:34:35.924");
    assert_eq!(num(&row, "exposure_s"), 6.01);
    // |SC-COM| = (7.928, 1.457, 5.621) km, rotated into the body frame: the length stays.
    let want = (7.928f64.powi(2) + 1.457f64.powi(2) + 5.621f64.powi(2)).sqrt();
    assert!((range(&row) - want).abs() < 1e-9, "{}", range(&row));
    // The product's redundant values, held at ~2x what the README states (0.00009 km, 0.0021 deg).
    let (d, ok) = check(&rec, "|SC-COM| = TARGDIST");
    assert!(ok && d.abs() < 2e-4, "{d}");
    let (d, ok) = check(&rec, "Sun to boresight = SUNANGLE");
    assert!(ok && d.abs() < 0.0045, "{d}");
    // Validation: the 67P pole (Preusker et al. 2015) against the product's own sub-spacecraft
    // latitude (the mission's CATT attitude), 0.073 deg apart.
    let (d, _) = check(&rec, "sub-spacecraft latitude from the 67p pole");
    assert!(d.abs() < 0.1, "{d}");
    assert_eq!(field(&row, "x_attitude"), "ssp:67p");
    // With SSP attitude the camera sees the sub-spacecraft point straight below.
    let (lat, lon) = {
        let (x, y, z) = (num(&row, "cam_x"), num(&row, "cam_y"), num(&row, "cam_z"));
        (z.atan2(x.hypot(y)).to_degrees(), y.atan2(x).to_degrees())
    };
    assert!((lon - 85.364304).abs() < 1e-6, "{lon}");
    assert!((lat + 44.296).abs() < 0.01, "{lat}");
    // The fragment: the WCS scale as K, the NavCam preset.
    let toml = std::fs::read_to_string(dir.join("t.toml")).unwrap();
    assert!(toml.contains("preset = \"rosetta-navcam\"") && toml.contains("preset = \"67p\""), "{toml}");
    assert!(toml.contains("principal_point = [511.5, 511.5]") && toml.contains("focal_px = [11734.17"), "{toml}");
    assert!(dir.join("real/000000.png").exists() && dir.join("real/000000.exr").exists());
    // A regression, not a validation: the 67p preset's W0 was fitted to this very frame's
    // SSP_LON, so the model attitude giving the same rows only shows the fit is still what it
    // was. The independent check of the preset is its pole against SSP_LAT, above (Preusker's
    // pole, not fitted here, against the mission's CATT attitude).
    let d2 = scratch("import-navcam-model");
    let (_, row2) = import(&d2, &[data("ROS_CAM1_20141024T113435F.FIT")], &["--attitude", "model"]);
    let far: f64 = ["cam_x", "cam_y", "cam_z"].iter().map(|k| (num(&row, k) - num(&row2, k)).abs()).fold(0.0, f64::max);
    // Same W; the model's pole is the preset's, the SSP fit puts the longitude exactly.
    assert!(far < 0.05, "{far}");
}

#[test]
fn near_msi_detached_label_rows_and_checks() {
    let dir = scratch("import-msi");
    let (rec, row) = import(&dir, &[data("m0126865998f4_2p_iof.lbl")], &[]);
    assert_eq!(field(&row, "time"), "2000-02-25T05:16:12.656");
    assert!((num(&row, "exposure_s") - 0.089).abs() < 1e-12);
    assert_eq!(field(&row, "x_attitude"), "model:eros");
    // README: 0.004 km and 0.00002 deg, held at 2x.
    let (d, ok) = check(&rec, "|target - spacecraft|");
    assert!(ok && d.abs() < 0.008, "{d}");
    // The label's roll (clock angle, in its mirrored display) against the quaternion's.
    let (d, ok) = check(&rec, "roll:");
    assert!(ok && d.abs() < 4e-5, "{d}");
    let (d, _) = check(&rec, "boresight:");
    assert!(d.abs() < 0.1, "{d}");
    let (d, _) = check(&rec, "phase at the body centre");
    assert!((0.3..0.45).contains(&d), "{d}");
    let toml = std::fs::read_to_string(dir.join("t.toml")).unwrap();
    assert!(toml.contains("width = 537") && toml.contains("height = 244") && toml.contains("near-msi"), "{toml}");
    let cam = &rec["frames"][0]["camera"];
    // Rectangular pixels: 95.0 x 161.0 urad.
    assert!((cam["fx"].as_f64().unwrap() - 10526.5).abs() < 1.0 && (cam["fy"].as_f64().unwrap() - 6210.9).abs() < 1.0);
}

#[test]
fn mapcam_png_with_its_sumfile() {
    let dir = scratch("import-mapcam");
    let png = data("ocams20190314t190123s972_map_iofl2pan_77236.png");
    let (rec, row) = import(&dir, &[png.clone(), data("M605862153F5.SUM")], &[]);
    // SCOBJ (1.4379, 3.5948, 0.1647) km: the camera is at -SCOBJ in the body frame.
    assert!((num(&row, "cam_x") + 1.4378777439).abs() < 1e-9 && (num(&row, "cam_z") + 0.16471213851).abs() < 1e-9);
    assert_eq!(field(&row, "time"), "2019-03-14T19:01:23.973");
    assert!((num(&row, "exposure_s") - 0.002554475).abs() < 1e-15);
    // README: the Bennu preset agrees with the products' own attitude to 0.0002 deg; SZ 0.000001
    // deg, SCOBJ 0.0035 deg, INST_Q 0.000000 deg (< 5e-7): each held at about 2x.
    let (d, ok) = check(&rec, "body attitude (SUMFILE axes + header WCS)");
    assert!(ok && d.abs() < 4e-4, "{d}");
    assert!(check(&rec, "SZ vs the header's Sun direction").0.abs() < 2e-6);
    assert!(check(&rec, "SCOBJ direction vs the header's target").0.abs() < 0.007);
    assert!(check(&rec, "INST_QA..QZ vs the WCS attitude").0.abs() < 1e-6);
    // The Sun's distance from the header (SUNSCRNG 152,499,351.5 km), not 1 au.
    let sun = (num(&row, "sun_x").powi(2) + num(&row, "sun_y").powi(2) + num(&row, "sun_z").powi(2)).sqrt();
    assert!((sun - 152_499_351.5).abs() < 10.0, "{sun}");
    // J2000 rows with q_body from the products.
    let d2 = scratch("import-mapcam-j2000");
    let (_, row2) = import(&d2, &[png, data("M605862153F5.SUM")], &["--frame", "j2000"]);
    assert!(field(&row2, "q_body_w").parse::<f64>().is_ok());
    assert!((range(&row2) - 3.875).abs() < 1e-3);
    let toml = std::fs::read_to_string(d2.join("t.toml")).unwrap();
    assert!(
        toml.contains("[stars]") && toml.contains("osirisrex-mapcam") && toml.contains("preset = \"bennu\""),
        "{toml}"
    );
}

#[test]
fn osiris_attached_label() {
    let dir = scratch("import-osiris");
    let (rec, row) = import(&dir, &[data("N20140320T204855543ID20F22.IMG")], &[]);
    assert_eq!(field(&row, "time"), "2014-03-20T20:49:59.690");
    assert!((range(&row) - 5_091_360.180_7).abs() < 0.01);
    // The label's SSP is in its own older IAU_67P frame: checked against the model, not used.
    assert_eq!(field(&row, "x_attitude"), "model:67p");
    // README: 0.0003 km and 0.0008 km, held at 2x.
    let (d, ok) = check(&rec, "|SC_TARGET_POSITION_VECTOR|");
    assert!(ok && d.abs() < 6e-4, "{d}");
    let (d, ok) = check(&rec, "|SC_SUN_POSITION_VECTOR| = SPACECRAFT_SOLAR_DISTANCE");
    assert!(ok && d.abs() < 0.0016, "{d}");
    // The label's PHASE_ANGLE is not the one its own vectors give (0.245 deg less), nor its
    // SOLAR_ELONGATION (0.025 deg): held here as measured, so a change shows.
    let (d, ok) = check(&rec, "phase (Sun-target-spacecraft)");
    assert!(!ok && (d + 0.24504).abs() < 1e-4, "{d}");
    let (d, _) = check(&rec, "solar elongation");
    assert!((d - 0.024664).abs() < 1e-4, "{d}");
    let toml = std::fs::read_to_string(dir.join("t.toml")).unwrap();
    assert!(toml.contains("width = 128") && toml.contains("height = 2048"), "{toml}");
}

#[test]
fn tagcams_isis_cube_rows_and_checks() {
    let dir = scratch("import-tagcams");
    let cub = data("20200303T213031S138_ncm_L0-reduced.cub");
    let (rec, row) = import(&dir, std::slice::from_ref(&cub), &["--image-out", dir.join("real").to_str().unwrap()]);
    // The exposure middle of the spacecraft clock (the tables' ET), the body attitude the
    // cube's own BodyRotation.
    assert_eq!(field(&row, "et"), "636543100.2986277");
    assert_eq!(num(&row, "exposure_s"), 0.0042976);
    assert_eq!(field(&row, "x_attitude"), "product-rotation");
    // data/real/README.md: 0.471 km from Bennu's centre (|InstrumentPosition|), phase at the
    // body centre 56.73 deg.
    assert!((range(&row) - 0.470_743_352).abs() < 1e-8, "{}", range(&row));
    let phase = rec["frames"][0]["phase_deg"].as_f64().unwrap();
    assert!((phase - 56.73).abs() < 0.005, "{phase}");
    // The checks (README, "Real images"), each held at about twice its difference.
    for (name, limit) in [
        ("the original FITS WCS vs the tables' attitude", 2e-6),
        ("INST_QA..QZ (original header)", 2e-6),
        ("SC_QA..QZ (original header)", 2e-6),
        ("camera +z vs RAAtReferencePixel", 2e-5),
        ("BodyRotation vs its PoleRa", 1e-6),
        ("principal point vs NaifKeywords CCD_CENTER", 1e-9),
        ("tables' ET vs CLOCK_ET", 1e-6),
        ("MidObservationTime (UTC) vs EphemerisTime", 1e-4),
    ] {
        let (d, ok) = check(&rec, name);
        assert!(ok && d.abs() < limit, "{name}: {d}");
    }
    let (d, ok) = check(&rec, "kernel vs the cube's NaifKeywords (17 INS-64081_*)");
    assert!(ok && d == 0.0, "{d}");
    // Held as measured, so that a change shows: the SPOC's UTC-based mid-observation time, the
    // nominal focal length, and the bennu preset (another PCK's rate) against the cube's.
    let (d, _) = check(&rec, "exposure middle vs EphemerisTime");
    assert!((d + 0.026802).abs() < 1e-5, "{d}");
    let (d, _) = check(&rec, "FOCAL_LENGTH / PIXEL_SIZE");
    assert!((d + 1.7686).abs() < 1e-3, "{d}");
    let (d, _) = check(&rec, "BodyRotation vs the bennu rotation preset");
    assert!((d - 0.2779).abs() < 1e-3, "{d}");
    // The camera: the kernel's OPENCV model on the 259 x 194 grid, rows turned over.
    let toml = std::fs::read_to_string(dir.join("t.toml")).unwrap();
    assert!(
        toml.contains("width = 259") && toml.contains("height = 194") && toml.contains("preset = \"bennu\""),
        "{toml}"
    );
    let cam = &rec["frames"][0]["camera"];
    let k = |n: &str| cam[n].as_f64().unwrap();
    // F (1 + A T) / (2592 / 259), with the centre (OPENCV_OD_C, 1-based) carried over.
    let scale = 1.0 + 2.2933e-5 * -28.89233;
    assert!(
        (k("fx") - 3473.260 * scale * 259.0 / 2592.0).abs() < 1e-9
            && (k("fy") - 3473.321 * scale * 194.0 / 1944.0).abs() < 1e-9
    );
    assert!((k("cx") - ((1268.083 + 0.5) * 259.0 / 2592.0 - 0.5)).abs() < 1e-9);
    assert!((k("cy") - (193.0 - ((949.747 + 0.5) * 194.0 / 1944.0 - 0.5))).abs() < 1e-9);
    let dist: Vec<f64> = cam["distortion"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(dist, [-0.53766, 0.37526, -2.3432e-4, 9.0875e-4, -0.18368]);
    // The frame as the render lays it out: row 0 is the cube's last line.
    let png = image::open(dir.join("real/000000.png")).unwrap().into_luma16();
    assert_eq!(png.dimensions(), (259, 194));
    let bytes = std::fs::read(&cub).unwrap();
    let stored =
        |s: usize, l: usize| i16::from_le_bytes([bytes[65536 + 2 * (l * 259 + s)], bytes[65537 + 2 * (l * 259 + s)]]);
    let real = std::fs::read_to_string(dir.join("real/real.csv")).unwrap();
    let cols: Vec<&str> = real.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(cols[3], "DN");
    let (offset, scale): (f64, f64) = (cols[4].parse().unwrap(), cols[5].parse().unwrap());
    for (s, l) in [(0, 0), (100, 50), (258, 193)] {
        let dn = offset + scale * f64::from(png.get_pixel(s as u32, (193 - l) as u32)[0]);
        assert!((dn - (f64::from(stored(s, l)) + 32768.0)).abs() <= scale, "({s}, {l}): {dn}");
    }
    // Asked for, the preset's rotation model instead; J2000 rows carry q_body.
    let d2 = scratch("import-tagcams-model");
    let (_, row2) = import(&d2, std::slice::from_ref(&cub), &["--attitude", "model", "--frame", "j2000"]);
    assert_eq!(field(&row2, "x_attitude"), "model:bennu");
    assert!(field(&row2, "q_body_w").parse::<f64>().is_ok() && (range(&row2) - range(&row)).abs() < 1e-12);
    // The kernel from elsewhere, with --kernel.
    let d3 = scratch("import-tagcams-kernel");
    let alone = d3.join("alone.cub");
    std::fs::copy(&cub, &alone).unwrap();
    let ti = data("orex_tagcams_addendum_v06.ti");
    let (rec3, _) = import(&d3, &[alone], &["--kernel", ti.to_str().unwrap()]);
    assert_eq!(rec3["frames"][0]["camera"], rec["frames"][0]["camera"]);
}

#[test]
fn bad_fits_inputs_exit_2_naming_file_and_keyword() {
    let dir = scratch("bad-fits");
    let fits = std::fs::read(data("ROS_CAM1_20141024T113435F.FIT")).unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    // Truncated inside the data.
    let p = write("truncated.FIT", &fits[..100_000]);
    refused("fits-truncated", &[p], &["truncated.FIT", "truncated"]);
    // A header with no END card (the whole header, END blanked, nothing after it).
    let end = fits.chunks(80).position(|c| c.starts_with(b"END ")).unwrap();
    let mut no_end = fits[..(end + 1) * 80].to_vec();
    no_end[end * 80..end * 80 + 3].copy_from_slice(b"   ");
    let p = write("noend.FIT", &no_end);
    refused("fits-no-end", &[p], &["noend.FIT", "END"]);
    // A keyword missing, a keyword that does not parse.
    let card = |key: &str| fits.chunks(80).position(|c| c.starts_with(key.as_bytes())).unwrap();
    let mut missing = fits.clone();
    let i = card("TARGDIST");
    missing[i * 80..i * 80 + 8].copy_from_slice(b"XARGDIST");
    let p = write("missing.FIT", &missing);
    refused("fits-missing", &[p], &["missing.FIT", "TARGDIST", "missing"]);
    let mut bad = fits.clone();
    let i = card("SC-COM_Y");
    bad[i * 80 + 10..i * 80 + 30].copy_from_slice(b"           1.4.57 / ");
    let p = write("bad.FIT", &bad);
    refused("fits-bad-value", &[p], &["bad.FIT", "SC-COM_Y", "1.4.57"]);
}

#[test]
fn bad_labels_sumfiles_and_pngs_exit_2() {
    let dir = scratch("bad-pds");
    // A detached label whose FITS file is absent.
    let lbl = dir.join("m0126865998f4_2p_iof.lbl");
    std::fs::copy(data("m0126865998f4_2p_iof.lbl"), &lbl).unwrap();
    refused(
        "pds-absent",
        std::slice::from_ref(&lbl),
        &["m0126865998f4_2p_iof.lbl", "^HEADER", "M0126865998F4_2P_IOF.FIT"],
    );
    // A label with a broken statement and one missing a keyword.
    let text = std::fs::read_to_string(&lbl).unwrap();
    let broken = dir.join("broken.lbl");
    std::fs::write(&broken, text.replace("TARGET_CENTER_DISTANCE        =", "TARGET_CENTER_DISTANCE        ")).unwrap();
    refused("pds-broken", &[broken], &["broken.lbl", "line 67", "expected `=`"]);
    std::fs::copy(data("m0126865998f4_2p_iof.fit"), dir.join("m0126865998f4_2p_iof.fit")).unwrap();
    let missing = dir.join("missing.lbl");
    std::fs::write(&missing, text.replace("CELESTIAL_NORTH_CLOCK_ANGLE", "CELESTIAL_NORTH_CLOCK_ANGL")).unwrap();
    refused("pds-missing", &[missing], &["missing.lbl", "CELESTIAL_NORTH_CLOCK_ANGLE"]);
    // An attached label cut short.
    let img = std::fs::read(data("N20140320T204855543ID20F22.IMG")).unwrap();
    let cut = dir.join("cut.IMG");
    std::fs::write(&cut, &img[..15_000]).unwrap();
    refused("pds-cut", &[cut], &["cut.IMG", "end of the file"]);
    // A SUMFILE without SCOBJ numbers, and one with an unparsable line.
    let sum = std::fs::read_to_string(data("M605862153F5.SUM")).unwrap();
    let s1 = dir.join("a.SUM");
    std::fs::write(&s1, sum.replace("1.6471213851e-01  SCOBJ", "x.y  SCOBJ")).unwrap();
    refused("sum-bad", &[s1], &["a.SUM", "SCOBJ", "expected 3 numbers"]);
    let s2 = dir.join("b.SUM");
    std::fs::write(&s2, sum.replace("2019 MAR 14", "2019 MAX 14")).unwrap();
    refused("sum-time", &[s2], &["b.SUM", "line 2"]);
    // The MapCam PNG alone has no range to Bennu.
    refused(
        "png-alone",
        &[data("ocams20190314t190123s972_map_iofl2pan_77236.png")],
        &["ocams20190314t190123s972_map_iofl2pan_77236.png", "BENNURA", "SUMFILE"],
    );
    // Not a product at all.
    let junk = dir.join("junk.bin");
    std::fs::write(&junk, b"hello").unwrap();
    refused("junk", &[junk], &["junk.bin"]);
}

#[test]
fn bad_isis_cubes_exit_2_naming_object_and_keyword() {
    let dir = scratch("bad-isis");
    let cub = std::fs::read(data("20200303T213031S138_ncm_L0-reduced.cub")).unwrap();
    std::fs::copy(data("orex_tagcams_addendum_v06.ti"), dir.join("orex_tagcams_addendum_v06.ti")).unwrap();
    let write = |name: &str, bytes: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    // The same cube with one label text replaced by another of the same length (the label's
    // space is fixed: the pixels and tables stay where they are).
    let edit = |from: &str, to: &str| {
        assert_eq!(from.len(), to.len());
        let label = &cub[..65536];
        let at = label.windows(from.len()).position(|w| w == from.as_bytes()).unwrap_or_else(|| panic!("{from}"));
        assert!(label[at + 1..].windows(from.len()).all(|w| w != from.as_bytes()), "{from} twice");
        let mut b = cub.clone();
        b[at..at + from.len()].copy_from_slice(to.as_bytes());
        b
    };
    let p = write("truncated.cub", &cub[..100_000]);
    refused(
        "isis-truncated",
        &[p],
        &["truncated.cub", "Object Table InstrumentPointing, keyword StartByte", "truncated"],
    );
    let p = write("notable.cub", &edit("= SunPosition", "= SunPositiox"));
    refused("isis-no-table", &[p], &["notable.cub", "Object Table SunPosition", "missing"]);
    let p = write("badstart.cub", &edit("StartByte            = 166093", "StartByte            = 966093"));
    refused(
        "isis-table-start",
        &[p],
        &["badstart.cub", "Object Table InstrumentPosition, keyword StartByte", "966093"],
    );
    let p = write("corestart.cub", &edit("StartByte   = 65537", "StartByte   = 95537"));
    refused("isis-core-start", &[p], &["corestart.cub", "Object IsisCube > Object Core, keyword StartByte"]);
    let p = write("pixtype.cub", &edit("Type       = SignedWord", "Type       = SignedLong"));
    refused("isis-pixel-type", &[p], &["pixtype.cub", "Group Pixels, keyword Type", "SignedLong"]);
    let p = write("noend.cub", &edit("End_Object\nEnd\n", "End_Object\n   \n"));
    refused("isis-no-end", &[p], &["noend.cub", "without an END"]);
    let p = write("frame.cub", &edit("NaifFrameCode             = -64081", "NaifFrameCode             = -64099"));
    refused("isis-frame", &[p], &["frame.cub", "Group Kernels, keyword NaifFrameCode", "-64099"]);
    // Without its kernel, the cube names the kernel it needs.
    let lonely = scratch("bad-isis-kernel");
    let p = lonely.join("cube.cub");
    std::fs::write(&p, &cub).unwrap();
    refused(
        "isis-no-kernel",
        std::slice::from_ref(&p),
        &["cube.cub", "Group Kernels, keyword InstrumentAddendum", "orex_tagcams_addendum_v06.ti", "--kernel"],
    );
    // A broken kernel names its file and line.
    let ti = std::fs::read_to_string(data("orex_tagcams_addendum_v06.ti")).unwrap();
    let bad_ti = lonely.join("orex_tagcams_addendum_v06.ti");
    std::fs::write(&bad_ti, ti.replace("INS-64081_FOCAL_LENGTH = 0.00764", "INS-64081_FOCAL_LENGTH = 0.0.0764"))
        .unwrap();
    refused("isis-bad-kernel", &[p], &["orex_tagcams_addendum_v06.ti", "line 82", "0.0.0764"]);
}
