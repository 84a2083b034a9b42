//! Dynamic plugins end to end: builds `examples/third-party-plugin` (a cdylib that depends only
//! on skil-abi) and two broken fixture libraries, loads them by path through the registry as a
//! task spec names them, and uses the example through the same traits as an in-tree plugin.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use skil_abi::ABI_VERSION;
use skil_core::plugin::{
    FeatureExtractor, KeypointProposer, PluginError, PluginKind, PluginOrigin, Policy, Registry,
    kind,
};
use skil_core::spec::TaskSpec;
use skil_core::types::{FeatureMap, Mask, ObsFrame, ObsWindow, Pixel, RgbImage};
use toml::Table;

const EXAMPLE: &str = "skil-example-third-party-plugin";
const BAD_ABI: &str = "skil-fixture-bad-abi-plugin";
const NO_SYMBOL: &str = "skil-fixture-no-symbol-plugin";

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the workspace root")
        .to_path_buf()
}

/// Builds the three libraries once per test binary, in a target directory of their own so the
/// outer cargo's lock is not contended; returns the directory holding them.
fn built_dir() -> &'static Path {
    static DIR: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let result = DIR.get_or_init(|| {
        let root = workspace_root();
        let target = root.join("target").join("plugin-tests");
        let output = Command::new(env!("CARGO"))
            .current_dir(&root)
            .args(["build", "-p", EXAMPLE, "-p", BAD_ABI, "-p", NO_SYMBOL])
            .arg("--target-dir")
            .arg(&target)
            .output()
            .map_err(|e| format!("cannot run cargo: {e}"))?;
        if !output.status.success() {
            return Err(format!(
                "building the plugin libraries failed:\n{}",
                String::from_utf8_lossy(&output.stderr)
            ));
        }
        Ok(target.join("debug"))
    });
    match result {
        Ok(dir) => dir,
        Err(e) => panic!("{e}"),
    }
}

/// Path of the shared library of package `package`, as a spec would write it.
fn library(package: &str) -> String {
    let file = format!(
        "{}{}{}",
        std::env::consts::DLL_PREFIX,
        package.replace('-', "_"),
        std::env::consts::DLL_SUFFIX
    );
    let path = built_dir().join(file);
    assert!(path.exists(), "{} was not built", path.display());
    path.display().to_string()
}

/// The `(plugin, params)` pairs of a spec's `[features]` and `[keypoints]` sections.
struct SpecPlugins {
    features: (String, Table),
    keypoints: (String, Table, usize),
}

/// Writes a task spec that names the example library by path, loads and validates it through
/// `TaskSpec` (which loads the library and checks its ABI), and returns its plugin sections.
fn spec(features_params: &str, keypoints_params: &str) -> SpecPlugins {
    let lib = library(EXAMPLE);
    let text = format!(
        "[task]\nname = \"dynamic\"\n\n[robot]\nplugin = \"test-arm\"\n\n\
         [features]\nplugin = {lib:?}\nparams = {{ {features_params} }}\n\n\
         [keypoints]\nproposer = {lib:?}\ncount = 6\nparams = {{ {keypoints_params} }}\n"
    );
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("dynamic.toml");
    std::fs::write(&path, text).expect("write spec");
    let registry = Registry::new();
    registry
        .register::<kind::RobotKind>(
            "test-arm",
            "a name for the spec's robot section",
            vec![],
            |_| Err(PluginError::failed("test-arm", "never built in this test")),
        )
        .expect("register");
    let spec =
        TaskSpec::validate(&path, &registry).unwrap_or_else(|e| panic!("spec invalid:\n{e}"));
    let f = spec.features.as_ref().expect("[features]");
    let k = spec.keypoints.as_ref().expect("[keypoints]");
    SpecPlugins {
        features: (spec.plugin_name(&f.plugin), f.params.clone()),
        keypoints: (spec.plugin_name(&k.proposer), k.params.clone(), k.count),
    }
}

/// What the runtime does with any feature extractor, in-tree or dynamic.
fn features_of(extractor: &mut dyn FeatureExtractor, image: &RgbImage) -> FeatureMap {
    let map = extractor.extract(image).expect("extract");
    assert_eq!(map.dim(), extractor.feature_dim());
    map
}

/// An 8×8 image with four 4×4 quadrants: red, green / blue, grey 51.
fn quadrants() -> RgbImage {
    let mut img = RgbImage::filled(8, 8, 0);
    for v in 0..8 {
        for u in 0..8 {
            let rgb = match (u < 4, v < 4) {
                (true, true) => [255, 0, 0],
                (false, true) => [0, 255, 0],
                (true, false) => [0, 0, 255],
                (false, false) => [51, 51, 51],
            };
            let i = img.index(Pixel::new(u, v));
            img.as_mut_slice()[i..i + 3].copy_from_slice(&rgb);
        }
    }
    img
}

fn assert_close(actual: &[f32], expected: &[f32]) {
    assert_eq!(actual.len(), expected.len(), "{actual:?} vs {expected:?}");
    for (a, e) in actual.iter().zip(expected) {
        assert!((a - e).abs() < 1e-6, "{actual:?} vs {expected:?}");
    }
}

#[test]
fn example_extracts_features_through_the_registry() {
    let spec = spec("patch_size = 4", "");
    let registry = Registry::new();
    let (path, params) = &spec.features;
    let info = registry
        .resolve(PluginKind::FeatureExtractor, path)
        .expect("resolve by path");
    assert_eq!(info.name, "colour-stats");
    let canonical = std::fs::canonicalize(path).expect("library exists");
    assert_eq!(info.origin, PluginOrigin::Library(canonical));
    let names: Vec<&str> = info.params.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["patch_size", "panic_on_call"]);

    let mut extractor = registry
        .create::<kind::Features>(path, params)
        .expect("create");
    assert_eq!(extractor.feature_dim(), 5);
    assert_eq!(extractor.backbone_id().model, "colour-stats-p4");
    let map = features_of(extractor.as_mut(), &quadrants());
    assert_eq!((map.grid_h(), map.grid_w(), map.patch_size()), (2, 2, 4));
    assert_eq!(map.image_size(), (8, 8));
    assert_close(map.cell(0, 0), &[1.0, 0.0, 0.0, 0.25, 0.25]);
    assert_close(map.cell(0, 1), &[0.0, 1.0, 0.0, 0.75, 0.25]);
    assert_close(map.cell(1, 0), &[0.0, 0.0, 1.0, 0.25, 0.75]);
    assert_close(map.cell(1, 1), &[0.2, 0.2, 0.2, 0.75, 0.75]);
}

#[test]
fn example_proposes_distinct_keypoints_inside_the_mask() {
    let spec = spec("patch_size = 2", "feature_weight = 0.0");
    let registry = Registry::new();
    let mut extractor = registry
        .create::<kind::Features>(&spec.features.0, &spec.features.1)
        .expect("create extractor");
    let image = quadrants();
    let features = features_of(extractor.as_mut(), &image);
    // An L-shaped mask: the left column band and the bottom row band.
    let mask =
        Mask::from_raw(8, 8, (0..64).map(|i| i % 8 < 3 || i / 8 >= 6).collect()).expect("mask");
    let (path, params, count) = &spec.keypoints;
    let mut proposer: Box<dyn KeypointProposer> = registry
        .create::<kind::Proposer>(path, params)
        .expect("create proposer");
    let pixels = proposer
        .propose(&features, &mask, *count, 3)
        .expect("propose");
    assert_eq!(pixels.len(), 6);
    for p in &pixels {
        assert!(mask.get(*p), "{p:?} is outside the mask");
    }
    let distinct: BTreeSet<Pixel> = pixels.iter().copied().collect();
    assert_eq!(distinct.len(), 6, "repeated keypoints: {pixels:?}");
    // Farthest-point sampling spreads them: no two closer than 2 pixels.
    for (i, a) in pixels.iter().enumerate() {
        for b in &pixels[i + 1..] {
            let d2 = (a.u as i64 - b.u as i64).pow(2) + (a.v as i64 - b.v as i64).pow(2);
            assert!(d2 >= 4, "{a:?} and {b:?} are too close in {pixels:?}");
        }
    }
    // Seeded: the same seed gives the same keypoints.
    let again = proposer.propose(&features, &mask, 6, 3).expect("again");
    assert_eq!(again, pixels);
    // More keypoints than masked pixels is the plugin's error, not a crash.
    let err = proposer.propose(&features, &mask, 65, 3).unwrap_err();
    assert!(
        matches!(&err, PluginError::Failed { plugin, message }
            if plugin == "farthest-point" && message.contains("selects 34 pixels")),
        "{err:?}"
    );
}

#[test]
fn registry_lists_every_export_of_the_library() {
    let registry = Registry::new();
    let path = library(EXAMPLE);
    let infos = registry.load_library(Path::new(&path)).expect("load");
    let kinds: Vec<(PluginKind, &str)> = infos.iter().map(|i| (i.kind, i.name.as_str())).collect();
    assert_eq!(
        kinds,
        [
            (PluginKind::FeatureExtractor, "colour-stats"),
            (PluginKind::KeypointProposer, "farthest-point"),
            (PluginKind::Policy, "extrapolate"),
        ]
    );
    let listed = registry.plugins();
    assert_eq!(listed.len(), 3);
    assert!(listed.iter().all(
        |i| matches!(&i.origin, PluginOrigin::Library(p) if p.ends_with(
            Path::new(&path).file_name().expect("file name")
        ))
    ));
    // A kind the library does not export is refused with what it does export.
    let err = registry.resolve(PluginKind::Robot, &path).unwrap_err();
    assert!(
        err.to_string().contains(
            "exports no robot plugin (it exports: feature extractor, keypoint proposer, policy)"
        ),
        "{err}"
    );
}

#[test]
fn invalid_params_name_the_full_key() {
    let spec = spec("patch_size = 0", "feature_wieght = 1.0");
    let registry = Registry::new();
    let err = registry
        .create::<kind::Features>(&spec.features.0, &spec.features.1)
        .err()
        .expect("patch_size = 0 is refused");
    assert_eq!(
        err,
        PluginError::Param {
            key: "features.params.patch_size".into(),
            message: "expected an integer in 1..=4294967295, found 0".into()
        }
    );
    let err = registry
        .create::<kind::Proposer>(&spec.keypoints.0, &spec.keypoints.1)
        .err()
        .expect("typo is refused");
    assert_eq!(
        err.to_string(),
        "`keypoints.params.feature_wieght`: unknown parameter (known: feature_weight, panic_on_call)"
    );
}

#[test]
fn wrong_abi_version_is_refused_naming_the_file_and_both_versions() {
    let path = library(BAD_ABI);
    let registry = Registry::new();
    let err = registry
        .create::<kind::Features>(&path, &Table::new())
        .err()
        .expect("refused");
    let PluginError::Library { path: err_path, .. } = &err else {
        panic!("expected a library error, got {err:?}");
    };
    assert_eq!(err_path, Path::new(&path));
    let msg = err.to_string();
    assert!(msg.contains(&path), "{msg}");
    assert!(
        msg.contains(&format!(
            "plugin ABI version {} does not match the host's ABI version {ABI_VERSION}",
            ABI_VERSION + 1
        )),
        "{msg}"
    );
    assert!(registry.plugins().is_empty());
}

#[test]
fn missing_symbol_is_refused_naming_the_file_and_the_symbol() {
    let path = library(NO_SYMBOL);
    let err = Registry::new()
        .resolve(PluginKind::KeypointProposer, &path)
        .unwrap_err();
    assert!(matches!(err, PluginError::Library { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains(&path), "{msg}");
    assert!(
        msg.contains("missing symbol `skil_plugin_declaration`"),
        "{msg}"
    );
}

#[test]
fn a_file_that_is_not_a_library_is_refused() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("libnot_a_library.so");
    std::fs::write(&path, "not an ELF file").expect("write");
    let err = Registry::new()
        .resolve(PluginKind::FeatureExtractor, &path.display().to_string())
        .unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("libnot_a_library.so") && msg.contains("cannot open"),
        "{msg}"
    );
}

#[test]
fn a_panicking_plugin_returns_an_error_and_the_host_keeps_running() {
    let spec = spec("patch_size = 4, panic_on_call = 1", "panic_on_call = 1");
    let registry = Registry::new();
    let mut extractor = registry
        .create::<kind::Features>(&spec.features.0, &spec.features.1)
        .expect("create");
    let image = quadrants();
    let err = extractor.extract(&image).unwrap_err();
    assert_eq!(
        err,
        PluginError::Failed {
            plugin: "colour-stats".into(),
            message: "panicked: colour-stats extract: panic_on_call = 1 reached".into()
        }
    );
    // The same instance works on the next call, with correct values.
    let map = extractor.extract(&image).expect("the call after the panic");
    assert_close(map.cell(1, 1), &[0.2, 0.2, 0.2, 0.75, 0.75]);

    let mut proposer = registry
        .create::<kind::Proposer>(&spec.keypoints.0, &spec.keypoints.1)
        .expect("create");
    let mask = Mask::full(8, 8);
    let err = proposer.propose(&map, &mask, 3, 0).unwrap_err();
    assert!(
        matches!(&err, PluginError::Failed { plugin, message }
            if plugin == "farthest-point" && message.starts_with("panicked: ")),
        "{err:?}"
    );
    assert_eq!(proposer.propose(&map, &mask, 3, 0).expect("after").len(), 3);
}

fn frame(state: &[f32], stamp: f64) -> ObsFrame {
    ObsFrame {
        descriptors: None,
        robot_state: state.to_vec(),
        stamp,
        camera: None,
    }
}

#[test]
fn example_policy_acts_on_an_observation_window() {
    let path = library(EXAMPLE);
    let params: Table = "action_dim = 2\naction_horizon = 3".parse().expect("TOML");
    let mut policy: Box<dyn Policy> = Registry::new()
        .create::<kind::PolicyKind>(&path, &params)
        .expect("create");
    let info = policy.info();
    assert_eq!(
        (info.obs_horizon, info.action_horizon, info.action_dim),
        (2, 3, 2)
    );
    policy.reset();
    let mut window = ObsWindow::new(info.obs_horizon);
    // The first frame fills the window: zero velocity, every action is the state.
    window.push(frame(&[1.0, 2.0, 7.0], 0.0));
    let chunk = policy.act(&window).expect("act");
    assert_eq!((chunk.steps(), chunk.dim()), (3, 2));
    assert_eq!(chunk.as_slice(), &[1.0, 2.0, 1.0, 2.0, 1.0, 2.0]);
    window.push(frame(&[2.0, 4.0, 7.0], 0.1));
    let chunk = policy.act(&window).expect("act");
    assert_eq!(chunk.as_slice(), &[3.0, 6.0, 4.0, 8.0, 5.0, 10.0]);
    // Ragged frames are refused by the host before anything crosses the boundary.
    window.push(frame(&[2.0], 0.2));
    let err = policy.act(&window).unwrap_err();
    assert!(matches!(err, PluginError::Shape(_)), "{err:?}");
    // A state shorter than the action is the plugin's error.
    let mut short = ObsWindow::new(2);
    short.push(frame(&[1.0], 0.0));
    let err = policy.act(&short).unwrap_err();
    assert!(
        err.to_string().contains("fewer than action_dim = 2"),
        "{err}"
    );
}
