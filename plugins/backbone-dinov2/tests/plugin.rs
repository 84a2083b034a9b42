//! The `dinov2` plugin's registration and parameter checks.

use skil_backbone_dinov2::{ExtractorOptions, WeightsRef, register};
use skil_core::plugin::{PluginKind, Registry, kind};

fn params(s: &str) -> toml::Table {
    s.parse().unwrap()
}

#[test]
fn registers_with_documented_parameters() {
    let registry = Registry::new();
    register(&registry).unwrap();
    let info = registry
        .resolve(PluginKind::FeatureExtractor, "dinov2")
        .unwrap();
    let names: Vec<_> = info.params.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        ["weights", "model", "resolution", "threads", "device"]
    );
}

#[test]
fn defaults_and_values_are_read() {
    let o = ExtractorOptions::from_params(&params("")).unwrap();
    assert_eq!(o.resolution, (224, 224));
    assert_eq!(o.model, "vits14");
    assert_eq!(o.weights, WeightsRef::Cached("dinov2-small".into()));
    let o = ExtractorOptions::from_params(&params(
        "weights = \"/tmp/x.safetensors\"\nresolution = [308, 224]\nmodel = \"vitb14-reg\"\nthreads = 2",
    ))
    .unwrap();
    assert_eq!(o.resolution, (308, 224));
    assert_eq!(o.threads, 2);
    assert_eq!(o.weights, WeightsRef::Path("/tmp/x.safetensors".into()));
    let hex = "AB".repeat(32);
    let o = ExtractorOptions::from_params(&params(&format!("weights = \"sha256:{hex}\""))).unwrap();
    assert_eq!(o.weights, WeightsRef::Blob(hex.to_lowercase()));
}

#[test]
fn bad_parameters_are_errors_naming_the_key() {
    let cases = [
        (
            "resolution = 225",
            "features.params.resolution",
            "multiples of the patch size 14",
        ),
        (
            "resolution = [0, 224]",
            "features.params.resolution",
            "between 14 and 14336",
        ),
        (
            "resolution = [224]",
            "features.params.resolution",
            "[width, height]",
        ),
        (
            "resolution = \"224\"",
            "features.params.resolution",
            "found string",
        ),
        ("model = \"vits16\"", "features.params.model", "vits14"),
        ("threads = -1", "features.params.threads", "≥ 0"),
        (
            "device = \"tpu\"",
            "features.params.device",
            "unknown device",
        ),
        (
            "resolutoin = 224",
            "features.params.resolutoin",
            "unknown parameter",
        ),
    ];
    for (text, key, message) in cases {
        let e = ExtractorOptions::from_params(&params(text))
            .unwrap_err()
            .to_string();
        assert!(e.contains(key) && e.contains(message), "{text}: {e}");
    }
}

#[test]
fn missing_cached_weights_say_how_to_fetch_them() {
    let registry = Registry::new();
    register(&registry).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("none.safetensors");
    let p = params(&format!("weights = \"{}\"", missing.display()));
    let e = registry
        .create::<kind::Features>("dinov2", &p)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("does not exist") && e.contains("none.safetensors"),
        "{e}"
    );
    let mut o = ExtractorOptions::from_params(&params("")).unwrap();
    o.home = dir.path().to_path_buf();
    let e = skil_backbone_dinov2::DinoV2Extractor::new(&o)
        .unwrap_err()
        .to_string();
    assert!(e.contains("skil weights fetch dinov2-small"), "{e}");
}
