//! The format readers of `regolith import` on what archives hold (issue 22, part 1): every
//! PDS3/ODL pointer and value form, every PDS3 sample type and layout, FITS long strings,
//! HIERARCH cards, malformed cards, extensions and compressed images, each against numbers
//! written by hand; and a seeded mutation run over the real products in data/real
//! (tests/import_formats/fuzz.rs).

mod common;
#[path = "import_formats/fuzz.rs"]
mod fuzz;

use std::path::{Path, PathBuf};

use common::{regolith, scratch, stderr};

use regolith::error::Error;
use regolith::mission::formats::fits::{FitsImage, Header, Value as FitsValue};
use regolith::mission::formats::odl::{self, Unit, Value};
use regolith::mission::formats::pds3;

fn label(text: &str) -> odl::Label {
    odl::parse(text.as_bytes(), "t.lbl").unwrap_or_else(|e| panic!("{e}"))
}

fn message(e: Error) -> String {
    assert!(e.is_input(), "{e}");
    e.to_string()
}

// ---- PDS3 / ODL ----------------------------------------------------------------------------

#[test]
fn pointers_in_every_form_give_the_file_and_byte() {
    let l = label(
        "PDS_VERSION_ID = PDS3\nRECORD_BYTES = 100\n^HEADER = 'NAME.FIT'\n^IMAGE = NAME.IMG\n\
         ^A = (\"NAME.IMG\", 5)\n^B = 5 <BYTES>\n^C = 5\n^D = ('NAME.IMG', 3 <BYTES>)\nEND\n",
    );
    let p = |n: &str| pds3::pointer(&l, n).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(p("^HEADER"), (Some("NAME.FIT".into()), 0));
    assert_eq!(p("^IMAGE"), (Some("NAME.IMG".into()), 0));
    assert_eq!(p("^A"), (Some("NAME.IMG".into()), 400));
    assert_eq!(p("^B"), (None, 4));
    assert_eq!(p("^C"), (None, 400));
    assert_eq!(p("^D"), (Some("NAME.IMG".into()), 2));
}

#[test]
fn a_record_pointer_without_record_bytes_is_refused_naming_it() {
    let l = label("PDS_VERSION_ID = PDS3\n^IMAGE = 5\n^B = 5 <BYTES>\n^F = (\"X.IMG\", 2)\nEND\n");
    let m = message(pds3::pointer(&l, "^IMAGE").unwrap_err());
    assert!(m.contains("t.lbl") && m.contains("RECORD_BYTES") && m.contains("^IMAGE"), "{m}");
    let m = message(pds3::pointer(&l, "^F").unwrap_err());
    assert!(m.contains("RECORD_BYTES"), "{m}");
    // Bytes need no record size.
    assert_eq!(pds3::pointer(&l, "^B").unwrap(), (None, 4));
    // Nor is a zero, negative or real record taken.
    let l = label("RECORD_BYTES = 10\n^A = 0\n^B = -3\n^C = 2.5\n^D = 4 <KM>\nEND\n");
    for k in ["^A", "^B", "^C", "^D"] {
        let m = message(pds3::pointer(&l, k).unwrap_err());
        assert!(m.contains(k), "{m}");
    }
}

#[test]
fn comments_glued_to_values_are_comments() {
    let l = label("LINES = 1024/* px */\nT = \"x\"/* c */\nR = 2.5/*c*/ <km>\nN = NAME.IMG/* file */\nEND\n");
    assert_eq!(l.get("LINES"), Some(&Value::Integer(1024)));
    assert_eq!(l.text("T").unwrap(), "x");
    assert_eq!(l.f64_in("R", Unit::Kilometres).unwrap(), 2.5);
    assert_eq!(l.text("N").unwrap(), "NAME.IMG");
}

#[test]
fn units_convert_exactly_and_unknown_ones_are_refused_naming_keyword_and_unit() {
    let l = label(
        "E1 = 89 <msec>\nE2 = 89.00 <ms>\nE3 = 1.0 <s>\nE4 = 12\nP = (1 <m>, -2500 <m>, 3 <km>)\nQ = (1, 2, 3) <m>\n\
         F1 = 0.7168 <m>\nF2 = 716.8 <mm>\nW1 = 13.5 <MICRON>\nW2 = 0.0135 <mm>\nW3 = 13.5 <um>\nA = 1 <rad>\n\
         B = 2 <DEG>\nX = 3 <furlong>\nY = 4 <km>\nEND\n",
    );
    assert_eq!(pds3::duration_s(&l, "E1").unwrap(), 0.089);
    assert_eq!(pds3::duration_s(&l, "E2").unwrap(), 0.089);
    assert_eq!(pds3::duration_s(&l, "E3").unwrap(), 1.0);
    assert_eq!(pds3::duration_s(&l, "E4").unwrap(), 12.0);
    assert_eq!(l.vec3_in("P", Unit::Kilometres).unwrap(), [0.001, -2.5, 3.0]);
    assert_eq!(l.vec3_in("Q", Unit::Kilometres).unwrap(), [0.001, 0.002, 0.003]);
    assert_eq!(l.f64_in("F1", Unit::Millimetres).unwrap(), 716.8);
    assert_eq!(l.f64_in("F2", Unit::Metres).unwrap(), 0.7168);
    for w in ["W1", "W2", "W3"] {
        assert!((l.f64_in(w, Unit::Micrometres).unwrap() - 13.5).abs() < 1e-12, "{w}");
    }
    assert_eq!(l.f64_in("A", Unit::Degrees).unwrap(), 57.29577951308232);
    assert_eq!(l.f64_in("B", Unit::Degrees).unwrap(), 2.0);
    let m = message(l.f64_in("X", Unit::Kilometres).unwrap_err());
    assert!(m.contains("keyword X") && m.contains("furlong"), "{m}");
    // A known unit of another dimension is refused too.
    let m = message(pds3::duration_s(&l, "Y").unwrap_err());
    assert!(m.contains("keyword Y") && m.contains("<km>"), "{m}");
}

#[test]
fn file_wrappers_sfdu_and_comment_first_labels_read() {
    let body = "OBJECT = FILE\n  RECORD_BYTES = 4\n  ^IMAGE = 3\n  INSTRUMENT_ID = MSI\n  OBJECT = IMAGE\n    \
                LINES = 1\n    LINE_SAMPLES = 2\n    SAMPLE_BITS = 16\n    SAMPLE_TYPE = MSB_INTEGER\n  \
                END_OBJECT = IMAGE\nEND_OBJECT = FILE\nEND\n";
    let texts = [
        format!("PDS_VERSION_ID = PDS3\n{body}"),
        format!("CCSD3ZF0000100000001NJPL3IF0PDS200000001 = SFDU_LABEL\nPDS_VERSION_ID = PDS3\n{body}"),
        format!("/* written by hand */\n\n  /* two */ PDS_VERSION_ID = PDS3\n{body}"),
    ];
    for t in &texts {
        let mut bytes = t.as_bytes().to_vec();
        assert!(odl::is_label(&bytes), "{t}");
        let l = odl::parse(&bytes, "w.lbl").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(pds3::instrument_id(&l).unwrap(), "MSI");
        // Records of 4 bytes: ^IMAGE = 3 is byte 8.
        let (file, at) = pds3::pointer(&l, "^IMAGE").unwrap();
        assert_eq!((file, at), (None, 8));
        bytes.truncate(8);
        bytes.extend([0x01, 0x02, 0xff, 0xfe]);
        let img = pds3::read_image(&l, &bytes, at, "DN", false).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(img.data, vec![258.0, -2.0]);
    }
    assert!(!odl::is_label(b"/* never closed PDS_VERSION_ID = PDS3"));
    assert!(!odl::is_label(b"CCSD3ZF0000100000001NJPL3IF0PDS200000001 = OTHER\nPDS_VERSION_ID = PDS3\n"));
}

#[test]
fn day_of_year_times_are_the_same_instant_as_their_calendar_form() {
    let t = |s: &str| pds3::start_time(&label(&format!("START_TIME = {s}\nEND\n"))).map(|(_, et)| et);
    assert_eq!(t("2000-056T05:16:12.656").unwrap(), t("2000-02-25T05:16:12.656").unwrap());
    assert_eq!(t("2004-366T23:59:59").unwrap(), t("2004-12-31T23:59:59").unwrap());
    assert_eq!(t("2001-060T00:00:00Z").unwrap(), t("2001-03-01T00:00:00Z").unwrap());
    assert_eq!(pds3::calendar_time("2000-001T00:00:00").unwrap(), "2000-01-01T00:00:00");
    let m = message(t("2001-366T00:00:00").unwrap_err());
    assert!(m.contains("START_TIME") && m.contains("366"), "{m}");
    assert!(message(t("2001-000T00:00:00").unwrap_err()).contains("START_TIME"));
}

/// A PDS3 label with an IMAGE object of `lines` x `samples` and `extra` IMAGE keywords, the
/// image at record 2 of `record` bytes.
fn image_label(record: usize, lines: usize, samples: usize, kind: &str, bits: usize, extra: &str) -> String {
    format!(
        "PDS_VERSION_ID = PDS3\nRECORD_BYTES = {record}\n^IMAGE = 2\nOBJECT = IMAGE\n  LINES = {lines}\n  \
         LINE_SAMPLES = {samples}\n  SAMPLE_BITS = {bits}\n  SAMPLE_TYPE = {kind}\n{extra}END_OBJECT = IMAGE\nEND\n"
    )
}

/// Label and data: the data at byte `record`.
fn product(text: &str, record: usize, data: &[u8]) -> (odl::Label, Vec<u8>) {
    assert!(text.len() <= record, "the label fits in the first record");
    let mut bytes = text.as_bytes().to_vec();
    bytes.resize(record, b' ');
    bytes.extend_from_slice(data);
    (label(text), bytes)
}

#[test]
fn msb_16_bit_integers_with_scaling_prefix_suffix_and_missing_decode_to_known_values() {
    // Two lines of three samples; each line: 3 prefix bytes, 3 x i16 big-endian, 2 suffix.
    let stored: [[i16; 3]; 2] = [[0, 100, -32768], [-2, 32767, 7]];
    let mut data = Vec::new();
    for line in stored {
        data.extend([0xAA; 3]);
        for v in line {
            data.extend(v.to_be_bytes());
        }
        data.extend([0xBB; 2]);
    }
    let extra = "  SCALING_FACTOR = 0.5\n  OFFSET = 10.0\n  LINE_PREFIX_BYTES = 3\n  LINE_SUFFIX_BYTES = 2\n  \
                 MISSING_CONSTANT = -32768\n";
    let text = image_label(512, 2, 3, "MSB_INTEGER", 16, extra);
    let (l, bytes) = product(&text, 512, &data);
    let img = pds3::read_image(&l, &bytes, 512, "DN", false).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((img.width, img.height), (3, 2));
    assert_eq!(&img.data[..2], &[10.0, 60.0]);
    assert!(img.data[2].is_nan());
    assert_eq!(&img.data[3..], &[9.0, 10.0 + 0.5 * 32767.0, 13.5]);
    // Lines turned over for a lines-up display.
    let up = pds3::read_image(&l, &bytes, 512, "DN", true).unwrap();
    assert_eq!(&up.data[..3], &img.data[3..]);
    // One byte short of the last suffix: refused as truncated, naming the place.
    let m = message(pds3::read_image(&l, &bytes[..bytes.len() - 1], 512, "DN", false).unwrap_err());
    assert!(m.contains("IMAGE object at byte 512") && m.contains("truncated"), "{m}");
}

/// Each sample type and size: stored values written by hand, read back exactly.
#[test]
fn every_sample_type_and_size_reads_its_values() {
    type Case = (&'static str, usize, Vec<u8>, [f64; 2]);
    let cases: Vec<Case> = vec![
        ("UNSIGNED_INTEGER", 8, vec![0, 255], [0.0, 255.0]),
        ("MSB_INTEGER", 8, vec![0x7f, 0x80], [127.0, -128.0]),
        ("LSB_INTEGER", 16, vec![0x01, 0x02, 0xff, 0xff], [513.0, -1.0]),
        ("LSB_UNSIGNED_INTEGER", 16, vec![0x01, 0x02, 0xff, 0xff], [513.0, 65535.0]),
        ("MSB_UNSIGNED_INTEGER", 16, vec![0x01, 0x02, 0xff, 0xff], [258.0, 65535.0]),
        ("MSB_INTEGER", 32, [(-5i32).to_be_bytes(), 70000i32.to_be_bytes()].concat(), [-5.0, 70000.0]),
        ("LSB_INTEGER", 32, [(-5i32).to_le_bytes(), 70000i32.to_le_bytes()].concat(), [-5.0, 70000.0]),
        ("MSB_UNSIGNED_INTEGER", 32, [4e9 as u32, 1].iter().flat_map(|v| v.to_be_bytes()).collect(), [4e9, 1.0]),
        ("PC_REAL", 32, [1.5f32, -2.25].iter().flat_map(|v| v.to_le_bytes()).collect(), [1.5, -2.25]),
        ("IEEE_REAL", 32, [1.5f32, -2.25].iter().flat_map(|v| v.to_be_bytes()).collect(), [1.5, -2.25]),
        ("PC_REAL", 64, [0.1f64, -1e300].iter().flat_map(|v| v.to_le_bytes()).collect(), [0.1, -1e300]),
        ("IEEE_REAL", 64, [0.1f64, -1e300].iter().flat_map(|v| v.to_be_bytes()).collect(), [0.1, -1e300]),
        ("pc_real", 32, [3.0f32, 4.0].iter().flat_map(|v| v.to_le_bytes()).collect(), [3.0, 4.0]),
    ];
    for (kind, bits, data, want) in cases {
        let (l, bytes) = product(&image_label(256, 1, 2, kind, bits, ""), 256, &data);
        let img = pds3::read_image(&l, &bytes, 256, "DN", false).unwrap_or_else(|e| panic!("{kind} {bits}: {e}"));
        assert_eq!(img.data, want, "{kind} {bits}");
    }
    // Sizes a type does not have, and types not read, are refused naming SAMPLE_TYPE.
    for (kind, bits) in [("PC_REAL", 16), ("MSB_INTEGER", 64), ("VAX_REAL", 32), ("CHARACTER", 8)] {
        let (l, bytes) = product(&image_label(256, 1, 2, kind, bits, ""), 256, &[0; 16]);
        let m = message(pds3::read_image(&l, &bytes, 256, "DN", false).unwrap_err());
        assert!(m.contains("SAMPLE_TYPE") && m.contains(kind), "{m}");
    }
}

#[test]
fn special_constants_become_nan_not_numbers() {
    // PC_REAL with the constants as bit patterns and as numbers.
    let vals = [f32::from_bits(0xFF7F_FFFB), 7.0, -1.0, 2.0, 1e30];
    let data: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let extra = "  MISSING_CONSTANT = 16#FF7FFFFB#\n  INVALID_CONSTANT = 7.0\n  CORE_NULL = -1\n  \
                 HIGH_REPR_SATURATION = 1.0E30\n";
    let (l, bytes) = product(&image_label(512, 1, 5, "PC_REAL", 32, extra), 512, &data);
    let img = pds3::read_image(&l, &bytes, 512, "DN", false).unwrap_or_else(|e| panic!("{e}"));
    let nan: Vec<bool> = img.data.iter().map(|v| v.is_nan()).collect();
    assert_eq!(nan, [true, true, true, false, true]);
    assert_eq!(img.data[3], 2.0);
    // A constant that is not a number is refused, naming it.
    let (l, bytes) = product(&image_label(512, 1, 5, "PC_REAL", 32, "  MISSING_CONSTANT = \"x\"\n"), 512, &data);
    assert!(message(pds3::read_image(&l, &bytes, 512, "DN", false).unwrap_err()).contains("MISSING_CONSTANT"));
}

#[test]
fn bands_in_each_storage_read_the_band_asked_for() {
    // 2 bands x 2 lines x 3 samples, stored value = 100 band + 10 line + sample.
    let v = |b: usize, l: usize, s: usize| (100 * b + 10 * l + s) as u8;
    let mut bsq = Vec::new();
    let mut bil = Vec::new();
    let mut bip = Vec::new();
    for b in 0..2 {
        for l in 0..2 {
            bsq.push(0xEE);
            bsq.extend((0..3).map(|s| v(b, l, s)));
        }
    }
    for l in 0..2 {
        bil.push(0xEE);
        bip.push(0xEE);
        for b in 0..2 {
            bil.extend((0..3).map(|s| v(b, l, s)));
        }
        for s in 0..3 {
            bip.extend((0..2).map(|b| v(b, l, s)));
        }
    }
    for (storage, data) in [("BAND_SEQUENTIAL", bsq), ("LINE_INTERLEAVED", bil), ("SAMPLE_INTERLEAVED", bip)] {
        let extra = format!("  BANDS = 2\n  BAND_STORAGE_TYPE = {storage}\n  LINE_PREFIX_BYTES = 1\n");
        let (l, bytes) = product(&image_label(256, 2, 3, "UNSIGNED_INTEGER", 8, &extra), 256, &data);
        for band in 0..2 {
            let img = pds3::read_band(&l, &bytes, 256, "DN", false, Some(band)).unwrap_or_else(|e| panic!("{e}"));
            let want: Vec<f64> = (0..2).flat_map(|li| (0..3).map(move |s| v(band, li, s) as f64)).collect();
            assert_eq!(img.data, want, "{storage} band {band}");
        }
        // Which band is not guessed.
        let m = message(pds3::read_image(&l, &bytes, 256, "DN", false).unwrap_err());
        assert!(m.contains("BANDS"), "{m}");
        assert!(message(pds3::read_band(&l, &bytes, 256, "DN", false, Some(2)).unwrap_err()).contains("BANDS"));
    }
}

#[test]
fn lower_case_keywords_and_values_read_as_upper_case() {
    let text = "pds_version_id = pds3\nrecord_bytes = 256\n^image = 2\nline_display_direction = up\n\
                object = image\n  lines = 2\n  line_samples = 1\n  sample_bits = 16\n  \
                sample_type = lsb_unsigned_integer\n  band_storage_type = band_sequential\nend_object = image\nend\n";
    assert!(odl::is_label(text.as_bytes()));
    let (l, bytes) = product(text, 256, &[1, 0, 2, 0]);
    assert_eq!(pds3::pointer(&l, "^IMAGE").unwrap(), (None, 256));
    assert!(pds3::lines_display_up(&l));
    let img = pds3::read_image(&l, &bytes, 256, "DN", pds3::lines_display_up(&l)).unwrap();
    assert_eq!(img.data, vec![2.0, 1.0]);
    assert!(label("Q = null\nR = n/a\nEND\n").get("Q").unwrap().is_null());
}

// ---- FITS ----------------------------------------------------------------------------------

const BLOCK: usize = 2880;

/// A header of cards (each padded to 80) and END, padded to a block, then `data` padded.
fn hdu(cards: &[&str], data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    for c in cards {
        out.extend(format!("{c:<80}").bytes());
    }
    out.extend(format!("{:<80}", "END").bytes());
    out.resize(out.len().div_ceil(BLOCK) * BLOCK, b' ');
    out.extend_from_slice(data);
    out.resize(out.len().div_ceil(BLOCK) * BLOCK, 0);
    out
}

#[test]
fn continue_long_strings_and_hierarch_keywords_are_kept() {
    let bytes = hdu(
        &[
            "SIMPLE  =                    T",
            "LONGSTR = 'The quick brown &'  / first",
            "CONTINUE  'fox jumps &'",
            "CONTINUE  'over it'            / last",
            "AMPER   = 'ends in &'",
            "HIERARCH ESO DET CHIP NAME = 'CCD-1   ' / the chip",
            "HIERARCH ESO TEL AIRM = 1.25",
        ],
        &[],
    );
    let h = Header::parse(&bytes, 0, "long.fits").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(h.text("LONGSTR").unwrap(), "The quick brown fox jumps over it");
    assert_eq!(h.text("AMPER").unwrap(), "ends in &");
    assert_eq!(h.text("ESO DET CHIP NAME").unwrap(), "CCD-1");
    assert_eq!(h.f64("ESO TEL AIRM").unwrap(), 1.25);
    assert!(h.get("CONTINUE").is_none());
}

#[test]
fn malformed_cards_are_kept_out_of_the_way_until_asked_for() {
    let bytes = hdu(
        &[
            "SIMPLE  =                    T",
            "HISTORY = text that is no value",
            "COMMENT = neither",
            "WEIRD   = 1.2.3 / unused",
            "EXPTIME =               0.5e+x",
            "GOOD    =                  4.5",
        ],
        &[],
    );
    let h = Header::parse(&bytes, 0, "m.fits").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(h.f64("GOOD").unwrap(), 4.5);
    let m = message(h.f64("EXPTIME").unwrap_err());
    assert!(m.contains("m.fits") && m.contains("card 5") && m.contains("EXPTIME") && m.contains("0.5e+x"), "{m}");
    let m = message(h.text("WEIRD").unwrap_err());
    assert!(m.contains("card 4") && m.contains("WEIRD"), "{m}");
    assert!(h.text_if_present("WEIRD").is_err() && h.text_if_present("NOPE").unwrap().is_none());
    assert!(matches!(h.get("HISTORY"), Some(FitsValue::None)));
}

fn primary_none() -> Vec<u8> {
    hdu(
        &[
            "SIMPLE  =                    T",
            "BITPIX  =                    8",
            "NAXIS   =                    0",
            "EXTEND  =                    T",
        ],
        &[],
    )
}

#[test]
fn a_tile_compressed_image_is_refused_saying_how_to_decompress_it() {
    let mut bytes = primary_none();
    bytes.extend(hdu(
        &[
            "XTENSION= 'BINTABLE'",
            "BITPIX  =                    8",
            "NAXIS   =                    2",
            "NAXIS1  =                    8",
            "NAXIS2  =                    2",
            "PCOUNT  =                   10",
            "GCOUNT  =                    1",
            "TFIELDS =                    1",
            "ZIMAGE  =                    T",
            "ZCMPTYPE= 'RICE_1  '",
        ],
        &[0; 26],
    ));
    let h = Header::parse(&bytes, 0, "c.fits.fz").unwrap();
    let m = message(FitsImage::read(&h, &bytes).unwrap_err());
    assert!(m.contains("c.fits.fz") && m.contains("ZIMAGE") && m.contains("RICE_1") && m.contains("funpack"), "{m}");
    assert!(!m.contains("NAXIS = 2"), "{m}");
}

#[test]
fn the_first_image_extension_is_read_when_the_primary_has_none() {
    let mut bytes = primary_none();
    // A table first (skipped), then the image, with its own BZERO.
    bytes.extend(hdu(
        &[
            "XTENSION= 'BINTABLE'",
            "BITPIX  =                    8",
            "NAXIS   =                    2",
            "NAXIS1  =                 3000",
            "NAXIS2  =                    1",
            "PCOUNT  =                    0",
            "GCOUNT  =                    1",
            "TFIELDS =                    0",
        ],
        &[7; 3000],
    ));
    let data: Vec<u8> =
        [0u16, 1, 65535, 40000].iter().flat_map(|v| (*v as i32 - 32768).to_be_bytes()[2..].to_vec()).collect();
    bytes.extend(hdu(
        &[
            "XTENSION= 'IMAGE   '",
            "BITPIX  =                   16",
            "NAXIS   =                    2",
            "NAXIS1  =                    2",
            "NAXIS2  =                    2",
            "PCOUNT  =                    0",
            "GCOUNT  =                    1",
            "BZERO   =                32768",
        ],
        &data,
    ));
    let h = Header::parse(&bytes, 0, "x.fits").unwrap();
    let img = FitsImage::read(&h, &bytes).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((img.width, img.height), (2, 2));
    assert_eq!(img.data, vec![0.0, 1.0, 65535.0, 40000.0]);
    // No image anywhere: said so.
    let m = message(FitsImage::read(&h, &primary_none()).unwrap_err());
    assert!(m.contains("NAXIS = 0") && m.contains("no IMAGE extension"), "{m}");
}

#[test]
fn extensions_after_a_primary_image_are_skipped_and_every_bitpix_scales() {
    type Case = (i64, Vec<u8>, [f64; 2]);
    let cases: Vec<Case> = vec![
        (8, vec![0, 200], [0.0, 200.0]),
        (16, [-2i16, 300].iter().flat_map(|v| v.to_be_bytes()).collect(), [-2.0, 300.0]),
        (32, [-70000i32, 5].iter().flat_map(|v| v.to_be_bytes()).collect(), [-70000.0, 5.0]),
        (-32, [1.5f32, -0.25].iter().flat_map(|v| v.to_be_bytes()).collect(), [1.5, -0.25]),
        (-64, [0.1f64, 1e200].iter().flat_map(|v| v.to_be_bytes()).collect(), [0.1, 1e200]),
    ];
    for (bitpix, data, stored) in cases {
        let cards = [
            "SIMPLE  =                    T".to_string(),
            format!("BITPIX  = {bitpix:>20}"),
            "NAXIS   =                    2".into(),
            "NAXIS1  =                    2".into(),
            "NAXIS2  =                    1".into(),
            "EXTEND  =                    T".into(),
            "BZERO   =                 -3.0".into(),
            "BSCALE  =                  2.0".into(),
        ];
        let mut bytes = hdu(&cards.iter().map(String::as_str).collect::<Vec<_>>(), &data);
        bytes.extend(hdu(
            &[
                "XTENSION= 'IMAGE   '",
                "BITPIX  =                    8",
                "NAXIS   =                    2",
                "NAXIS1  =                    9",
                "NAXIS2  =                    9",
            ],
            &[9; 81],
        ));
        let h = Header::parse(&bytes, 0, "p.fits").unwrap();
        let img = FitsImage::read(&h, &bytes).unwrap_or_else(|e| panic!("{bitpix}: {e}"));
        assert_eq!((img.width, img.height), (2, 1), "{bitpix}");
        assert_eq!(img.data, vec![-3.0 + 2.0 * stored[0], -3.0 + 2.0 * stored[1]], "{bitpix}");
    }
}

// ---- Through `regolith import` -------------------------------------------------------------

fn real(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/real").join(name)
}

/// `regolith import file -o dir/t.csv`: exit code, stderr, and the data rows' fields without
/// the columns that name the file.
fn import(dir: &Path, file: &Path) -> (Option<i32>, String, Vec<String>) {
    let out = dir.join("t.csv");
    let o = regolith(&["import", file.to_str().unwrap(), "-o", out.to_str().unwrap(), "-q"]);
    let name = file.file_stem().unwrap().to_string_lossy().to_string();
    let rows = std::fs::read_to_string(&out)
        .map(|t| {
            t.lines()
                .filter(|l| !l.starts_with('#'))
                .flat_map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>())
                .filter(|f| !f.contains(&name))
                .collect()
        })
        .unwrap_or_default();
    (o.status.code(), stderr(&o), rows)
}

#[test]
fn an_unused_malformed_fits_card_no_longer_aborts_the_import_and_changes_nothing() {
    let dir = scratch("formats-fits-malformed");
    let fits = std::fs::read(real("ROS_CAM1_20141024T113435F.FIT")).unwrap();
    let card = |key: &str| fits.chunks(80).position(|c| c.starts_with(key.as_bytes())).unwrap() * 80;
    let mut bad = fits.clone();
    let i = card("OBS_MODE");
    bad[i..i + 80].copy_from_slice(format!("{:<80}", "HISTORY = text").as_bytes());
    let i = card("CCDTEMP");
    bad[i + 10..i + 30].copy_from_slice(b"          -32.3.32 /");
    let (d0, d1) = (dir.join("a"), dir.join("b"));
    std::fs::create_dir_all(&d0).unwrap();
    std::fs::create_dir_all(&d1).unwrap();
    let p = d1.join("ROS_CAM1_20141024T113435F.FIT");
    std::fs::write(&p, &bad).unwrap();
    let (c0, e0, want) = import(&d0, &real("ROS_CAM1_20141024T113435F.FIT"));
    let (c1, e1, got) = import(&d1, &p);
    assert_eq!((c0, c1), (Some(0), Some(0)), "{e0}\n{e1}");
    assert!(want.len() > 20);
    assert_eq!(got, want);
    // A malformed card the importer needs exits 2 naming it and its card.
    let i = card("EXPTIME");
    bad[i + 10..i + 30].copy_from_slice(b"             6.0.1 /");
    std::fs::write(&p, &bad).unwrap();
    let (c, e, _) = import(&d1, &p);
    assert_eq!(c, Some(2), "{e}");
    assert!(e.contains(&format!("card {}", i / 80 + 1)) && e.contains("EXPTIME") && e.contains("6.0.1"), "{e}");
}

#[test]
fn label_units_are_converted_or_refused_through_the_import() {
    let dir = scratch("formats-units");
    // NEAR MSI with its exposure in <msec>: the same 0.089 s as <ms>.
    let lbl = std::fs::read_to_string(real("m0126865998f4_2p_iof.lbl")).unwrap();
    assert!(lbl.contains("89.00 <ms>  "));
    std::fs::copy(real("m0126865998f4_2p_iof.fit"), dir.join("m0126865998f4_2p_iof.fit")).unwrap();
    let p = dir.join("m0126865998f4_2p_iof.lbl");
    std::fs::write(&p, lbl.replace("89.00 <ms>  ", "89.00 <msec>")).unwrap();
    let (c, e, _) = import(&dir, &p);
    assert_eq!(c, Some(0), "{e}");
    let csv = std::fs::read_to_string(dir.join("t.csv")).unwrap();
    let mut lines = csv.lines().filter(|l| !l.starts_with('#'));
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = head.iter().position(|h| *h == "exposure_s").unwrap();
    assert_eq!(row[k].parse::<f64>().unwrap(), 0.089);
    // OSIRIS with an exposure in a unit no reader converts: exit 2, keyword and unit named.
    let mut img = std::fs::read(real("N20140320T204855543ID20F22.IMG")).unwrap();
    let at = img.windows(10).position(|w| w == b"1.0000 <s>").unwrap();
    img[at..at + 10].copy_from_slice(b"1.0000 <q>");
    let p = dir.join("N20140320T204855543ID20F22.IMG");
    std::fs::write(&p, &img).unwrap();
    let (c, e, _) = import(&dir, &p);
    assert_eq!(c, Some(2), "{e}");
    assert!(e.contains("EXPOSURE_DURATION") && e.contains("<q>"), "{e}");
}

#[test]
fn pixel_pitch_and_focal_length_are_read_in_their_units() {
    // OSIRIS NAC: 13.5 <MICRON> written as 0.0135 <mm> and 0.7168 <m> as 716.8 <mm> (the same
    // lengths, the same label size) give the same camera; a pitch in seconds is refused.
    let dir = scratch("formats-lengths");
    let original = std::fs::read(real("N20140320T204855543ID20F22.IMG")).unwrap();
    let replace = |img: &mut Vec<u8>, from: &[u8], to: &[u8]| {
        assert_eq!(from.len(), to.len());
        let at = img.windows(from.len()).position(|w| w == from).unwrap();
        img[at..at + from.len()].copy_from_slice(to);
    };
    let run = |img: &[u8], name: &str| {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("N20140320T204855543ID20F22.IMG");
        std::fs::write(&p, img).unwrap();
        let (c, e, _) = import(&d, &p);
        let toml = std::fs::read_to_string(d.join("t.toml")).unwrap_or_default();
        (
            c,
            e,
            toml.lines()
                .filter(|l| l.starts_with("focal_px") || l.starts_with("principal_point"))
                .map(String::from)
                .collect::<Vec<_>>(),
        )
    };
    let (c0, e0, k0) = run(&original, "as-shipped");
    assert_eq!(c0, Some(0), "{e0}");
    assert_eq!(k0.len(), 2, "{k0:?}");
    let mut mm = original.clone();
    replace(&mut mm, b"13.5 <MICRON>", b"0.0135 <mm>  ");
    replace(&mut mm, b"0.7168 <m>", b"716.8 <mm>");
    let (c1, e1, k1) = run(&mm, "in-mm");
    assert_eq!(c1, Some(0), "{e1}");
    assert_eq!(k1, k0, "the same camera from the same lengths in mm");
    let mut bad = original.clone();
    replace(&mut bad, b"13.5 <MICRON>", b"13.5 <s>     ");
    let (c2, e2, _) = run(&bad, "in-seconds");
    assert_eq!(c2, Some(2), "{e2}");
    assert!(e2.contains("DETECTOR_PIXEL_WIDTH") && e2.contains("<s>"), "{e2}");
}
