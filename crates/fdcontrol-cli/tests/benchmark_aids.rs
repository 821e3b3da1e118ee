//! The benchmark aid `--parse-only` reads and parses every row and replays none: the header
//! alone is written, the summary counts the rows read; the bad-row policy is not applied,
//! but a cut last line is still an error.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::{run, small_controller, write};

#[test]
fn parse_only_reads_every_row_and_replays_none() {
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &small_controller(true));
    let rows: String = (0..50)
        .map(|i| format!("{},{},1\n", i as f64 * 0.01, i % 3))
        .collect();
    let input = format!("t,y1,y2\n{rows}");
    let r = run(&["-c", &ctl, "-i", "-", "--parse-only"], input.as_bytes());
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(r.stdout, "t,u1,r1,gpos_r1,gneg_r1,alarm\n");
    assert!(
        r.stderr.contains("--parse-only: 50 rows read"),
        "{}",
        r.stderr
    );
    let bad = format!("t,y1,y2\n{rows}0.5,x,1\n");
    let r = run(&["-c", &ctl, "-i", "-", "--parse-only"], bad.as_bytes());
    assert_eq!(
        r.code, 0,
        "a bad row is read and counted, not replayed: {}",
        r.stderr
    );
    let cut = format!("t,y1,y2\n{rows}0.5,1,");
    let r = run(&["-c", &ctl, "-i", "-", "--parse-only"], cut.as_bytes());
    assert_eq!(r.code, 2, "a cut last line is an error: {}", r.stderr);
}
