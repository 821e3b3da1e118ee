//! The `schedule` of format version 2: the example of `docs/controller-format.md` read and
//! written back bit-exactly, and every refusal at its JSON path.

use fdcontrol_core::Discretization;
use serde_json::{Value, json};

use crate::{ControllerFile, DiscreteOrigin, FileError, parse};

/// One 1x1 form of eq. (4) with state gain `a` and measurement gain `b_y`.
fn form(a: f64, b_y: f64) -> Value {
    let m = |v: f64| json!({"shape": [1, 1], "data": [v]});
    json!({
        "a": m(a), "b_u": m(0.0), "b_y": m(b_y), "c": m(-0.5), "d": m(0.0),
        "c_r": m(1.0), "d_ru": m(0.0), "d_ry": m(0.25)
    })
}

/// The scheduled example of `docs/controller-format.md` as a JSON value.
fn example() -> Value {
    json!({
        "format": "fdcontrol-controller",
        "version": 2,
        "schedule": {
            "parameter": "load",
            "signal": "load_measured",
            "unit": "1",
            "breakpoints": [0.0, 0.2, 0.4],
            "dt": 0.001,
            "method": "discrete-design",
            "discrete": [form(0.99, 0.001), form(0.98, 0.002), form(0.97, 0.0025)]
        },
        "signals": {
            "y": [{"name": "y1", "unit": "m"}],
            "u": [{"name": "u1", "unit": "N"}],
            "r": [{"name": "r1", "unit": "m"}]
        },
        "cusum": null
    })
}

fn text(v: &Value) -> String {
    serde_json::to_string_pretty(v).unwrap()
}

/// The example with `edit` applied to its JSON value.
fn edited(edit: impl FnOnce(&mut Value)) -> String {
    let mut v = example();
    edit(&mut v);
    text(&v)
}

fn refusal(text: &str) -> (String, String) {
    match parse(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(FileError::Invalid { path, message } | FileError::Field { path, message, .. }) => {
            (path, message)
        }
        Err(other) => panic!("not a field error: {other:?}"),
    }
}

#[test]
fn the_example_reads_and_writes_back_bit_exactly() {
    let f = parse(&text(&example())).unwrap();
    assert_eq!(f.version(), 2);
    assert_eq!((f.n(), f.nu(), f.ny(), f.nr()), (1, 1, 1, 1));
    assert!(f.continuous().is_none() && f.discrete().is_none());
    let s = f.schedule().unwrap();
    assert_eq!(
        (s.parameter(), s.signal(), s.unit()),
        ("load", "load_measured", "1")
    );
    assert_eq!(s.method(), DiscreteOrigin::DiscreteDesign);
    assert_eq!(s.dt(), 0.001);
    let k = s.controller();
    assert_eq!(k.breakpoints(), &[0.0, 0.2, 0.4]);
    assert_eq!(k.controllers()[2].b_y()[(0, 0)], 0.0025);
    let written = f.to_text();
    assert!(written.starts_with("{\n  \"format\": \"fdcontrol-controller\",\n  \"version\": 2,\n  \"schedule\": {\n    \"parameter\": \"load\",\n"));
    assert!(written.contains("    \"breakpoints\": [0.0, 0.2, 0.4],\n    \"dt\": 0.001,\n"));
    let again = parse(&written).unwrap();
    assert_eq!(again, f);
    assert_eq!(again.to_text(), written);
    // The documentation's example is this file.
    let doc = include_str!("../../../../docs/controller-format.md");
    let start = doc
        .find("```json\n{\n  \"format\": \"fdcontrol-controller\",\n  \"version\": 2")
        .unwrap();
    let block = &doc[start + 8..];
    let block = &block[..block.find("```").unwrap()];
    assert_eq!(parse(block).unwrap(), f);
}

#[test]
fn the_runtime_is_the_schedule_at_its_own_sample_time_only() {
    let f = parse(&text(&example())).unwrap();
    let s = f.schedule().unwrap();
    assert_eq!(
        s.runtime(0.001 * (1.0 + 1e-12))
            .unwrap()
            .breakpoints()
            .len(),
        3
    );
    assert!(matches!(
        s.runtime(0.002),
        Err(FileError::SampleTime {
            file_dt: 0.001,
            requested_dt: 0.002
        })
    ));
    let e = f.runtime(0.001, Discretization::Zoh).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("`schedule`: the controller is scheduled"),
        "{e}"
    );
}

#[test]
fn a_schedule_needs_version_2_and_is_the_only_form() {
    let (path, message) = refusal(&edited(|v| v["version"] = json!(1)));
    assert_eq!(path, "schedule");
    assert_eq!(
        message,
        "a scheduled controller needs format version 2; the file says version 1"
    );
    let (path, message) = refusal(&edited(|v| {
        v["discrete"] = json!({"dt": 0.001, "method": "discrete-design"});
        for (k, m) in form(0.5, 1.0).as_object().unwrap() {
            v["discrete"][k] = m.clone();
        }
    }));
    assert_eq!(path, "discrete");
    assert!(
        message.contains("in `schedule.discrete` only: remove `discrete`"),
        "{message}"
    );
    // A version-2 file without a schedule is read, and written as version 1 (the lowest
    // version that holds it).
    let plain = edited(|v| {
        let o = v.as_object_mut().unwrap();
        o.remove("schedule");
        o.insert("continuous".into(), form(-2.0, 1.0));
    });
    let f = parse(&plain).unwrap();
    assert_eq!(f.version(), 1);
    assert!(f.to_text().contains("\"version\": 1,"));
}

/// An edit of the example.
type Edit = Box<dyn Fn(&mut Value)>;

#[test]
fn bad_schedules_are_refused_at_their_json_path() {
    let cases: Vec<(Edit, &str, &str)> = vec![
        (
            Box::new(|v| v["schedule"]["breakpoints"] = json!([0.0, 0.3, 0.3])),
            "schedule.breakpoints[2]",
            "is 0.3, not greater than breakpoints[1] = 0.3 (breakpoints increase strictly)",
        ),
        (
            Box::new(|v| v["schedule"]["breakpoints"] = json!([0.5, 0.2, 0.4])),
            "schedule.breakpoints[1]",
            "is 0.2, not greater than breakpoints[0] = 0.5",
        ),
        (
            Box::new(|v| v["schedule"]["breakpoints"] = json!([0.0, 0.2])),
            "schedule.discrete",
            "has 3 forms, expected one per breakpoint (2 breakpoints)",
        ),
        (
            Box::new(|v| {
                v["schedule"]["breakpoints"] = json!([]);
                v["schedule"]["discrete"] = json!([]);
            }),
            "schedule.breakpoints",
            "is empty: a schedule needs at least one breakpoint",
        ),
        (
            Box::new(|v| {
                v["schedule"]["discrete"][1]["c_r"] = json!({"shape": [2, 1], "data": [1.0, 2.0]});
                v["schedule"]["discrete"][1]["d_ru"] = json!({"shape": [2, 1], "data": [0.0, 0.0]});
                v["schedule"]["discrete"][1]["d_ry"] = json!({"shape": [2, 1], "data": [0.0, 0.0]});
            }),
            "schedule.discrete[1]",
            "dimensions (n, nu, ny, nr) = (1, 1, 1, 2) differ from those of `schedule.discrete[0]`, (1, 1, 1, 1)",
        ),
        (
            Box::new(|v| {
                v["schedule"]["discrete"][2]["b_y"] = json!({"shape": [1, 2], "data": [1.0, 2.0]})
            }),
            "schedule.discrete[2].d",
            "has shape 1x1, expected 1x2 (nu x ny)",
        ),
        (
            Box::new(|v| v["schedule"]["discrete"][0]["a"]["data"] = json!([])),
            "schedule.discrete[0].a.data",
            "has 0 entries, expected rows x cols = 1 x 1 = 1 from `shape`",
        ),
        (
            Box::new(|v| v["schedule"]["dt"] = json!(0.0)),
            "schedule.dt",
            "is invalid",
        ),
        (
            Box::new(|v| v["schedule"]["signal"] = json!("load, measured")),
            "schedule.signal",
            "\"load, measured\" contains a comma or a double quote",
        ),
        (
            Box::new(|v| v["schedule"]["signal"] = json!("u1")),
            "schedule.signal",
            "\"u1\" is the name of a control, an output of the controller",
        ),
        (
            Box::new(|v| v["schedule"]["signal"] = json!("r1")),
            "schedule.signal",
            "is the name of a residual",
        ),
        (
            Box::new(|v| v["schedule"]["parameter"] = json!("")),
            "schedule.parameter",
            "\"\" is empty",
        ),
        (
            Box::new(|v| v["schedule"]["unit"] = json!("k\u{7}g")),
            "schedule.unit",
            "contains a control character",
        ),
        (
            Box::new(|v| v["schedule"]["method"] = json!("tustin")),
            "schedule.method",
            "unknown variant `tustin`",
        ),
        (
            Box::new(|v| v["schedule"]["breakpoint"] = json!([0.0])),
            "schedule.breakpoint",
            "unknown field `breakpoint`",
        ),
        (
            Box::new(|v| {
                v["schedule"].as_object_mut().unwrap().remove("unit");
            }),
            "schedule",
            "missing field `unit`",
        ),
    ];
    for (edit, want_path, want) in cases {
        let (path, message) = refusal(&edited(edit));
        assert_eq!(path, want_path, "{message}");
        assert!(message.contains(want), "{path}: {message}");
    }
    // Finite forms whose difference overflows a double.
    let t = edited(|v| {
        v["schedule"]["discrete"][0]["d_ry"]["data"] = json!([-1.5e308]);
        v["schedule"]["discrete"][1]["d_ry"]["data"] = json!([1.5e308]);
    });
    let (path, message) = refusal(&t);
    assert_eq!(path, "schedule.discrete[1]");
    assert!(message.contains("non-finite entry inf"), "{message}");
    // A number too large for a double is refused where it stands (its line and column).
    let t = text(&example()).replacen("0.99", "1e400", 1);
    let line = t.lines().position(|l| l.contains("1e400")).unwrap() + 1;
    let e = parse(&t).unwrap_err();
    assert!(
        matches!(&e, FileError::Syntax { line: l, .. } if *l == line),
        "{e}"
    );
}

#[test]
fn a_one_breakpoint_schedule_and_a_signal_that_is_a_measurement_are_valid() {
    let f = parse(&edited(|v| {
        v["schedule"]["breakpoints"] = json!([1.5]);
        v["schedule"]["discrete"] = json!([form(0.5, 1.0)]);
        v["schedule"]["signal"] = json!("y1");
    }))
    .unwrap();
    let s: &crate::Schedule = f.schedule().unwrap();
    assert_eq!(
        (s.signal(), s.controller().breakpoints()),
        ("y1", &[1.5][..])
    );
    let again: ControllerFile = parse(&f.to_text()).unwrap();
    assert_eq!(again, f);
}
