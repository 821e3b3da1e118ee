//! The reader's corpus (`tests/corpus/`, described in its README): files the reader must
//! accept (`accept/`, each read back bit-exactly after a write) and files it must refuse
//! (`refuse/`: the cases where the readers once disagreed, limits, malformations), replayed
//! on every `cargo test`, and mutated by a property test that the reader survives.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

use fdcontrol_file::{FileError, parse, parse_bytes};
use proptest::prelude::*;

fn corpus(kind: &str) -> Vec<(String, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/corpus")
        .join(kind);
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect();
    files.sort();
    assert!(files.len() >= 5, "the corpus {dir:?} is missing");
    files
}

#[test]
fn every_accepted_file_is_read_and_written_back_bit_exactly() {
    for (name, bytes) in corpus("accept") {
        let file = parse_bytes(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        let text = file.to_text();
        assert_eq!(parse(&text).unwrap(), file, "{name}");
        assert_eq!(parse(&text).unwrap().to_text(), text, "{name}");
    }
}

#[test]
fn every_refused_file_is_an_error_naming_where() {
    for (name, bytes) in corpus("refuse") {
        let err = match parse_bytes(&bytes) {
            Ok(_) => panic!("{name} was accepted"),
            Err(e) => e,
        };
        let message = err.to_string();
        let names_where = match &err {
            FileError::Syntax { line, .. } | FileError::Field { line, .. } => *line >= 1,
            FileError::Invalid { path, .. } => !path.is_empty(),
            FileError::NotUtf8 { .. }
            | FileError::TooLarge { .. }
            | FileError::Format { .. }
            | FileError::Version { .. } => true,
            FileError::SampleTime { .. } => false,
            other => panic!("{name}: a kind of error this test does not know: {other:?}"),
        };
        assert!(names_where, "{name}: {message}");
        assert!(!message.contains('\n'), "{name}: {message}");
    }
}

#[test]
fn the_issue_cases_get_the_verdicts_of_one_reader() {
    let refused = corpus("refuse");
    let message = |name: &str| {
        let (_, bytes) = refused.iter().find(|(n, _)| n == name).unwrap();
        parse_bytes(bytes).unwrap_err().to_string()
    };
    assert!(message("integer_400_digits.json").ends_with("number out of range"));
    assert!(message("nesting_1000_deep.json").ends_with("recursion limit exceeded"));
    assert!(message("provenance_127_levels.json").ends_with("recursion limit exceeded"));
    assert!(message("provenance_1e400.json").ends_with("number out of range"));
    let (_, not_utf8) = refused.iter().find(|(n, _)| n == "not_utf8.json").unwrap();
    let offset = not_utf8.iter().position(|&b| b == 0xff).unwrap();
    assert_eq!(
        message("not_utf8.json"),
        format!("not UTF-8 text (invalid byte at offset {offset})")
    );
    assert!(
        message("no_measurements.json").contains("ny >= 1"),
        "{}",
        message("no_measurements.json")
    );
}

#[test]
fn a_file_over_the_size_budget_is_refused_before_it_is_read_as_text() {
    let mut bytes = corpus("accept").remove(0).1;
    bytes.resize(fdcontrol_file::MAX_FILE_BYTES + 1, b' ');
    assert_eq!(
        parse_bytes(&bytes).unwrap_err(),
        FileError::TooLarge {
            limit: fdcontrol_file::MAX_FILE_BYTES
        }
    );
    bytes.truncate(fdcontrol_file::MAX_FILE_BYTES);
    assert!(parse_bytes(&bytes).is_ok(), "trailing blanks are JSON");
}

/// A mutation of a corpus file: bytes replaced, a span deleted or repeated, a number or
/// token spliced in, or the end cut.
#[derive(Debug, Clone)]
enum Mutation {
    Replace(prop::sample::Index, u8),
    Delete(prop::sample::Index, usize),
    Repeat(prop::sample::Index, usize),
    Insert(prop::sample::Index, &'static str),
    Cut(prop::sample::Index),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let token = prop::sample::select(vec![
        "1e400",
        "-0",
        "18446744073709551616",
        "[[[[",
        "]]",
        "{}",
        "null",
        "\"",
        "\\u0000",
        ",",
        "\"a\": 1,",
        "NaN",
        "9999999999999999999999",
        "\u{feff}",
        "\"shape\": [0, 0]",
    ]);
    prop_oneof![
        (any::<prop::sample::Index>(), any::<u8>()).prop_map(|(i, b)| Mutation::Replace(i, b)),
        (any::<prop::sample::Index>(), 1usize..40).prop_map(|(i, n)| Mutation::Delete(i, n)),
        (any::<prop::sample::Index>(), 1usize..80).prop_map(|(i, n)| Mutation::Repeat(i, n)),
        (any::<prop::sample::Index>(), token).prop_map(|(i, t)| Mutation::Insert(i, t)),
        any::<prop::sample::Index>().prop_map(Mutation::Cut),
    ]
}

fn apply(bytes: &mut Vec<u8>, m: &Mutation) {
    let at = |i: &prop::sample::Index, len: usize| i.index(len.max(1)).min(len);
    match m {
        Mutation::Replace(i, b) if !bytes.is_empty() => {
            let k = i.index(bytes.len());
            bytes[k] = *b;
        }
        Mutation::Replace(..) => {}
        Mutation::Delete(i, n) => {
            let k = at(i, bytes.len());
            let end = (k + n).min(bytes.len());
            bytes.drain(k..end);
        }
        Mutation::Repeat(i, n) => {
            let k = at(i, bytes.len());
            let end = (k + n).min(bytes.len());
            let span = bytes[k..end].to_vec();
            bytes.splice(k..k, span);
        }
        Mutation::Insert(i, t) => {
            let k = at(i, bytes.len());
            bytes.splice(k..k, t.bytes());
        }
        Mutation::Cut(i) => {
            let k = at(i, bytes.len());
            bytes.truncate(k);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// The reader survives any mutation of any corpus file, and whatever it accepts it
    /// writes back to a file that reads back equal.
    #[test]
    fn mutated_corpus_files_are_read_or_refused_never_worse(
        pick in any::<prop::sample::Index>(),
        mutations in proptest::collection::vec(mutation(), 1..6),
    ) {
        let mut all = corpus("accept");
        all.extend(corpus("refuse"));
        let (_, mut bytes) = all.swap_remove(pick.index(all.len()));
        for m in &mutations {
            apply(&mut bytes, m);
        }
        if let Ok(file) = parse_bytes(&bytes) {
            let text = file.to_text();
            prop_assert_eq!(parse(&text).unwrap(), file);
        }
    }
}
