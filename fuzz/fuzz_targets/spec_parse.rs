//! Fuzzes the task-spec front end: parse, merge, deserialize, locate errors, semantic checks and
//! plugin lookups. Any panic is a bug; errors are expected.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use skil_core::plugin::Registry;
use skil_core::spec::TaskSpec;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // `extends` in fuzz input resolves relative to this (empty) folder, so reads stay local.
    let path = Path::new("/tmp/skil-fuzz/spec.toml");
    match TaskSpec::parse_str(text, path) {
        Ok(spec) => {
            let _ = spec.check_plugins(&Registry::new());
            let _ = spec.camera_model();
        }
        Err(errors) => {
            // Rendering every error exercises the line/column and key-path code.
            let _ = errors.to_string();
        }
    }
});
