//! Fuzzes policy checkpoint files through `SkilPolicy::load` (metadata, configuration and
//! normaliser checks, the EMA network and its weights). Seeds: `seeds/checkpoint/`.
#![no_main]

use std::path::PathBuf;
use std::sync::LazyLock;

use libfuzzer_sys::fuzz_target;
use skil_tests::fuzz::readers;

static PATH: LazyLock<PathBuf> = LazyLock::new(|| {
    std::env::temp_dir().join(format!(
        "skil-fuzz-checkpoint-{}.safetensors",
        std::process::id()
    ))
});

fuzz_target!(|data: &[u8]| {
    std::fs::write(&*PATH, data).expect("temp folder is writable");
    readers::checkpoint(&PATH);
});
