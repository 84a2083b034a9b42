//! Killing the writing commands at random points: `collect`, `describe`, `train` and `eval` on a
//! tiny button-press task are each run once to the end (the baseline), then several times killed
//! with SIGKILL after a random (seeded) delay. What a killed run leaves must read as a consistent
//! state (a dataset of complete episodes, a parseable report), and the follow-up command
//! (`collect --overwrite`, `describe` again, `train --resume`, `eval` again) must succeed with the
//! baseline's results and leave no temporary file behind. Before each follow-up the folder also
//! gets the partial temporary of a writer killed mid-write (a dead process's
//! `.NAME.tmp-PID`), as a kill that lands inside a write leaves it.
//!
//! `SKIL_KILL_SEED` picks the delays (printed, to rerun a failure) and `SKIL_KILL_ROUNDS` the
//! kills per command; the ignored test is the long version.

mod common;

use common::{ensure_weights, root, text};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use skil_dataset::{Dataset, is_temporary};
use skil_policy_skil::{BEST_CHECKPOINT, Checkpoint, LAST_CHECKPOINT};

/// splitmix64: the seeded delays.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn skil_cmd(args: &[String]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_skil"));
    cmd.args(args).current_dir(root());
    cmd
}

/// Runs `skil ARGS` to the end; returns its output and how long it took.
fn run(args: &[String]) -> (Output, Duration) {
    let t0 = Instant::now();
    let o = skil_cmd(args).output().expect("skil runs");
    (o, t0.elapsed())
}

/// [`run`] with the clean-up's decisions (which temporaries it removed or kept) logged, for the
/// assertion messages.
fn follow_up(args: &[String]) -> (Output, Duration) {
    let t0 = Instant::now();
    let o = skil_cmd(args)
        .env("SKIL_LOG", "skil_dataset::atomic=debug,warn")
        .output()
        .expect("skil runs");
    (o, t0.elapsed())
}

fn run_ok(args: &[String]) -> Duration {
    let (o, t) = run(args);
    assert!(o.status.success(), "skil {}\n{}", args.join(" "), text(&o));
    t
}

/// Starts `skil ARGS` and kills it (SIGKILL) after `delay`; false when it ended before.
fn kill_after(args: &[String], delay: Duration) -> bool {
    let mut child = skil_cmd(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("skil starts");
    let t0 = Instant::now();
    while t0.elapsed() < delay {
        if child.try_wait().expect("try_wait").is_some() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().expect("kill");
    child.wait().expect("wait");
    true
}

/// Whether `skil SUBCOMMAND --help` lists `flag`.
fn has_flag(subcommand: &str, flag: &str) -> bool {
    let (o, _) = run(&[subcommand.to_string(), "--help".into()]);
    String::from_utf8_lossy(&o.stdout).contains(flag)
}

/// Every temporary of an atomic write under `dir`.
fn temporaries(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return found;
    };
    for e in entries {
        let e = e.expect("entry");
        let path = e.path();
        if e.file_name().to_str().is_some_and(is_temporary) {
            found.push(path);
        } else if path.is_dir() {
            found.extend(temporaries(&path));
        }
    }
    found
}

fn assert_no_temporaries(dir: &Path, after: &str, o: &Output) {
    let t = temporaries(dir);
    let owners: Vec<String> = t
        .iter()
        .filter_map(|p| {
            p.file_name()?
                .to_str()?
                .rsplit('-')
                .next()
                .map(str::to_owned)
        })
        .map(|pid| {
            let status = std::fs::read_to_string(format!("/proc/{pid}/status"))
                .map(|s| s.lines().take(3).collect::<Vec<_>>().join(", "))
                .unwrap_or_else(|_| "not running".into());
            format!("{pid}: {status}")
        })
        .collect();
    assert!(
        t.is_empty(),
        "{after} left temporaries: {t:?} (writers {owners:?})\n{}",
        text(o)
    );
}

/// The files directly in `dir`, by name, with their bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .map(|e| e.expect("entry").path())
                .filter(|p| p.is_file())
                .map(|p| {
                    let name = p.file_name().unwrap().to_string_lossy().into_owned();
                    (name, std::fs::read(&p).expect("read"))
                })
                .collect()
        })
        .unwrap_or_default()
}

fn dead_pid() -> u32 {
    skil_dataset::unheld_pid()
}

/// Leaves in `dir` what a writer killed while writing `name` leaves: its partial temporary.
fn plant_partial(dir: &Path, name: &str) -> PathBuf {
    std::fs::create_dir_all(dir).expect("mkdir");
    let p = dir.join(format!(".{name}.tmp-{}", dead_pid()));
    std::fs::write(&p, b"partial: the writer was killed here").expect("plant");
    p
}

fn s(x: &str) -> String {
    x.to_string()
}

fn p(x: &Path) -> String {
    x.display().to_string()
}

fn json(path: &Path) -> Value {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&s).unwrap_or_else(|e| panic!("{}: not JSON ({e})", path.display()))
}

/// A killed collect leaves no dataset, or one whose every listed episode loads (hash checked).
fn check_partial_dataset(dir: &Path) {
    if !dir.join("meta.json").exists() {
        return;
    }
    let d = Dataset::open(dir).unwrap_or_else(|e| panic!("a killed collect left {e}"));
    for i in 0..d.len() {
        d.load_episode(i)
            .unwrap_or_else(|e| panic!("a killed collect left episode {i}: {e}"));
    }
}

/// The descriptor cache files of a dataset.
fn descriptor_files(dataset: &Path) -> BTreeMap<String, Vec<u8>> {
    files(&dataset.join("descriptors"))
}

/// The largest difference between two checkpoints' tensors (the same names required).
fn max_difference(a: &Checkpoint, b: &Checkpoint) -> f32 {
    let mut m = 0.0f32;
    let pairs = [
        (Some(&a.ema), Some(&b.ema)),
        (a.model.as_ref(), b.model.as_ref()),
    ];
    for (x, y) in pairs {
        let (Some(x), Some(y)) = (x, y) else {
            assert_eq!(
                x.is_some(),
                y.is_some(),
                "one checkpoint lacks the model weights"
            );
            continue;
        };
        assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>());
        for (k, t) in x {
            assert_eq!(t.shape, y[k].shape, "{k}");
            for (p, q) in t.values.iter().zip(&y[k].values) {
                m = m.max((p - q).abs());
            }
        }
    }
    m
}

/// Delays spread over a run of `baseline`, a third of them near its end (where the results are
/// written).
fn delay(rng: &mut Rng, round: u64, baseline: Duration) -> Duration {
    let f = if round % 3 == 2 {
        0.85 + 0.2 * rng.unit()
    } else {
        0.05 + 0.9 * rng.unit()
    };
    baseline.mul_f64(f)
}

fn kill_rounds(rounds: u64) {
    ensure_weights();
    let seed = env_or("SKIL_KILL_SEED", 12);
    let rounds = env_or("SKIL_KILL_ROUNDS", rounds);
    let mut rng = Rng(seed);
    eprintln!("kill test: SKIL_KILL_SEED={seed} SKIL_KILL_ROUNDS={rounds}");
    let tmp = tempfile::tempdir().expect("tempdir");
    let t = tmp.path();
    // Episodes of 8 frames (kept although the expert has not pressed the button yet), so that
    // describing them is quick; checkpoints every 2 steps, so that a killed training has something
    // to resume from.
    let spec = t.join("button_press.toml");
    std::fs::write(
        &spec,
        format!(
            "extends = \"{}\"\n[task]\nmax_steps = 8\n[policy.train]\ncheckpoint_every = 2\n",
            root().join("tasks/metaworld/button_press.toml").display()
        ),
    )
    .expect("spec");
    let spec = p(&spec);
    let train_overwrite = has_flag("train", "--overwrite");
    let eval_overwrite = has_flag("eval", "--overwrite");

    // collect: a killed run, then `collect --overwrite`, gives the baseline's bytes.
    let collect = |out: &Path| {
        vec![
            s("collect"),
            spec.clone(),
            s("--episodes"),
            s("2"),
            s("--keep-failures"),
            s("--out"),
            p(out),
        ]
    };
    let data = t.join("data");
    let took = run_ok(&collect(&data));
    eprintln!("collect: {:.1} s", took.as_secs_f64());
    let want = files(&data);
    let mut datasets = Vec::new();
    for round in 0..rounds {
        let out = t.join(format!("data-{round}"));
        let d = delay(&mut rng, round, took);
        let killed = kill_after(&collect(&out), d);
        eprintln!("collect round {round}: killed {killed} after {d:?}");
        check_partial_dataset(&out);
        plant_partial(&out, "meta.json");
        plant_partial(&out, "episode_00001.safetensors");
        let mut again = collect(&out);
        again.push(s("--overwrite"));
        let (o, _) = follow_up(&again);
        assert!(o.status.success(), "{}\n{}", again.join(" "), text(&o));
        assert_no_temporaries(&out, "collect --overwrite", &o);
        assert!(
            files(&out) == want,
            "round {round}: collect --overwrite after a kill differs from an uninterrupted run"
        );
        datasets.push(out);
    }

    // describe: a killed run, then `describe` again, gives the baseline's cache.
    let reference = data.join("reference.safetensors");
    run_ok(&[s("reference"), spec.clone(), s("--dataset"), p(&data)]);
    let describe = |dataset: &Path| vec![s("describe"), spec.clone(), s("--dataset"), p(dataset)];
    let took = run_ok(&describe(&data));
    eprintln!("describe: {:.1} s", took.as_secs_f64());
    let want = descriptor_files(&data);
    assert_eq!(want.len(), 1, "one cache file: {:?}", want.keys());
    let cache_name = want.keys().next().cloned().unwrap_or_default();
    for (round, dataset) in datasets.iter().enumerate() {
        std::fs::copy(&reference, dataset.join("reference.safetensors")).expect("copy");
        let d = delay(&mut rng, round as u64, took);
        let killed = kill_after(&describe(dataset), d);
        eprintln!("describe round {round}: killed {killed} after {d:?}");
        plant_partial(&dataset.join("descriptors"), &cache_name);
        let (o, _) = follow_up(&describe(dataset));
        assert!(o.status.success(), "describe after a kill\n{}", text(&o));
        assert_no_temporaries(dataset, "describe", &o);
        assert!(
            descriptor_files(dataset) == want,
            "round {round}: describe after a kill differs from an uninterrupted run\n{}",
            text(&o)
        );
    }

    // train: a killed run, then `train --resume` (or a fresh run when it wrote nothing to resume
    // from), gives the baseline's checkpoints.
    let train = |out: &Path| {
        vec![
            s("train"),
            spec.clone(),
            s("--dataset"),
            p(&data),
            s("--out"),
            p(out),
            s("--max-steps"),
            s("6"),
        ]
    };
    let policy = t.join("policy");
    let took = run_ok(&train(&policy));
    eprintln!("train: {:.1} s", took.as_secs_f64());
    let want_last = Checkpoint::read(policy.join(LAST_CHECKPOINT)).expect("last");
    let want_best = Checkpoint::read(policy.join(BEST_CHECKPOINT)).expect("best");
    for round in 0..rounds {
        let out = t.join(format!("policy-{round}"));
        let d = delay(&mut rng, round, took);
        let killed = kill_after(&train(&out), d);
        eprintln!("train round {round}: killed {killed} after {d:?}");
        let resumable = out.join(LAST_CHECKPOINT).exists();
        if resumable {
            // What a killed run wrote is complete.
            Checkpoint::read(out.join(LAST_CHECKPOINT)).expect("a killed train's last");
        }
        let had_files = !files(&out).is_empty();
        plant_partial(&out, BEST_CHECKPOINT);
        plant_partial(&out, LAST_CHECKPOINT);
        let mut again = train(&out);
        if resumable {
            again.push(s("--resume"));
        } else if had_files && train_overwrite {
            again.push(s("--overwrite"));
        }
        let (o, _) = follow_up(&again);
        assert!(o.status.success(), "{}\n{}", again.join(" "), text(&o));
        assert_no_temporaries(&out, "train", &o);
        let last = Checkpoint::read(out.join(LAST_CHECKPOINT)).expect("last");
        let best = Checkpoint::read(out.join(BEST_CHECKPOINT)).expect("best");
        assert_eq!(last.meta.step, want_last.meta.step);
        assert_eq!(best.meta.step, want_best.meta.step);
        let (dl, db) = (
            max_difference(&last, &want_last),
            max_difference(&best, &want_best),
        );
        assert!(
            dl <= 1e-6 && db <= 1e-6,
            "round {round}: resumed weights differ from an uninterrupted run's by {dl} (last), {db} (best)"
        );
    }

    // eval: a killed run leaves no report or a complete one; the next run reports the baseline's
    // episodes.
    let eval = |out: &Path| {
        vec![
            s("eval"),
            spec.clone(),
            s("--checkpoint"),
            p(&policy.join(BEST_CHECKPOINT)),
            s("--reference"),
            p(&reference),
            s("--episodes"),
            s("1"),
            s("--split"),
            s("test"),
            s("--max-steps"),
            s("5"),
            s("--out"),
            p(out),
        ]
    };
    let report_dir = t.join("eval");
    let took = run_ok(&eval(&report_dir));
    eprintln!("eval: {:.1} s", took.as_secs_f64());
    let want = json(&report_dir.join("report.json"));
    for round in 0..rounds {
        let out = t.join(format!("eval-{round}"));
        let d = delay(&mut rng, round, took);
        let killed = kill_after(&eval(&out), d);
        eprintln!("eval round {round}: killed {killed} after {d:?}");
        if out.join("report.json").exists() {
            json(&out.join("report.json"));
        }
        let had_files = !files(&out).is_empty();
        plant_partial(&out, "report.json");
        plant_partial(&out, "report.md");
        let mut again = eval(&out);
        if had_files && eval_overwrite {
            again.push(s("--overwrite"));
        }
        let (o, _) = follow_up(&again);
        assert!(o.status.success(), "{}\n{}", again.join(" "), text(&o));
        assert_no_temporaries(&out, "eval", &o);
        let got = json(&out.join("report.json"));
        for key in ["cells", "episodes"] {
            assert_eq!(got[key], want[key], "round {round}: eval's {key}");
        }
        assert!(out.join("report.md").is_file());
    }
}

#[test]
fn killed_writers_leave_nothing_a_later_command_misreads() {
    kill_rounds(2);
}

#[test]
#[ignore = "long: 8 kills per command (SKIL_KILL_ROUNDS overrides)"]
fn killed_writers_leave_nothing_a_later_command_misreads_long() {
    kill_rounds(8);
}
