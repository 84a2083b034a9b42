//! Tests of opening libraries from files: what `Library::open` says about files that are not
//! plugin libraries.

use std::path::Path;

use super::*;

/// The reason `Library::open` gives for `path`, checking it names the path once.
fn open_reason(path: &Path) -> String {
    let err = Library::open(path).unwrap_err();
    assert!(matches!(err, LoadError::Open { .. }), "{err:?}");
    assert_eq!(err.path(), path);
    let text = err.to_string();
    assert_eq!(
        text.matches(&path.display().to_string()).count(),
        1,
        "the path once: {text}"
    );
    assert!(text.contains("cannot open the library: "), "{text}");
    err.reason()
}

#[test]
fn a_missing_file_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let reason = open_reason(&dir.path().join("missing.so"));
    assert!(reason.contains("No such file or directory"), "{reason}");
}

#[test]
fn an_empty_file_or_a_folder_says_what_it_is() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.so");
    std::fs::write(&empty, b"").unwrap();
    let reason = open_reason(&empty);
    assert!(reason.contains("empty (0 bytes)"), "{reason}");
    let reason = open_reason(dir.path());
    assert!(reason.contains("folder"), "{reason}");
}

#[cfg(target_os = "linux")]
#[test]
fn a_file_that_is_not_a_library_gives_the_loaders_reason() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("text.so");
    std::fs::write(&text, "not an ELF file, just text\n".repeat(40)).unwrap();
    let reason = open_reason(&text);
    assert!(reason.contains("invalid ELF header"), "{reason}");
    // A few bytes are "too short" for the loader, which says so.
    let short = dir.path().join("short.so");
    std::fs::write(&short, b"\x7fELF").unwrap();
    let reason = open_reason(&short);
    assert!(reason.contains("too short"), "{reason}");
}
