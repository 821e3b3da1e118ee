//! Property test: the binary never panics on an arbitrary sensor file (it exits 0 or 2 with
//! one `error: ` line). The reader's own property tests are unit tests (`src/input/props.rs`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use proptest::prelude::*;

/// CSV-like text from pieces likely to meet the reader's edge cases.
fn csv_like() -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(
        prop::sample::select(vec![
            "t", "y1", "y2", "time", ",", "\n", "\r\n", "\"", "\"\"", " ", "1", "-2.5e-3", "NaN",
            "inf", "1e999", "x", "\u{feff}", "0.01", "", "\t",
        ]),
        0..80,
    )
    .prop_map(|pieces| pieces.concat().into_bytes())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn the_binary_never_panics_on_an_arbitrary_sensor_file(bytes in csv_like()) {
        let dir = tempfile::tempdir().unwrap();
        let controller = common::write(dir.path(), "c.json", &common::small_controller(true));
        for policy in ["error", "skip", "hold"] {
            let mut input = b"t,y1,y2\n".to_vec();
            input.extend_from_slice(&bytes);
            let r = common::run(
                &["--controller", &controller, "--input", "-", "--on-bad-row", policy,
                  "--irregular", "nominal", "--dt", "0.01"],
                &input,
            );
            prop_assert!(r.code == 0 || r.code == 2, "status {}: {}", r.code, r.stderr);
            prop_assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
            if r.code == 2 {
                r.error_line();
            }
            prop_assert!(r.stdout.is_empty() || r.stdout.ends_with('\n'));
        }
    }
}
