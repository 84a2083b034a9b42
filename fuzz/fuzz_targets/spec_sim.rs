//! Fuzzes a task spec through everything `validate` and `collect` read before the first episode:
//! parse with `extends` resolved in the repository's `tasks/real/`, plugin checks, the camera,
//! then the simulator and its robot built from the spec's sections. Seeds: `../tasks/*/`.
#![no_main]

use std::path::Path;
use std::sync::LazyLock;

use libfuzzer_sys::fuzz_target;
use skil_core::plugin::Registry;
use skil_tests::fuzz::readers;

static REGISTRY: LazyLock<Registry> = LazyLock::new(readers::registry);

fuzz_target!(|data: &[u8]| {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tasks/real/fuzz.toml"
    ));
    readers::spec(data, path, &REGISTRY);
});
