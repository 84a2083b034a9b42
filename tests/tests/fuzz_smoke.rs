//! Seeded mutation fuzzing of every reader of user files, bounded to about a minute: the task
//! specs of `tasks/` (with the simulator built from their sections), the in-tree URDFs, a tiny
//! dataset and a tiny checkpoint, each mutated and fed to the real readers. Errors are fine; a
//! panic fails the test, naming the reader and case, with the input saved for reproduction.
//!
//! `SKIL_FUZZ_SCALE=N` runs N times as many cases (and allows N times the time). The cargo-fuzz
//! targets in `fuzz/` drive the same readers for long runs.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use skil_tests::fuzz::mutate::{JSON_TOKENS, Mutator, TOML_TOKENS, URDF_TOKENS};
use skil_tests::fuzz::{readers, seeds};

/// Cases and seconds per reader times `SKIL_FUZZ_SCALE`.
fn scale() -> u64 {
    std::env::var("SKIL_FUZZ_SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .filter(|&s| s >= 1)
        .unwrap_or(1)
}

/// Runs `cases` cases of `reader` (each gets its case number to seed its mutations) until the
/// time cap; collects panics with the saved input.
struct Campaign {
    name: &'static str,
    failures: Vec<String>,
    ran: u64,
}

impl Campaign {
    fn run<'a>(
        name: &'static str,
        cases: u64,
        seconds: u64,
        mut case: impl FnMut(u64) -> (Vec<u8>, Box<dyn FnOnce() + 'a>),
    ) -> Self {
        let (cases, cap) = (cases * scale(), Duration::from_secs(seconds * scale()));
        let start = Instant::now();
        let mut c = Self {
            name,
            failures: Vec::new(),
            ran: 0,
        };
        for i in 0..cases {
            if start.elapsed() > cap {
                break;
            }
            let (input, run) = case(i);
            if catch_unwind(AssertUnwindSafe(run)).is_err() {
                let saved = save(name, i, &input);
                c.failures.push(format!(
                    "{name} case {i} panicked; input saved to {}",
                    saved.display()
                ));
            }
            c.ran += 1;
        }
        eprintln!(
            "fuzz smoke: {name}: {} cases in {:.1} s, {} panics",
            c.ran,
            start.elapsed().as_secs_f64(),
            c.failures.len()
        );
        c
    }

    fn check(self) {
        assert!(
            self.ran > 0,
            "{}: no case ran within the time cap",
            self.name
        );
        assert!(self.failures.is_empty(), "{}", self.failures.join("\n"));
    }
}

/// Saves a failing input under the target folder's temporary directory.
fn save(name: &str, case: u64, input: &[u8]) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-smoke");
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join(format!("{name}-{case}.bin"));
    let _ = std::fs::write(&path, input);
    path
}

#[test]
fn task_specs_and_the_simulators_sections() {
    let registry = readers::registry();
    let specs = seeds::task_specs();
    assert!(specs.len() >= 6, "{specs:?}");
    // Mutated base specs are read through `extends` from a copy of tasks/.
    let copy = tempfile::tempdir().expect("temp dir");
    let root = seeds::repo_root().join("tasks");
    for (path, text) in &specs {
        let rel = path.strip_prefix(&root).expect("under tasks/");
        let dest = copy.path().join(rel);
        std::fs::create_dir_all(dest.parent().expect("in a folder")).expect("folder");
        std::fs::write(dest, text).expect("copy");
    }
    let c = Campaign::run("spec", 6000, 30, |i| {
        let mut m = Mutator::new(0x5EC0 + i, TOML_TOKENS);
        let (path, text) = &specs[m.below(specs.len())];
        let registry = &registry;
        if m.chance(0.2) {
            // Mutate the file another spec extends, then read that spec.
            let (base_path, base_text) = specs
                .iter()
                .find(|(p, _)| p.ends_with("base/franka_table.toml"))
                .expect("tasks/base/franka_table.toml exists");
            let mutated = m.mutate(base_text);
            let copied_base = copy
                .path()
                .join(base_path.strip_prefix(&root).expect("under"));
            std::fs::write(&copied_base, &mutated).expect("write");
            let spec_path = copy.path().join(path.strip_prefix(&root).expect("under"));
            // Only these cases read the copy, and each writes its own base first.
            let text = text.clone();
            (
                mutated,
                Box::new(move || readers::spec(&text, &spec_path, registry)),
            )
        } else {
            let mutated = m.mutate(text);
            let input = mutated.clone();
            let path = path.clone();
            (
                input,
                Box::new(move || readers::spec(&mutated, &path, registry)),
            )
        }
    });
    c.check();
}

#[test]
fn urdfs_through_the_robot_loader() {
    let urdfs = seeds::urdfs();
    let c = Campaign::run("urdf", 8000, 20, |i| {
        let mut m = Mutator::new(0x0DF0 + i, URDF_TOKENS);
        let (_, text, layout) = &urdfs[m.below(urdfs.len())];
        let mutated = m.mutate(text);
        let input = mutated.clone();
        let layout = layout.clone();
        (input, Box::new(move || readers::urdf(&mutated, &layout)))
    });
    c.check();
}

#[test]
fn dataset_meta_and_episodes() {
    let (meta, episodes) = seeds::tiny_dataset();
    let dir = tempfile::tempdir().expect("temp dir");
    let c = Campaign::run("dataset", 8000, 20, |i| {
        let mut m = Mutator::new(0xDA7A + i, JSON_TOKENS);
        let mut files = episodes.clone();
        let meta = match m.below(3) {
            // meta.json mutated, episodes intact.
            0 => m.mutate(&meta),
            // One episode mutated, its hash updated so the decoder sees it.
            1 => {
                let k = m.below(files.len());
                files[k].1 = m.mutate(&files[k].1);
                readers::with_episode_hashes(&meta, &files).expect("seed meta.json is JSON")
            }
            // Both: the hashes are those of the mutated episodes, then meta.json is mutated.
            _ => {
                let k = m.below(files.len());
                files[k].1 = m.mutate(&files[k].1);
                let fixed = readers::with_episode_hashes(&meta, &files).expect("JSON");
                m.mutate(&fixed)
            }
        };
        let input = [meta.as_slice()]
            .into_iter()
            .chain(files.iter().map(|(_, b)| b.as_slice()))
            .collect::<Vec<_>>()
            .join(&b"\n--- next file ---\n"[..]);
        let dir = dir.path().to_path_buf();
        (
            input,
            Box::new(move || {
                readers::write_dataset(&dir, &meta, &files);
                readers::dataset(&dir);
            }),
        )
    });
    c.check();
}

#[test]
fn policy_checkpoints() {
    let seed = seeds::tiny_checkpoint();
    let (header, data) = readers::split_safetensors(&seed).expect("the seed is safetensors");
    let metadata = header["__metadata__"]["skil_policy"]
        .as_str()
        .expect("the seed has skil_policy metadata")
        .to_string();
    let header_text = serde_json::to_vec(&header).expect("JSON");
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("policy.safetensors");
    let c = Campaign::run("checkpoint", 8000, 25, |i| {
        let mut m = Mutator::new(0xC4EC + i, JSON_TOKENS);
        let bytes = match m.below(3) {
            // Raw bytes: length prefix, header and tensor data alike.
            0 => m.mutate(&seed),
            // The policy metadata (configuration, normaliser, steps) as JSON text.
            1 => {
                let mut h = header.clone();
                let text = String::from_utf8_lossy(&m.mutate(metadata.as_bytes())).into_owned();
                h["__metadata__"]["skil_policy"] = serde_json::Value::String(text);
                readers::join_safetensors(&serde_json::to_vec(&h).expect("JSON"), data)
            }
            // The tensor table (dtypes, shapes, offsets), with a consistent length prefix.
            _ => readers::join_safetensors(&m.mutate(&header_text), data),
        };
        let input = bytes.clone();
        let path = path.clone();
        (
            input,
            Box::new(move || {
                std::fs::write(&path, &bytes).expect("temp folder is writable");
                readers::checkpoint(&path);
            }),
        )
    });
    c.check();
}
