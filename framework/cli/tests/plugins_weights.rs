//! `skil plugins --load` and `skil weights` messages, run as a user would.

mod common;

use common::{skil, skil_env, stderr, stdout, text};

/// Runs `skil plugins --load LIB` and returns its stderr, checking it fails and names `lib`.
fn load_error(lib: &str) -> String {
    let out = skil(&["plugins", "--load", lib]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let err = stderr(&out);
    assert!(err.contains(lib), "names the library: {err}");
    assert!(err.contains("cannot open the library"), "{err}");
    err
}

#[test]
fn plugins_load_gives_the_loaders_reason() {
    // A bare name is the file in the working directory, which does not exist.
    let err = load_error("missing.so");
    assert!(err.contains("No such file or directory"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("libempty.so");
    std::fs::write(&empty, b"").unwrap();
    let err = load_error(&empty.display().to_string());
    assert!(err.contains("empty (0 bytes)"), "{err}");

    let text_file = dir.path().join("libtext.so");
    std::fs::write(
        &text_file,
        "this is a text file, not a library\n".repeat(30),
    )
    .unwrap();
    let err = load_error(&text_file.display().to_string());
    if cfg!(target_os = "linux") {
        assert!(err.contains("invalid ELF header"), "{err}");
    }
    // More than libloading's bare "dlopen failed".
    assert!(!err.trim_end().ends_with("dlopen failed"), "{err}");
}

/// A cache folder holding `dinov2-small` with the sha256 of `recorded` beside it.
fn cache_with(dir: &std::path::Path, contents: &[u8], recorded: &[u8]) {
    std::fs::write(dir.join("dinov2-small.safetensors"), contents).unwrap();
    std::fs::write(
        dir.join("dinov2-small.safetensors.sha256"),
        format!("{}  dinov2-small.safetensors\n", sha256sum(recorded)),
    )
    .unwrap();
}

/// sha256 by the system's `sha256sum`, so the test does not trust the code it checks.
fn sha256sum(bytes: &[u8]) -> String {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let mut child = Command::new("sha256sum")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("sha256sum runs");
    child.stdin.take().unwrap().write_all(bytes).unwrap();
    let out = child.wait_with_output().unwrap();
    String::from_utf8(out.stdout).unwrap()[..64].to_string()
}

#[test]
fn weights_list_hashes_each_file() {
    let dir = tempfile::tempdir().unwrap();
    let home = dir.path().display().to_string();
    cache_with(dir.path(), b"weights", b"weights");
    let out = skil_env(&["weights", "list"], &[("SKIL_HOME", &home)]);
    assert!(out.status.success(), "{}", text(&out));
    let line = stdout(&out)
        .lines()
        .find(|l| l.contains("dinov2-small") && l.contains("MiB"))
        .unwrap_or_default()
        .to_string();
    assert!(line.contains("  ok"), "{}", text(&out));

    // The blobs behind the names: the name's own, and one no name records.
    let blobs = dir.path().join("blobs/sha256");
    std::fs::create_dir_all(&blobs).unwrap();
    std::fs::write(
        blobs.join(format!("{}.safetensors", sha256sum(b"weights"))),
        b"weights",
    )
    .unwrap();
    std::fs::write(
        blobs.join(format!("{}.safetensors", sha256sum(b"older"))),
        b"older",
    )
    .unwrap();
    let out = skil_env(&["weights", "list"], &[("SKIL_HOME", &home)]);
    assert!(out.status.success(), "{}", text(&out));
    let listing = stdout(&out);
    assert!(listing.contains("2 file(s)"), "{listing}");
    assert!(
        listing.contains(&format!("sha256:{}  dinov2-small", sha256sum(b"weights"))),
        "{listing}"
    );
    assert!(
        listing.contains(&format!("sha256:{}  no name", sha256sum(b"older"))),
        "{listing}"
    );
    std::fs::remove_dir_all(dir.path().join("blobs")).unwrap();

    // Same size, one byte different: the recorded hash no longer holds.
    cache_with(dir.path(), b"weightS", b"weights");
    let out = skil_env(&["weights", "list"], &[("SKIL_HOME", &home)]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(stdout(&out).contains("MISMATCH"), "{}", text(&out));
    assert!(
        stdout(&out).contains(&sha256sum(b"weightS")),
        "{}",
        text(&out)
    );
    assert!(stderr(&out).contains("dinov2-small"), "{}", text(&out));

    // Without hashing, nothing is claimed.
    let out = skil_env(&["weights", "list", "--no-verify"], &[("SKIL_HOME", &home)]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(stdout(&out).contains("unverified"), "{}", text(&out));
    assert!(!stdout(&out).contains("MISMATCH"), "{}", text(&out));
}

#[cfg(unix)]
#[test]
fn an_uncreatable_skil_home_is_named_with_the_os_error_once() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("plain-file");
    std::fs::write(&file, b"").unwrap();
    let under_file = file.join("cache").display().to_string();
    let mut cases = vec![(under_file, "Not a directory")];
    if cfg!(target_os = "linux") {
        cases.push((
            "/proc/skil-no-such-home".into(),
            "No such file or directory",
        ));
    }
    for (home, os_error) in cases {
        let out = skil_env(
            &["weights", "fetch", "dinov2-small"],
            &[("SKIL_HOME", &home)],
        );
        assert_eq!(out.status.code(), Some(1), "{}", text(&out));
        let err = stderr(&out);
        let error_line = err
            .lines()
            .find(|l| l.starts_with("error:"))
            .unwrap_or_default();
        assert!(
            error_line.contains("cannot create the weights cache folder")
                && error_line.contains(&home),
            "{err}"
        );
        assert_eq!(error_line.matches(os_error).count(), 1, "{err}");
    }
}
