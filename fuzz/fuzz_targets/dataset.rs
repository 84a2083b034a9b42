//! Fuzzes the dataset reader. The first byte picks the file the rest replaces in a tiny
//! two-episode dataset: 0 `meta.json`, 1 or 2 an episode file (its hash in `meta.json` updated,
//! so the decoder behind the hash check sees it). Seeds: `seeds/dataset/`.
#![no_main]

use std::path::PathBuf;
use std::sync::LazyLock;

use libfuzzer_sys::fuzz_target;
use skil_tests::fuzz::{readers, seeds};

type Files = (Vec<u8>, Vec<(String, Vec<u8>)>);
static SEED: LazyLock<Files> = LazyLock::new(seeds::tiny_dataset);
static DIR: LazyLock<PathBuf> = LazyLock::new(|| {
    let dir = std::env::temp_dir().join(format!("skil-fuzz-dataset-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp folder");
    dir
});

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let (meta, episodes) = &*SEED;
    let mut files = episodes.clone();
    let meta = match mode % 3 {
        0 => rest.to_vec(),
        k => {
            files[usize::from(k) - 1].1 = rest.to_vec();
            readers::with_episode_hashes(meta, &files).expect("seed meta.json is JSON")
        }
    };
    readers::write_dataset(&DIR, &meta, &files);
    readers::dataset(&DIR);
});
