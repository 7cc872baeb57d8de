//! Seeded mutations of the real products in data/real through the format readers (and, for
//! some runs, the whole instrument read, as a library call): no panic, and every refusal names
//! the file and a place in it (a line, card, byte, keyword, chunk or object).
//!
//! Mutations: byte flips, truncation, duplicated and deleted lines (80-byte cards in FITS),
//! numbers replaced by huge, negative, NaN or empty values, keywords changed in case, units
//! replaced by garbage. Most fall on the header or label, where the readers parse. Outside
//! the deep runs (1 in 10 to 1 in 50) the big products are cut 8 KiB after their header and
//! only the header's readers run, so that 10,000 runs take a few seconds; the deep runs read
//! the pixels and the whole instrument.

use std::path::{Path, PathBuf};

use regolith::error::Error;
use regolith::mission::formats::fits::{FitsImage, Header};
use regolith::mission::formats::isis::Cube;
use regolith::mission::formats::isis_tables::{PositionSeries, RotationSeries};
use regolith::mission::formats::odl::{self, Unit};
use regolith::mission::formats::{pds3, png_text, sumfile};
use regolith::mission::instruments::ProductFile;
use regolith::mission::registry::INSTRUMENTS;

/// splitmix64: a fixed sequence from a seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/real").join(name)
}

/// One mutation of `bytes`, falling in `text` (the header or label) but for whole-file flips
/// and truncations. `record`: the line length for line edits (None: newline-separated).
fn mutate(rng: &mut Rng, bytes: &[u8], text: usize, record: Option<usize>) -> Vec<u8> {
    let mut out = bytes.to_vec();
    if out.is_empty() {
        return out;
    }
    let text = text.min(out.len()).max(1);
    match rng.below(8) {
        0 => {
            // Flip 1 to 8 bytes, anywhere or in the text.
            for _ in 0..1 + rng.below(8) {
                let i = if rng.below(4) == 0 { rng.below(out.len()) } else { rng.below(text) };
                out[i] ^= 1 << rng.below(8);
            }
        }
        1 => {
            let at = if rng.below(2) == 0 { rng.below(text) } else { rng.below(out.len()) };
            out.truncate(at);
        }
        2 | 3 => {
            // Duplicate or delete a line (a card).
            let (start, end) = line_at(&out, rng.below(text), record);
            let line = out[start..end].to_vec();
            if rng.below(2) == 0 {
                out.splice(start..start, line);
            } else {
                out.drain(start..end);
            }
        }
        4 | 5 => {
            // A number replaced.
            if let Some((s, e)) = number_at(&out[..text], rng.below(text)) {
                let by: &[u8] = match rng.below(6) {
                    0 => b"1e308",
                    1 => b"-99999999999999999999",
                    2 => b"NaN",
                    3 => b"",
                    4 => b"-1",
                    _ => b"18446744073709551616",
                };
                if record.is_some() {
                    // Keep the 80-byte cards in step.
                    let mut field = by.to_vec();
                    field.resize(e - s, b' ');
                    out.splice(s..e, field.into_iter().take(e - s));
                } else {
                    out.splice(s..e, by.iter().copied());
                }
            }
        }
        6 => {
            // A keyword's case changed: the line's first word.
            let (start, end) = line_at(&out, rng.below(text), record);
            let lower = rng.below(2) == 0;
            for c in &mut out[start..end] {
                if *c == b'=' {
                    break;
                }
                *c = if lower { c.to_ascii_lowercase() } else { c.to_ascii_uppercase() };
            }
        }
        _ => {
            // A unit made garbage, or a garbage unit added.
            let from = rng.below(text);
            match out[from..text].iter().position(|&c| c == b'<') {
                Some(k) => {
                    let i = from + k + 1;
                    let garbage: &[u8] = [&b"furlong"[..], b"", b"<<", b"KM/S/S", b"\xff"][rng.below(5)];
                    let end = out[i..].iter().position(|&c| c == b'>').map_or(out.len(), |p| i + p);
                    out.splice(i..end, garbage.iter().copied());
                }
                None => {
                    let (_, end) = line_at(&out, from, record);
                    let at = end.saturating_sub(if record.is_some() { 10 } else { 1 });
                    out.splice(at..at, b" <zz>".iter().copied());
                }
            }
        }
    }
    out
}

/// The line (or record) around byte `i`.
fn line_at(b: &[u8], i: usize, record: Option<usize>) -> (usize, usize) {
    let i = i.min(b.len().saturating_sub(1));
    match record {
        Some(r) => ((i / r) * r, ((i / r) * r + r).min(b.len())),
        None => {
            let start = b[..i].iter().rposition(|&c| c == b'\n').map_or(0, |p| p + 1);
            let end = b[i..].iter().position(|&c| c == b'\n').map_or(b.len(), |p| i + p + 1);
            (start, end)
        }
    }
}

/// The next number at or after byte `i`.
fn number_at(b: &[u8], i: usize) -> Option<(usize, usize)> {
    let s = i + b[i..].iter().position(|c| c.is_ascii_digit())?;
    let s = if s > 0 && b[s - 1] == b'-' { s - 1 } else { s };
    let e = s
        + 1
        + b[s + 1..].iter().position(|c| !(c.is_ascii_digit() || b".eE+-".contains(c))).unwrap_or(b.len() - s - 1);
    Some((s, e))
}

/// What the runs of one format came to.
#[derive(Default, Debug)]
struct Counts {
    runs: usize,
    accepted: usize,
    refused: usize,
    /// Deep runs (the whole instrument read) taken, refused, and recognised by no instrument.
    deep_accepted: usize,
    deep_refused: usize,
    unrecognised: usize,
}

/// Words that name a place in a file.
const PLACES: &[&str] = &["line", "card", "byte", "keyword", "chunk", "HDU", "Object", "OBJECT", "IMAGE", "column"];

/// Tallies one outcome; a refusal must name `file` and a place, else it is kept for the report.
fn tally<T>(c: &mut Counts, bad: &mut Vec<String>, file: &str, r: regolith::error::Result<T>) {
    match r {
        Ok(_) => c.accepted += 1,
        Err(e) => {
            c.refused += 1;
            let ok = match &e {
                Error::Input(i) => {
                    i.source.contains(file)
                        && i.location.as_deref().is_some_and(|l| PLACES.iter().any(|p| l.contains(p)))
                }
                Error::Other(_) => false,
            };
            if !ok && bad.len() < 20 {
                bad.push(e.to_string());
            }
        }
    }
}

/// The whole read of a mutated product, as `regolith import` makes it, minus the file system.
fn deep(c: &mut Counts, bad: &mut Vec<String>, path: &Path, bytes: Vec<u8>) {
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    let product = ProductFile { path: path.to_path_buf(), bytes, kernels: Vec::new() };
    match INSTRUMENTS.iter().find(|i| i.detect(&product)) {
        Some(i) => {
            let mut d = Counts::default();
            tally(&mut d, bad, &name, i.read(&product));
            c.deep_accepted += d.accepted;
            c.deep_refused += d.refused;
        }
        None => c.unrecognised += 1,
    }
}

/// The header's readers, and the image's where `pixels` (the full file).
fn fits_readers(bytes: &[u8], src: &str, pixels: bool) -> regolith::error::Result<()> {
    let h = Header::parse(bytes, 0, src)?;
    for k in ["EXPTIME", "NAXIS1", "DATE-OBS", "INSTRUME", "BZERO"] {
        let _ = h.f64(k);
        let _ = h.text(k);
    }
    let _ = h.tan_wcs();
    h.data_bytes()?;
    if pixels { FitsImage::read(&h, bytes).map(|_| ()) } else { h.int("NAXIS1").map(|_| ()) }
}

/// The label's readers, and the image's where `pixels` (the full file).
fn odl_readers(bytes: &[u8], src: &str, pixels: bool) -> regolith::error::Result<()> {
    let l = odl::parse(bytes, src)?;
    let _ = pds3::instrument_id(&l);
    let _ = pds3::start_time(&l)?;
    let _ = pds3::duration_s(&l, "EXPOSURE_DURATION")?;
    for k in ["TARGET_CENTER_DISTANCE", "RIGHT_ASCENSION"] {
        let _ = l.f64_in(k, if k.starts_with('T') { Unit::Kilometres } else { Unit::Degrees });
    }
    let _ = l.vec3_in("SC_TARGET_POSITION_VECTOR", Unit::Kilometres);
    let _ = l.f64_in("TELESCOPE_FOCAL_LENGTH", Unit::Millimetres);
    let _ = l.f64_in("DETECTOR_PIXEL_WIDTH", Unit::Micrometres);
    let (file, at) = pds3::pointer(&l, "^IMAGE")?;
    if file.is_none() && pixels {
        pds3::read_image(&l, bytes, at, "DN", pds3::lines_display_up(&l))?;
    }
    Ok(())
}

fn isis_readers(bytes: &[u8], src: &str) -> regolith::error::Result<()> {
    let cube = Cube::parse(bytes, src)?;
    let core = cube.core()?;
    let _ = cube.alpha_cube()?;
    let _ = cube.blob(bytes, "OriginalLabel")?;
    let p = RotationSeries::read(&cube, bytes, "InstrumentPointing")?;
    let _ = p.at(6.37e8);
    let s = PositionSeries::read(&cube, bytes, "InstrumentPosition")?;
    let _ = s.at(6.37e8);
    cube.band(&core, bytes, 1, "DN").map(|_| ())
}

/// The chunks of a PNG: (start, end) of each, from its length field.
fn chunks(b: &[u8]) -> Vec<(usize, usize, [u8; 4])> {
    let mut out = Vec::new();
    let mut pos = 8;
    while pos + 12 <= b.len() {
        let len = u32::from_be_bytes(b[pos..pos + 4].try_into().unwrap()) as usize;
        let end = pos + 12 + len;
        out.push((pos, end, b[pos + 4..pos + 8].try_into().unwrap()));
        pos = end;
    }
    out
}

fn crc32(data: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// A small grey PNG carrying the real MapCam PNG's text chunks (the pixels are not what is
/// fuzzed; decoding 1.9 MB of them 2,000 times would be the whole run).
fn small_png_with_text(real: &[u8]) -> (Vec<u8>, usize) {
    let mut small = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut small, 4, 4);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        let mut w = enc.write_header().unwrap();
        w.write_image_data(&[7u8; 32]).unwrap();
    }
    let text: Vec<u8> = chunks(real)
        .into_iter()
        .filter(|(_, _, k)| matches!(k, b"tEXt" | b"zTXt" | b"iTXt"))
        .flat_map(|(s, e, _)| real[s..e].to_vec())
        .collect();
    let iend = chunks(&small).last().unwrap().0;
    let head = small[..iend].to_vec();
    let text_at = head.len();
    (head.into_iter().chain(text).chain(small[iend..].iter().copied()).collect(), text_at)
}

/// A mutation of the text chunks, with their CRCs made right again half the time (so that the
/// FITS value parser, not only the chunk check, sees the change).
fn mutate_png(rng: &mut Rng, b: &[u8], text_at: usize) -> Vec<u8> {
    let mut out = b.to_vec();
    let cs: Vec<_> = chunks(&out).into_iter().filter(|&(s, _, _)| s >= text_at).collect();
    let (s, e, _) = cs[rng.below(cs.len().saturating_sub(1))];
    match rng.below(4) {
        0 => out.truncate(text_at + rng.below(out.len() - text_at)),
        _ => {
            let body = s + 8..e - 4;
            let mut chunk = out[body.clone()].to_vec();
            let keep_crc = rng.below(2) == 0;
            let m = mutate(rng, &chunk, chunk.len(), None);
            chunk = m;
            let mut new = ((chunk.len()) as u32).to_be_bytes().to_vec();
            new.extend(&out[s + 4..s + 8]);
            new.extend(&chunk);
            let crc = if keep_crc { u32::from_be_bytes(out[e - 4..e].try_into().unwrap()) } else { crc32(&new[4..]) };
            new.extend(crc.to_be_bytes());
            let _ = body;
            out.splice(s..e, new);
        }
    }
    out
}

#[test]
fn ten_thousand_mutations_of_the_real_products_never_panic_and_every_refusal_names_its_place() {
    let started = std::time::Instant::now();
    let mut bad: Vec<String> = Vec::new();
    let mut report = Vec::new();
    let mut rng = Rng(22);

    // FITS: the NavCam frame and the MSI FITS file (header up to the data).
    for (name, runs) in [("ROS_CAM1_20141024T113435F.FIT", 1500), ("m0126865998f4_2p_iof.fit", 1000)] {
        let path = data(name);
        let bytes = std::fs::read(&path).unwrap();
        let h = Header::parse(&bytes, 0, name).unwrap();
        let head = h.data_offset;
        let short = &bytes[..(head + 8192).min(bytes.len())];
        let mut c = Counts::default();
        for run in 0..runs {
            c.runs += 1;
            if run % 25 == 0 {
                let m = mutate(&mut rng, &bytes, head, Some(80));
                let r = fits_readers(&m, name, true);
                tally(&mut c, &mut bad, name, r);
                if name.starts_with("ROS") {
                    deep(&mut c, &mut bad, &path, m);
                }
            } else {
                let m = mutate(&mut rng, short, head, Some(80));
                tally(&mut c, &mut bad, name, fits_readers(&m, name, false));
            }
        }
        report.push((format!("FITS {name}"), c));
    }

    // ODL: the OSIRIS product (label attached) and the MSI label (its FITS file beside it).
    for (name, runs) in [("N20140320T204855543ID20F22.IMG", 1500), ("m0126865998f4_2p_iof.lbl", 1500)] {
        let path = data(name);
        let bytes = std::fs::read(&path).unwrap();
        let l = odl::parse(&bytes, name).unwrap();
        let head = l.length;
        let short = &bytes[..(head + 8192).min(bytes.len())];
        let mut c = Counts::default();
        for run in 0..runs {
            c.runs += 1;
            let full = run % 50 == 0;
            let m = mutate(&mut rng, if full { &bytes } else { short }, head, None);
            tally(&mut c, &mut bad, name, odl_readers(&m, name, full));
            if full || name.ends_with(".lbl") && run % 10 == 0 {
                deep(&mut c, &mut bad, &path, m);
            }
        }
        report.push((format!("ODL {name}"), c));
    }

    // SUMFILE: every run through the parser and the instrument.
    {
        let name = "M605862153F5.SUM";
        let path = data(name);
        let bytes = std::fs::read(&path).unwrap();
        let mut c = Counts::default();
        for run in 0..1500 {
            c.runs += 1;
            let m = mutate(&mut rng, &bytes, bytes.len(), None);
            tally(&mut c, &mut bad, name, sumfile::parse(name, &m));
            if run % 10 == 0 {
                deep(&mut c, &mut bad, &path, m);
            }
        }
        report.push((name.to_string(), c));
    }

    // PNG text chunks: the MapCam PNG's, on a small PNG.
    {
        let name = "ocams20190314t190123s972_map_iofl2pan_77236.png";
        let real = std::fs::read(data(name)).unwrap();
        let (small, text_at) = small_png_with_text(&real);
        assert!(png_text::read(name, &small).is_ok());
        let mut c = Counts::default();
        for _ in 0..1500 {
            c.runs += 1;
            let m = mutate_png(&mut rng, &small, text_at);
            let r = png_text::read(name, &m).and_then(|(h, _)| {
                for k in ["EXPTIME", "DATE-OBS", "INSTRUME", "BENNURA"] {
                    h.f64(k).map(|_| ()).or_else(|_| h.text(k).map(|_| ())).ok();
                }
                h.f64("EXPTIME").map(|_| ())
            });
            tally(&mut c, &mut bad, name, r);
        }
        report.push((format!("PNG text {name}"), c));
    }

    // ISIS cube: label and tables.
    {
        let name = "20200303T213031S138_ncm_L0-reduced.cub";
        let path = data(name);
        let bytes = std::fs::read(&path).unwrap();
        let text = bytes.iter().position(|&c| c == 0).unwrap_or(bytes.len());
        let mut c = Counts::default();
        for run in 0..1500 {
            c.runs += 1;
            let m = mutate(&mut rng, &bytes, if run % 4 == 0 { bytes.len() } else { text }, None);
            tally(&mut c, &mut bad, name, isis_readers(&m, name));
            if run % 20 == 0 {
                deep(&mut c, &mut bad, &path, m);
            }
        }
        report.push((format!("ISIS {name}"), c));
    }

    let total: usize = report.iter().map(|(_, c)| c.runs).sum();
    for (what, c) in &report {
        println!(
            "fuzz {what}: {} runs, readers {} accepted / {} refused; deep runs {} accepted / {} refused / {} recognised by no instrument",
            c.runs, c.accepted, c.refused, c.deep_accepted, c.deep_refused, c.unrecognised
        );
    }
    println!("fuzz total: {total} runs in {:.1} s, 0 panics", started.elapsed().as_secs_f64());
    assert_eq!(total, 10_000);
    assert!(bad.is_empty(), "refusals that name no place:\n{}", bad.join("\n"));
}
