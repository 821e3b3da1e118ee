//! Property tests of the reader: it never panics on arbitrary bytes, every NaN it returns is
//! a reported problem, and unquoted records split exactly.

use proptest::prelude::*;

use crate::input::{Extra, Row, SensorReader};
use crate::records::{Next, Records};

/// Reads everything `bytes` holds, with `y2` as a measurement and as an extra column;
/// checks the invariants of what comes out.
fn read_all(bytes: &[u8]) {
    read_with(bytes, &["y1", "y2"], &[]);
    let extra = Extra {
        name: "y2",
        what: "the parameter",
    };
    read_with(bytes, &["y1"], &[extra]);
}

fn read_with(bytes: &[u8], y: &[&str], extra: &[Extra<'_>]) {
    let Ok(mut reader) = SensorReader::new(bytes, "fuzz.csv", None, y, extra, &[]) else {
        return;
    };
    let mut row = Row::default();
    let mut last_line = 1;
    while let Ok(true) = reader.read(&mut row) {
        assert!(row.line > last_line, "lines increase");
        last_line = row.line;
        assert_eq!((row.y.len(), row.extra.len()), (y.len(), extra.len()));
        assert!(row.byte_end <= bytes.len() as u64);
        let values = row.y.iter().chain(&row.extra);
        let bad = row.t.is_nan() || values.into_iter().any(|v| v.is_nan());
        assert_eq!(
            bad,
            row.problem.is_some(),
            "a NaN is exactly a reported problem"
        );
        if let Some(p) = &row.problem {
            assert!(
                reader
                    .failure(row.line, p, false)
                    .to_string()
                    .starts_with("fuzz.csv line ")
            );
        }
    }
}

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
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn the_reader_never_panics_on_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        read_all(&bytes);
        let mut with_header = b"t,y1,y2\n".to_vec();
        with_header.extend_from_slice(&bytes);
        read_all(&with_header);
    }

    #[test]
    fn the_reader_never_panics_on_csv_like_text(bytes in csv_like()) {
        let mut with_header = b"t,y1,y2\n".to_vec();
        with_header.extend_from_slice(&bytes);
        read_all(&with_header);
        read_all(&bytes);
    }

    #[test]
    fn records_split_unquoted_lines_exactly(
        cells in proptest::collection::vec(proptest::collection::vec("[a-z0-9. ]{0,6}", 1..5), 1..8)
    ) {
        let text: String = cells.iter().map(|r| r.join(",") + "\n").collect();
        let mut records = Records::new(text.as_bytes());
        for (i, row) in cells.iter().enumerate() {
            if row.iter().all(|c| c.trim().is_empty()) && row.len() == 1 {
                continue;
            }
            let next = records.next_record().unwrap();
            prop_assert_eq!(next, Next::Record { line: i as u64 + 1 });
            prop_assert_eq!(records.field_count(), row.len());
            for (j, cell) in row.iter().enumerate() {
                prop_assert_eq!(records.field(j), cell.as_bytes());
            }
        }
        prop_assert_eq!(records.next_record().unwrap(), Next::End);
    }
}
