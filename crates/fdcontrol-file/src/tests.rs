//! The reader, the model and the writer on the example of the format's documentation.

use fdcontrol_core::{AfterAlarm, Discretization};
use nalgebra::DMatrix;
use proptest::prelude::*;
use serde_json::{Value, json};

use super::*;

/// The example of `docs/controller-format.md`, with a discrete form added.
const EXAMPLE: &str = r#"{
      "format": "fdcontrol-controller",
      "version": 1,
      "continuous": {
        "a": {"shape": [1, 1], "data": [-2.0]},
        "b_u": {"shape": [1, 1], "data": [0.0]},
        "b_y": {"shape": [1, 1], "data": [1.0]},
        "c": {"shape": [1, 1], "data": [-0.5]},
        "d": {"shape": [1, 1], "data": [0.0]},
        "c_r": {"shape": [1, 1], "data": [1.0]},
        "d_ru": {"shape": [1, 1], "data": [0.0]},
        "d_ry": {"shape": [1, 1], "data": [0.25]}
      },
      "discrete": {
        "dt": 0.001, "method": "zoh",
        "a": {"shape": [1, 1], "data": [0.9980019986673331]},
        "b_u": {"shape": [1, 1], "data": [0.0]},
        "b_y": {"shape": [1, 1], "data": [0.0009990006663334665]},
        "c": {"shape": [1, 1], "data": [-0.5]},
        "d": {"shape": [1, 1], "data": [0.0]},
        "c_r": {"shape": [1, 1], "data": [1.0]},
        "d_ru": {"shape": [1, 1], "data": [0.0]},
        "d_ry": {"shape": [1, 1], "data": [0.25]}
      },
      "signals": {
        "y": [{"name": "y1", "unit": "m"}],
        "u": [{"name": "u1", "unit": "N"}],
        "r": [{"name": "r1", "unit": "m"}]
      },
      "cusum": [{"mu0": 0.0, "sigma": 0.01, "k": 0.5, "h": 8.0, "reset": true,
                 "head_start": 0.0}],
      "provenance": {"gamma": 0.51, "gamma_verified": 0.507, "certified": true,
                     "plant": "example", "fdcontrol_version": "0.1.0",
                     "created": "2026-12-12T22:00:00Z"}
    }"#;

fn edited(from: &str, to: &str) -> String {
    assert!(EXAMPLE.contains(from), "{from} not in the example");
    EXAMPLE.replacen(from, to, 1)
}

fn err(text: &str) -> FileError {
    match parse(text) {
        Ok(_) => panic!("parsed although it should not:\n{text}"),
        Err(e) => e,
    }
}

fn invalid_path(e: &FileError) -> &str {
    match e {
        FileError::Invalid { path, .. } | FileError::Field { path, .. } => path,
        other => panic!("expected a field error, got {other:?}"),
    }
}

#[test]
fn the_example_parses_with_every_part() {
    let f = parse(EXAMPLE).unwrap();
    assert_eq!((f.n(), f.nu(), f.ny(), f.nr()), (1, 1, 1, 1));
    assert_eq!(f.continuous().unwrap().a()[(0, 0)], -2.0);
    let d = f.discrete().unwrap();
    assert_eq!(d.dt(), 0.001);
    assert_eq!(d.method(), DiscreteOrigin::Discretized(Discretization::Zoh));
    assert_eq!(d.controller().a()[(0, 0)], 0.9980019986673331);
    assert_eq!(f.signals().y, vec![Signal::new("y1", "m")]);
    assert_eq!(f.signals().u[0].unit, "N");
    let c = f.cusum().unwrap();
    assert_eq!((c[0].sigma, c[0].h, c[0].reset), (0.01, 8.0, true));
    assert_eq!(f.provenance()["plant"], Value::from("example"));
    assert_eq!(f.cusums().unwrap().len(), 1);
}

#[test]
fn matrices_are_row_major() {
    let text = edited(
        r#""b_y": {"shape": [1, 1], "data": [1.0]},"#,
        r#""b_y": {"shape": [1, 3], "data": [1.0, 2.0, 3.0]},"#,
    )
    .replacen(
        r#""d": {"shape": [1, 1], "data": [0.0]},"#,
        r#""d": {"shape": [1, 3], "data": [4.0, 5.0, 6.0]},"#,
        1,
    )
    .replacen(
        r#""d_ry": {"shape": [1, 1], "data": [0.25]}"#,
        r#""d_ry": {"shape": [1, 3], "data": [7.0, 8.0, 9.0]}"#,
        1,
    );
    let text = text.replacen(r#""discrete": {"#, r#""unused": {"#, 1);
    let start = text.find(r#""unused""#).unwrap();
    let end = start + text[start..].find("},\n      \"signals\"").unwrap() + 3;
    let text = format!("{}{}", &text[..start], &text[end..]).replacen(
        r#""y": [{"name": "y1", "unit": "m"}]"#,
        r#""y": [{"name": "y1", "unit": "m"}, {"name": "y2", "unit": "m"},
                     {"name": "y3", "unit": "m"}]"#,
        1,
    );
    let f = parse(&text).unwrap();
    let c = f.continuous().unwrap();
    assert_eq!(c.b_y().as_slice(), &[1.0, 2.0, 3.0]);
    assert_eq!(c.d()[(0, 2)], 6.0);
    assert!(f.discrete().is_none());

    let two_by_two = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 3.0, 4.0]);
    let written = crate::write::matrix(&two_by_two);
    assert_eq!(written["data"], json!([1.0, 2.0, 3.0, 4.0]));
    assert_eq!(
        matrix_from_rows("m", 2, 2, &[1.0, 2.0, 3.0, 4.0]).unwrap(),
        two_by_two
    );
}

#[test]
fn to_json_round_trips_bit_exactly() {
    let awkward = [
        0.1,
        -0.0,
        1e-310,
        f64::MAX,
        f64::MIN_POSITIVE,
        1.0 / 3.0,
        -2.5e-17,
        123456789.12345679,
    ];
    let data: Vec<String> = awkward.iter().map(|v| format!("{v:e}")).collect();
    let text = edited(
        r#""a": {"shape": [1, 1], "data": [-2.0]},"#,
        r#""a": {"shape": [1, 1], "data": [-2.0]}, "#,
    )
    .replacen(
        r#""b_y": {"shape": [1, 1], "data": [1.0]},"#,
        &format!(
            r#""b_y": {{"shape": [1, 8], "data": [{}]}},"#,
            data.join(", ")
        ),
        1,
    );
    // Give every form eight measurements so the file stays consistent.
    let text = text
        .replace(
            r#""d": {"shape": [1, 1], "data": [0.0]},"#,
            r#""d": {"shape": [1, 8], "data": [0, 0, 0, 0, 0, 0, 0, 0]},"#,
        )
        .replace(
            r#""d_ry": {"shape": [1, 1], "data": [0.25]}"#,
            r#""d_ry": {"shape": [1, 8], "data": [0.25, 0, 0, 0, 0, 0, 0, 0]}"#,
        )
        .replacen(
            r#""b_y": {"shape": [1, 1], "data": [0.0009990006663334665]},"#,
            r#""b_y": {"shape": [1, 8], "data": [1, 2, 3, 4, 5, 6, 7, 8]},"#,
            1,
        )
        .replacen(
            r#""y": [{"name": "y1", "unit": "m"}]"#,
            r#""y": [{"name": "y1", "unit": "m"}, {"name": "y2", "unit": ""},
                     {"name": "y3", "unit": ""}, {"name": "y4", "unit": ""},
                     {"name": "y5", "unit": ""}, {"name": "y6", "unit": ""},
                     {"name": "y7", "unit": ""}, {"name": "y8", "unit": "m/s^2"}]"#,
            1,
        );
    let f = parse(&text).unwrap();
    let b_y = f.continuous().unwrap().b_y().clone();
    for (got, want) in b_y.iter().zip(awkward) {
        assert_eq!(got.to_bits(), want.to_bits());
    }
    let again = parse(&f.to_json()).unwrap();
    assert_eq!(again, f);
    for (got, want) in again.continuous().unwrap().b_y().iter().zip(awkward) {
        assert_eq!(got.to_bits(), want.to_bits());
    }
    assert_eq!(again.to_json(), f.to_json());
}

#[test]
fn syntax_errors_give_line_and_column() {
    let text = edited(r#""version": 1,"#, r#""version": 1,,"#);
    match err(&text) {
        FileError::Syntax { line, column, .. } => assert_eq!((line, column), (3, 20)),
        other => panic!("{other:?}"),
    }
    assert!(matches!(err(""), FileError::Syntax { line: 1, .. }));
    assert!(matches!(
        err(&EXAMPLE[..EXAMPLE.len() - 3]),
        FileError::Syntax { .. }
    ));
    assert!(matches!(
        err(&format!("{EXAMPLE} []")),
        FileError::Syntax { .. }
    ));
}

#[test]
fn wrong_format_and_version_are_named_before_anything_else() {
    let e = err(&edited(
        r#""format": "fdcontrol-controller""#,
        r#""format": "other""#,
    ));
    assert_eq!(
        e,
        FileError::Format {
            found: "\"other\"".into()
        }
    );
    // A version-3 file with keys this reader does not know is reported by its version.
    let e = err(&edited(
        r#""version": 1,"#,
        r#""version": 3, "new_key": 0,"#,
    ));
    assert_eq!(
        e,
        FileError::Version {
            found: "3".into(),
            supported: "1 and 2".into()
        }
    );
    assert!(
        e.to_string()
            .ends_with("unsupported format version 3; this reader supports versions 1 and 2")
    );
    assert!(matches!(
        err(&edited(r#""version": 1,"#, r#""version": "1","#)),
        FileError::Version { .. }
    ));
    assert!(matches!(
        err(&edited(r#""version": 1,"#, r#""version": 1.5,"#)),
        FileError::Version { .. }
    ));
    assert_eq!(
        invalid_path(&err(&edited(r#""version": 1,"#, ""))),
        "version"
    );
    assert!(matches!(err("[1, 2]"), FileError::Field { .. }));
}

#[test]
fn unknown_missing_and_mistyped_keys_name_their_path() {
    let e = err(&edited(r#""version": 1,"#, r#""version": 1, "extra": 0,"#));
    assert_eq!(invalid_path(&e), "extra");
    assert!(e.to_string().contains("unknown field `extra`"), "{e}");
    let e = err(&edited(r#""dt": 0.001,"#, r#""dt": 0.001, "dtt": 1,"#));
    assert_eq!(invalid_path(&e), "discrete.dtt");
    let e = err(&edited(
        r#""b_y": {"shape": [1, 1], "data": [1.0]},"#,
        r#""b_y": {"shape": [1, 1], "data": ["1.0"]},"#,
    ));
    assert_eq!(invalid_path(&e), "continuous.b_y.data[0]");
    match &e {
        FileError::Field { line, .. } => assert_eq!(*line, 7),
        other => panic!("{other:?}"),
    }
    let e = err(&edited(r#""method": "zoh""#, r#""method": "euler""#));
    assert_eq!(invalid_path(&e), "discrete.method");
    let e = err(&edited(r#", "reset": true"#, ""));
    assert_eq!(invalid_path(&e), "cusum[0]");
    assert!(e.to_string().contains("missing field `reset`"), "{e}");
    let e = err(&edited(r#""unit": "N""#, r#""unit": 3"#));
    assert_eq!(invalid_path(&e), "signals.u[0].unit");
    let e = err(&edited(
        r#""c": {"shape": [1, 1], "data": [-0.5]},"#,
        r#""c": {"shape": [1, 1], "data": [1e400]},"#,
    ));
    assert!(
        matches!(&e, FileError::Syntax { line: 8, message, .. } if message.contains("out of range")),
        "{e:?}"
    );
    let e = err(&edited(
        r#""format": "fdcontrol-controller","#,
        r#""format": "fdcontrol-controller", "format": "x","#,
    ));
    assert!(
        e.to_string().contains("duplicate field") || matches!(e, FileError::Format { .. }),
        "{e}"
    );
}

#[test]
fn duplicate_provenance_keys_are_errors_at_every_depth() {
    for (from, to) in [
        (r#""gamma": 0.51,"#, r#""gamma": 0.51, "gamma": 0.6,"#),
        (
            r#""gamma": 0.51,"#,
            r#""gamma": 0.51, "nested": {"a": [1, {"b": 1, "b": 2}]},"#,
        ),
    ] {
        let e = err(&edited(from, to));
        assert!(e.to_string().contains("duplicate key"), "{e}");
    }
    let nested = edited(
        r#""gamma": 0.51,"#,
        r#""gamma": 0.51, "n": {"a": [1, {"b": null}]},"#,
    );
    let f = parse(&nested).unwrap();
    assert_eq!(f.provenance()["n"]["a"][1]["b"], Value::Null);
}

#[test]
fn inconsistent_content_is_named() {
    let e = err(&edited(
        r#""c_r": {"shape": [1, 1], "data": [1.0]},"#,
        r#""c_r": {"shape": [1, 1], "data": [1.0, 2.0]},"#,
    ));
    assert_eq!(invalid_path(&e), "continuous.c_r.data");
    assert!(e.to_string().contains("has 2 entries, expected"), "{e}");
    let e = err(&edited(
        r#""c_r": {"shape": [1, 1], "data": [1.0]},"#,
        r#""c_r": {"shape": [1, 2], "data": [1.0, 2.0]},"#,
    ));
    assert_eq!(invalid_path(&e), "continuous.c_r");
    let e = err(&edited(r#""dt": 0.001,"#, r#""dt": -0.001,"#));
    assert_eq!(invalid_path(&e), "discrete.dt");
    let e = err(&edited(
        r#""a": {"shape": [1, 1], "data": [-2.0]},"#,
        r#""a": {"shape": [4294967296, 4294967296], "data": [-2.0]},"#,
    ));
    assert_eq!(invalid_path(&e), "continuous.a.shape");
    let e = err(&edited(
        r#""y": [{"name": "y1", "unit": "m"}]"#,
        r#""y": []"#,
    ));
    assert_eq!(invalid_path(&e), "signals.y");
    let e = err(&edited(r#""name": "r1""#, r#""name": "y1""#));
    assert_eq!(invalid_path(&e), "signals.r[0].name");
    assert!(e.to_string().contains("used twice"), "{e}");
    let e = err(&edited(r#""name": "u1""#, r#""name": "u,1""#));
    assert_eq!(invalid_path(&e), "signals.u[0].name");
    let e = err(&edited(r#""name": "u1""#, r#""name": " u1""#));
    assert_eq!(invalid_path(&e), "signals.u[0].name");
    let e = err(&edited(r#""sigma": 0.01"#, r#""sigma": 0.0"#));
    assert_eq!(invalid_path(&e), "cusum[0].sigma");
    let e = err(&edited(r#""head_start": 0.0"#, r#""head_start": 8.0"#));
    assert_eq!(invalid_path(&e), "cusum[0].head_start");
    let e = err(&edited(
        r#""cusum": [{"mu0""#,
        r#""cusum": [{"mu0": 0.0, "sigma": 1.0, "k": 0.5, "h": 8.0, "reset": false,
                         "head_start": 0.0}, {"mu0""#,
    ));
    assert_eq!(invalid_path(&e), "cusum");
}

#[test]
fn forms_must_agree_and_one_must_exist() {
    let e = err(&edited(
        r#""a": {"shape": [1, 1], "data": [0.9980019986673331]},
        "b_u": {"shape": [1, 1], "data": [0.0]},
        "b_y": {"shape": [1, 1], "data": [0.0009990006663334665]},
        "c": {"shape": [1, 1], "data": [-0.5]},"#,
        r#""a": {"shape": [2, 2], "data": [0.5, 0, 0, 0.5]},
        "b_u": {"shape": [2, 1], "data": [0.0, 0.0]},
        "b_y": {"shape": [2, 1], "data": [1, 1]},
        "c": {"shape": [1, 2], "data": [-0.5, 0]},"#,
    )
    .replacen(
        r#""c_r": {"shape": [1, 1], "data": [1.0]},
        "d_ru": {"shape": [1, 1], "data": [0.0]},
        "d_ry": {"shape": [1, 1], "data": [0.25]}
      },
      "signals""#,
        r#""c_r": {"shape": [1, 2], "data": [1.0, 0]},
        "d_ru": {"shape": [1, 1], "data": [0.0]},
        "d_ry": {"shape": [1, 1], "data": [0.25]}
      },
      "signals""#,
        1,
    ));
    assert_eq!(invalid_path(&e), "discrete");
    assert!(e.to_string().contains("differ"), "{e}");
    let start = EXAMPLE.find(r#""continuous""#).unwrap();
    let end = EXAMPLE.find(r#""signals""#).unwrap();
    let neither = format!("{}{}", &EXAMPLE[..start], &EXAMPLE[end..]);
    assert_eq!(invalid_path(&err(&neither)), ".");
}

#[test]
fn runtime_prefers_a_matching_discrete_form() {
    let f = parse(EXAMPLE).unwrap();
    let (rt, source) = f
        .runtime(0.001 * (1.0 + 1e-12), Discretization::Zoh)
        .unwrap();
    assert_eq!(
        source,
        RuntimeSource::FileDiscrete {
            method: DiscreteOrigin::Discretized(Discretization::Zoh)
        }
    );
    assert_eq!(rt.a()[(0, 0)], 0.9980019986673331);
    let (rt, source) = f.runtime(0.002, Discretization::Rk4).unwrap();
    assert_eq!(
        source,
        RuntimeSource::Discretized {
            method: Discretization::Rk4
        }
    );
    // One RK4 step of x' = -2 x: 1 - 2h + (2h)^2/2 - (2h)^3/6 + (2h)^4/24.
    let z: f64 = -0.004;
    let want = 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
    assert!((rt.a()[(0, 0)] - want).abs() < 1e-15);
    assert_eq!(rt.dt(), 0.002);

    let start = EXAMPLE.find(r#""continuous""#).unwrap();
    let end = EXAMPLE.find(r#""discrete""#).unwrap();
    let only_discrete = parse(&format!("{}{}", &EXAMPLE[..start], &EXAMPLE[end..])).unwrap();
    assert!(only_discrete.continuous().is_none());
    assert!(only_discrete.runtime(0.001, Discretization::Zoh).is_ok());
    let e = only_discrete
        .runtime(0.002, Discretization::Zoh)
        .unwrap_err();
    assert_eq!(
        e,
        FileError::SampleTime {
            file_dt: 0.001,
            requested_dt: 0.002
        }
    );
    assert!(e.to_string().contains("0.001") && e.to_string().contains("0.002"));
}

#[test]
fn cusums_carry_each_channels_reset() {
    let f = parse(&edited(r#""reset": true"#, r#""reset": false"#)).unwrap();
    let c = f.cusums().unwrap();
    assert_eq!(c[0].after_alarm(), AfterAlarm::Continue);
    assert_eq!(c[0].channels()[0].sigma, 0.01);
    let start = EXAMPLE.find(r#""cusum""#).unwrap();
    let end = EXAMPLE.find(r#""provenance""#).unwrap();
    let null = format!("{}\"cusum\": null, {}", &EXAMPLE[..start], &EXAMPLE[end..]);
    let none = parse(&null).unwrap();
    assert!(none.cusum().is_none());
    assert!(none.cusums().unwrap().is_empty());
    let absent = parse(&format!("{}{}", &EXAMPLE[..start], &EXAMPLE[end..])).unwrap();
    assert_eq!(absent, none);
}

proptest! {
    #[test]
    fn parse_never_panics_on_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let _ = parse(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn parse_never_panics_on_a_mutated_file(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
        cut in any::<prop::sample::Index>(),
    ) {
        let mut bytes = EXAMPLE.as_bytes().to_vec();
        for (at, byte) in edits {
            let i = at.index(bytes.len());
            bytes[i] = byte;
        }
        let _ = parse(&String::from_utf8_lossy(&bytes));
        let keep = cut.index(EXAMPLE.len());
        let _ = parse(&String::from_utf8_lossy(&EXAMPLE.as_bytes()[..keep]));
    }

    #[test]
    fn parse_never_panics_on_json_shaped_text(
        pieces in proptest::collection::vec(prop::sample::select(vec![
            "{", "}", "[", "]", ",", ":", "\"format\"", "\"fdcontrol-controller\"",
            "\"version\"", "1", "\"continuous\"", "\"discrete\"", "\"a\"", "\"shape\"",
            "\"data\"", "[1, 1]", "[0, 0]", "[18446744073709551615, 2]", "-1e308", "1e999",
            "\"signals\"", "\"y\"", "\"cusum\"", "null", "true", "\"dt\"", "0",
        ]), 0..64),
    ) {
        let _ = parse(&pieces.concat());
    }
}

#[test]
fn a_discrete_design_has_its_discrete_form_only() {
    let start = EXAMPLE.find(r#""continuous""#).unwrap();
    let end = EXAMPLE.find(r#""discrete""#).unwrap();
    let designed = format!("{}{}", &EXAMPLE[..start], &EXAMPLE[end..]).replacen(
        r#""method": "zoh""#,
        r#""method": "discrete-design""#,
        1,
    );
    let f = parse(&designed).unwrap();
    let d = f.discrete().unwrap();
    assert_eq!(d.method(), DiscreteOrigin::DiscreteDesign);
    assert_eq!(d.method().name(), DISCRETE_DESIGN);
    let (_, source) = f.runtime(0.001, Discretization::Zoh).unwrap();
    assert_eq!(
        source,
        RuntimeSource::FileDiscrete {
            method: DiscreteOrigin::DiscreteDesign
        }
    );
    assert!(matches!(
        f.runtime(0.002, Discretization::Zoh),
        Err(FileError::SampleTime { .. })
    ));
    assert_eq!(
        ControllerFile::to_text(&f)
            .matches("discrete-design")
            .count(),
        1
    );
    // with a continuous form as well: a contradiction, refused at `continuous`
    let both = edited(r#""method": "zoh""#, r#""method": "discrete-design""#);
    assert_eq!(invalid_path(&err(&both)), "continuous");
    for name in DiscreteOrigin::NAMES {
        assert_eq!(DiscreteOrigin::from_name(name).unwrap().name(), name);
    }
    assert!(DiscreteOrigin::from_name("tustin").is_none());
}
