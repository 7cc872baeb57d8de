use super::*;

/// A FITS file from cards (each padded to 80) and big-endian data.
pub(crate) fn fits_bytes(cards: &[&str], data: &[u8]) -> Vec<u8> {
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
fn values_parse_as_the_standard_writes_them() {
    assert_eq!(parse_value("                   T / conforms").unwrap().0, Value::Logical(true));
    assert_eq!(parse_value("                1024 / length").unwrap(), (Value::Integer(1024), "length".into()));
    assert_eq!(parse_value("       -232814109.229 / km").unwrap().0, Value::Real(-232814109.229));
    assert_eq!(parse_value(" 1.5D-3").unwrap().0, Value::Real(1.5e-3));
    assert_eq!(parse_value(" 'O''HARA  ' / name").unwrap(), (Value::Text("O'HARA".into()), "name".into()));
    assert_eq!(parse_value(" 'a/b' ").unwrap().0, Value::Text("a/b".into()));
    assert_eq!(parse_value("   / only a comment").unwrap().0, Value::None);
    assert!(parse_value(" 'unclosed").unwrap_err().contains("quote"));
    assert!(parse_value(" 12..5 / x").unwrap_err().contains("12..5"));
    assert!(parse_value(" 'x' junk").unwrap_err().contains("junk"));
}

#[test]
fn header_reads_to_end_and_data_apply_bzero_bscale_bottom_up() {
    let data: Vec<u8> = [1i16, 2, 3, 4, 5, 6].iter().flat_map(|v| v.to_be_bytes()).collect();
    let bytes = fits_bytes(
        &[
            "SIMPLE  =                    T",
            "BITPIX  =                   16",
            "NAXIS   =                    2",
            "NAXIS1  =                    3",
            "NAXIS2  =                    2",
            "BZERO   =                32768",
            "BSCALE  =                  2.0",
            "OBJECT  = 'EROS    '           / target",
            "COMMENT free text",
        ],
        &data,
    );
    let h = Header::parse(&bytes, 0, "t.fits").unwrap();
    assert_eq!(h.data_offset, BLOCK);
    assert_eq!(h.text("OBJECT").unwrap(), "EROS");
    assert_eq!(h.cards.len(), 9);
    let img = FitsImage::read(&h, &bytes).unwrap();
    assert_eq!((img.width, img.height), (3, 2));
    assert_eq!(img.data, vec![32770.0, 32772.0, 32774.0, 32776.0, 32778.0, 32780.0]);
    // Display order: the file's second row on top.
    assert_eq!(img.rows_top_down(), vec![32776.0, 32778.0, 32780.0, 32770.0, 32772.0, 32774.0]);
}

#[test]
fn broken_headers_name_the_card_and_keyword() {
    let good = fits_bytes(&["SIMPLE  =                    T", "EXPTIME =                 6.01"], &[]);
    // No END: cut the file before it.
    let e = Header::parse(&good[..160], 0, "cut.fit").unwrap_err();
    assert!(e.is_input() && e.to_string().contains("cut.fit") && e.to_string().contains("END"), "{e}");
    let bad = fits_bytes(&["SIMPLE  =                    T", "EXPTIME =                6.0.1"], &[]);
    // The malformed card is kept out of the way until it is asked for (issue 22).
    let e = Header::parse(&bad, 0, "bad.fit").unwrap().f64("EXPTIME").unwrap_err().to_string();
    assert!(e.contains("card 2") && e.contains("EXPTIME") && e.contains("6.0.1"), "{e}");
    let e = Header::parse(b"PNG....", 0, "x.png").unwrap_err().to_string();
    assert!(e.contains("x.png"), "{e}");
    let h = Header::parse(&good, 0, "g.fit").unwrap();
    let e = h.f64("TARGDIST").unwrap_err().to_string();
    assert!(e.contains("g.fit") && e.contains("TARGDIST") && e.contains("missing"), "{e}");
    // Truncated data.
    let cards = [
        "SIMPLE  =                    T",
        "BITPIX  =                  -32",
        "NAXIS   =                    2",
        "NAXIS1  =                  100",
        "NAXIS2  =                  100",
    ];
    let mut short = fits_bytes(&cards, &[0u8; 400]);
    short.truncate(BLOCK + 400);
    let h = Header::parse(&short, 0, "short.fit").unwrap();
    let e = FitsImage::read(&h, &short).unwrap_err().to_string();
    assert!(e.contains("short.fit") && e.contains("truncated"), "{e}");
}

#[test]
fn peek_finds_a_keyword_in_a_header_broken_elsewhere() {
    let cards = ["SIMPLE  =                    T", "EXPTIME =                6.0.1", "INSTRUME= 'ROSETTA-NAVCAM1'"];
    let bytes = fits_bytes(&cards, &[]);
    assert!(is_fits(&bytes) && Header::parse(&bytes, 0, "b.fit").unwrap().f64("EXPTIME").is_err());
    assert_eq!(peek_text(&bytes, "instrume").as_deref(), Some("ROSETTA-NAVCAM1"));
    assert_eq!(peek_text(&bytes, "OBJECT"), None);
    // Not after END.
    let after = fits_bytes(&["SIMPLE  =                    T", "END", "INSTRUME= 'X'"], &[]);
    assert_eq!(peek_text(&after, "INSTRUME"), None);
}
