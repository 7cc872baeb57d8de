use super::*;

const LABEL: &str = "PDS_VERSION_ID = PDS3\r\n/* a comment */\r\nRECORD_BYTES = 512\r\n^IMAGE = 48\r\n\
        ^HEADER = (\"M0.FIT\", 5)\r\nNOTE = \"two\r\n   lines\"\r\nRA = 247.83928 <DEG>\r\n\
        V = (-87504483.726 <km>, 554270582.091 <km>,\r\n    304712663.722 <km>)\r\nT = 2014-03-20T20:49:59.690\r\n\
        MASK = \"16#39#\"\r\nR = 16#39#\r\nSET = {A, B}\r\nQ = NULL\r\n\
        GROUP = G\r\n  ROSETTA:X_START = 960\r\nEND_GROUP = G\r\n\
        OBJECT = IMAGE\r\n  LINES = 2048\r\nEND_OBJECT = IMAGE\r\nEND\r\nbinary data \x00\x01";

#[test]
fn the_grammar_on_a_label_with_every_construct() {
    let l = parse(LABEL.as_bytes(), "t.lbl").unwrap();
    assert_eq!(l.f64("RECORD_BYTES").unwrap(), 512.0);
    assert_eq!(l.get("^IMAGE").unwrap(), &Value::Integer(48));
    let h = l.get("^HEADER").unwrap().as_seq().unwrap();
    assert_eq!((h[0].as_str(), h[1].as_f64()), (Some("M0.FIT"), Some(5.0)));
    assert_eq!(l.text("NOTE").unwrap(), "two lines");
    assert_eq!(l.get("RA").unwrap().unit(), Some("DEG"));
    assert_eq!(l.vec3("V").unwrap(), [-87504483.726, 554270582.091, 304712663.722]);
    assert_eq!(l.text("T").unwrap(), "2014-03-20T20:49:59.690");
    assert_eq!(l.get("R").unwrap(), &Value::Integer(0x39));
    assert_eq!(l.get("SET").unwrap(), &Value::Set(vec![Value::Literal("A".into()), Value::Literal("B".into())]));
    assert!(l.get("Q").unwrap().is_null());
    // Groups are searched, objects are not.
    assert_eq!(l.f64("ROSETTA:X_START").unwrap(), 960.0);
    assert!(l.get("LINES").is_none());
    assert!(l.object("IMAGE").is_some());
    assert_eq!(&LABEL.as_bytes()[l.length..], b"binary data \x00\x01");
}

#[test]
fn broken_labels_say_where_and_what() {
    let cases: &[(&str, &str)] = &[
        ("A = 1\nB = \"open\n", "line 2"),
        ("A = 1\nB = (1, 2\n", "end of the file"),
        ("A = 1\n= 3\nEND\n", "keyword"),
        ("OBJECT = IMAGE\nLINES = 3\nEND\n", "END inside"),
        ("OBJECT = IMAGE\nEND_GROUP\nEND\n", "other keyword"),
        ("OBJECT = IMAGE\nEND_OBJECT = TABLE\nEND\n", "closes IMAGE"),
        ("A = 1\nB = 2\n", "without an END"),
        ("A = 1 /* open\nEND\n", "never closed"),
        ("A = 3 <km\nEND\n", "unit"),
        ("A = (1; 2)\nEND\n", "expected `,`"),
        ("A = 1..2.3\nEND\n", "1..2.3"),
    ];
    for (text, want) in cases {
        let e = parse(text.as_bytes(), "bad.lbl").unwrap_err();
        assert!(e.is_input(), "{text}");
        let m = e.to_string();
        assert!(m.contains("bad.lbl") && m.contains(want), "{text:?}: {m}");
    }
}

#[test]
fn the_shipped_labels_parse() {
    let root = env!("CARGO_MANIFEST_DIR");
    let msi = std::fs::read(format!("{root}/data/real/m0126865998f4_2p_iof.lbl")).unwrap();
    let l = parse(&msi, "msi").unwrap();
    assert_eq!(l.vec4("EMECL_SC_QUATERNION").unwrap()[0], 0.6152713528318168);
    assert_eq!(l.text("LINE_DISPLAY_DIRECTION").unwrap(), "UP");
    assert_eq!(l.get("EXPOSURE_DURATION").unwrap().unit(), Some("ms"));
    let nac = std::fs::read(format!("{root}/data/real/N20140320T204855543ID20F22.IMG")).unwrap();
    let l = parse(&nac, "nac").unwrap();
    assert_eq!(l.f64("RECORD_BYTES").unwrap() * (l.f64("^IMAGE").unwrap() - 1.0), 512.0 * 47.0);
    assert!(l.length <= 40 * 512, "{}", l.length);
    assert_eq!(l.f64("NORTH_AZIMUTH").unwrap(), 303.64237);
    assert!(l.get("ORIGIN_ROTATION_QUATERNION").unwrap().is_null());
}

#[test]
fn a_prefix_keeps_what_comes_before_the_first_error() {
    let text = "PDS_VERSION_ID = PDS3\nINSTRUMENT_ID = MSI\nGROUP = G\n  A = 1\nEND_GROUP\nB = )\nEND\n";
    assert!(is_label(text.as_bytes()) && !is_label(b"SIMPLE  =  T"));
    assert!(parse(text.as_bytes(), "p.lbl").is_err());
    let l = parse_prefix(text.as_bytes(), "p.lbl");
    assert_eq!(l.text("INSTRUMENT_ID").unwrap(), "MSI");
    assert_eq!(l.f64("A").unwrap(), 1.0);
    assert!(l.get("B").is_none());
    assert_eq!(parse_prefix(LABEL.as_bytes(), "t.lbl"), parse(LABEL.as_bytes(), "t.lbl").unwrap());
}
