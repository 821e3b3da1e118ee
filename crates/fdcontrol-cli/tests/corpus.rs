//! The sensor-CSV corpus (`tests/corpus/`): inputs that met the reader's edge cases, each
//! replayed through the binary on every `cargo test`. `ok_*` files replay (status 0) under
//! every `--on-bad-row` policy; `bad_*` files are refused (status 2, one `error: ` line)
//! under `--on-bad-row error`, and under skip and hold end with 0 or 2, never worse; the
//! output is always whole rows.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::path::PathBuf;

use common::{Table, run, small_controller, write};

fn corpus() -> Vec<(String, PathBuf)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let mut files: Vec<(String, PathBuf)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), p))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "the corpus {dir:?} is missing");
    files
}

#[test]
fn every_corpus_file_gets_its_verdict_under_every_policy() {
    let dir = tempfile::tempdir().unwrap();
    let ctl = write(dir.path(), "ctl.json", &small_controller(true));
    for (name, path) in corpus() {
        let ok = name.starts_with("ok_");
        assert!(ok || name.starts_with("bad_"), "{name}: ok_ or bad_?");
        for policy in ["error", "skip", "hold"] {
            let args = [
                "-c",
                &ctl,
                "-i",
                path.to_str().unwrap(),
                "-q",
                "--on-bad-row",
                policy,
            ];
            let r = run(&args, b"");
            assert!(!r.stderr.contains("panicked"), "{name}: {}", r.stderr);
            match (ok, policy) {
                (true, _) => assert_eq!(r.code, 0, "{name} {policy}: {}", r.stderr),
                (false, "error") => {
                    assert_eq!(r.code, 2, "{name} {policy}: {}", r.stderr);
                    r.error_line();
                }
                (false, _) => assert!(r.code == 0 || r.code == 2, "{name}: {}", r.stderr),
            }
            if !r.stdout.is_empty() {
                assert!(r.stdout.ends_with('\n'), "{name}: {:?}", r.stdout);
                Table::parse(&r.stdout);
            }
        }
    }
}
