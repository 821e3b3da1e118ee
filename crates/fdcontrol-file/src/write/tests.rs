use super::*;
use crate::parse;

#[test]
fn doubles_are_written_as_python_repr_writes_them() {
    for (v, want) in [
        (0.0, "0.0"),
        (-0.0, "-0.0"),
        (1.0, "1.0"),
        (-2.5, "-2.5"),
        (0.1, "0.1"),
        (1.0 / 3.0, "0.3333333333333333"),
        (0.0001, "0.0001"),
        (0.00001, "1e-05"),
        (1.5e-7, "1.5e-07"),
        (123456789.12345679, "123456789.12345679"),
        (1e15, "1000000000000000.0"),
        (9999999999999998.0, "9999999999999998.0"),
        (1e16, "1e+16"),
        (1.25e100, "1.25e+100"),
        (f64::MAX, "1.7976931348623157e+308"),
        (f64::MIN_POSITIVE, "2.2250738585072014e-308"),
        (5e-324, "5e-324"),
        (-1e-310, "-1e-310"),
    ] {
        assert_eq!(python_float(v), want, "{v:e}");
        assert_eq!(
            python_float(v).parse::<f64>().unwrap().to_bits(),
            v.to_bits()
        );
    }
}

#[test]
fn strings_are_escaped_as_python_json_dumps_escapes_them() {
    let cases = [
        ("plain", false, r#""plain""#),
        ("q\"b\\", false, r#""q\"b\\""#),
        (
            "\n\r\t\u{8}\u{c}\u{1}\u{7f}",
            false,
            "\"\\n\\r\\t\\b\\f\\u0001\u{7f}\"",
        ),
        ("ümlaut 😀", false, "\"ümlaut 😀\""),
        (
            "ümlaut 😀\u{7f}",
            true,
            r#""\u00fcmlaut \ud83d\ude00\u007f""#,
        ),
    ];
    for (s, ascii, want) in cases {
        let mut out = String::new();
        string(&mut out, s, ascii);
        assert_eq!(out, want);
    }
}

#[test]
fn arrays_of_scalars_stay_on_one_line_and_containers_do_not() {
    let value = serde_json::json!({
        "flat": [1, -2, 0.5, "x", true, null],
        "empty": [],
        "none": {},
        "nested": [[1.0], {"k": 1e-5}],
        "ü": 1
    });
    let mut out = String::new();
    dump(&mut out, &value, "");
    let want = "{\n  \"flat\": [1, -2, 0.5, \"x\", true, null],\n  \"empty\": [],\n  \
                \"none\": {},\n  \"nested\": [\n    [1.0],\n    {\n      \"k\": 1e-05\n    }\n  \
                ],\n  \"\\u00fc\": 1\n}";
    assert_eq!(out, want);
}

/// A file written by fdcontrol's Python `save_controller` (awkward doubles, units, provenance
/// with nested values, non-ASCII keys and values) reads and writes back to the same bytes.
#[test]
fn a_file_written_by_python_is_written_back_byte_for_byte() {
    let text = include_str!("../../tests/data/python_written.json");
    let file = parse(text).unwrap();
    assert_eq!(file.to_text(), text);
}
