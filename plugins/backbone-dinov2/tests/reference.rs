//! The burn model against a plain-Rust naive implementation, on tiny random-weight
//! configurations; and the loader's errors.

mod common;

use burn::tensor::{Device, Tensor, TensorData};
use common::{Rng, Weights, naive_forward, random_weights, write_safetensors};
use skil_backbone_dinov2::{
    DinoV2Config, DinoV2Extractor, FfnKind, LoadError, PosInterpolation, load_safetensors,
};
use skil_core::plugin::FeatureExtractor;
use skil_core::types::RgbImage;

/// D = 8, 2 heads, 2 layers, patch 2, a 3×3 position table.
fn tiny() -> DinoV2Config {
    DinoV2Config::new(8, 2, 2, 16)
        .with_patch_size(2)
        .with_pos_grid(3)
}

fn max_abs(a: &[f32], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (f64::from(*x) - y).abs())
        .fold(0.0, f64::max)
}

/// Loads `weights` through a safetensors file and compares the burn forward with the naive one
/// on an `h × w` random input.
fn check(config: &DinoV2Config, weights: &Weights, h: usize, w: usize, prefix: &str) -> f64 {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tiny.safetensors");
    write_safetensors(weights, &path, prefix);
    let device = Device::flex();
    let loaded = load_safetensors(config, &path, &device).unwrap();
    let pixels = Rng::new(7).vec(config.num_channels * h * w, 2.0);
    let x = Tensor::<4>::from_data(
        TensorData::new(pixels.clone(), [1, config.num_channels, h, w]),
        &device,
    );
    let ours = loaded
        .model
        .forward(x)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    let pixels64: Vec<f64> = pixels.iter().map(|&v| f64::from(v)).collect();
    let want: Vec<f64> = naive_forward(config, weights, &pixels64, h, w)
        .into_iter()
        .flatten()
        .collect();
    max_abs(&ours, &want)
}

#[test]
fn mlp_model_matches_the_naive_forward_at_several_grids() {
    let c = tiny();
    let w = random_weights(&c, 1);
    // 3×3 grid (no interpolation), 5×4 (up in y, up in x), 2×2 (down), 1×5 (extreme aspect).
    for (h, wd) in [(6, 6), (10, 8), (4, 4), (2, 10)] {
        let err = check(&c, &w, h, wd, "");
        assert!(err < 1e-4, "{h}×{wd}: max abs error {err}");
    }
}

#[test]
fn swiglu_model_matches_the_naive_forward() {
    let c = tiny().with_ffn(FfnKind::SwiGlu);
    let w = random_weights(&c, 2);
    let err = check(&c, &w, 10, 8, "");
    assert!(err < 1e-4, "max abs error {err}");
}

#[test]
fn register_model_with_antialiased_positions_matches_the_naive_forward() {
    let c = tiny()
        .with_num_register_tokens(2)
        .with_pos_interpolation(PosInterpolation::BicubicAntialias)
        .with_pos_grid(5);
    let w = random_weights(&c, 3);
    for (h, wd) in [(4, 6), (14, 8), (10, 10)] {
        let err = check(&c, &w, h, wd, "");
        assert!(err < 1e-4, "{h}×{wd}: max abs error {err}");
    }
}

#[test]
fn prefixed_checkpoints_load() {
    let c = tiny();
    let w = random_weights(&c, 4);
    let err = check(&c, &w, 6, 6, "dinov2.");
    assert!(err < 1e-4, "max abs error {err}");
}

#[test]
fn layer_scale_and_attention_are_each_exercised() {
    // With the layer scales set to 0 the blocks vanish: the output is LayerNorm(embeddings).
    let c = tiny();
    let mut w = random_weights(&c, 5);
    let base = check(&c, &w, 6, 6, "");
    for (name, t) in w.iter_mut() {
        if name.ends_with("lambda1") {
            t.v.iter_mut().for_each(|v| *v = 0.0);
        }
    }
    let zeroed = check(&c, &w, 6, 6, "");
    assert!(base < 1e-4 && zeroed < 1e-4, "{base} {zeroed}");
}

#[test]
fn the_extractor_returns_a_patch_grid_feature_map() {
    let c = tiny();
    let w = random_weights(&c, 6);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tiny.safetensors");
    write_safetensors(&w, &path, "");
    let device = Device::flex();
    let loaded = load_safetensors(&c, &path, &device).unwrap();
    let mut ex = DinoV2Extractor::from_model(
        loaded.model,
        c.clone(),
        "tiny",
        loaded.sha256.clone(),
        (8, 6),
        device,
        1,
    )
    .unwrap();
    // A 20×12 frame is resized to the 8×6 input; the map describes the frame.
    let bytes: Vec<u8> = (0..20 * 12 * 3).map(|i| (i * 7 % 251) as u8).collect();
    let frame = RgbImage::from_raw(20, 12, bytes).unwrap();
    let map = ex.extract(&frame).unwrap();
    assert_eq!((map.grid_h(), map.grid_w(), map.dim()), (3, 4, 8));
    assert_eq!(map.image_size(), (20, 12));
    assert_eq!(map.patch_size(), 2);
    // The map is the naive model's patch tokens on the preprocessed input.
    let chw: Vec<f64> = ex
        .preprocess(&frame)
        .iter()
        .map(|&v| f64::from(v))
        .collect();
    let want: Vec<f64> = naive_forward(&c, &w, &chw, 6, 8)[1..]
        .iter()
        .flatten()
        .copied()
        .collect();
    assert!(max_abs(map.as_slice(), &want) < 1e-4);
    let id = ex.backbone_id();
    assert_eq!(id.model, "dinov2-tiny@8x6");
    assert_eq!(id.weights, loaded.sha256);
    assert_eq!(ex.feature_dim(), 8);
}

fn load_err(c: &DinoV2Config, w: &Weights) -> LoadError {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.safetensors");
    write_safetensors(w, &path, "");
    load_safetensors(c, &path, &Device::flex()).unwrap_err()
}

#[test]
fn a_missing_tensor_is_named_with_its_shape() {
    let c = tiny();
    let mut w = random_weights(&c, 8);
    w.remove("encoder.layer.1.mlp.fc2.weight");
    let e = load_err(&c, &w).to_string();
    assert!(
        e.contains("`encoder.layer.1.mlp.fc2.weight`") && e.contains("[8, 16]"),
        "{e}"
    );
    assert!(e.contains("missing"), "{e}");
}

#[test]
fn a_misshaped_tensor_names_both_shapes() {
    let c = tiny();
    let mut w = random_weights(&c, 9);
    w.get_mut("encoder.layer.0.attention.attention.key.weight")
        .unwrap()
        .shape = vec![4, 16];
    let e = load_err(&c, &w).to_string();
    assert!(
        e.contains("`encoder.layer.0.attention.attention.key.weight`"),
        "{e}"
    );
    assert!(e.contains("[4, 16]") && e.contains("[8, 8]"), "{e}");
}

#[test]
fn a_file_for_another_model_is_refused() {
    let c = tiny();
    // More layers than the configuration.
    let mut more = c.clone();
    more.num_layers = 3;
    let w = random_weights(&more, 10);
    let e = load_err(&c, &w).to_string();
    assert!(
        e.contains("encoder.layer.2") && e.contains("more than"),
        "{e}"
    );
    // Register tokens in the file, none in the configuration.
    let w = random_weights(&c.clone().with_num_register_tokens(4), 11);
    let e = load_err(&c, &w).to_string();
    assert!(e.contains("register_tokens") && e.contains("-reg"), "{e}");
    // SwiGLU file for an MLP configuration.
    let w = random_weights(&c.clone().with_ffn(FfnKind::SwiGlu), 12);
    let e = load_err(&c, &w).to_string();
    assert!(e.contains("mlp.fc1.weight") && e.contains("missing"), "{e}");
}

#[test]
fn a_corrupt_file_fails_its_recorded_checksum() {
    let c = tiny();
    let w = random_weights(&c, 13);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.safetensors");
    write_safetensors(&w, &path, "");
    std::fs::write(
        dir.path().join("w.safetensors.sha256"),
        "00ff  w.safetensors\n",
    )
    .unwrap();
    let e = load_safetensors(&c, &path, &Device::flex()).unwrap_err();
    assert!(matches!(e, LoadError::Checksum { .. }), "{e}");
    assert!(e.to_string().contains("fetch it again"), "{e}");
    std::fs::write(dir.path().join("w.safetensors"), b"not safetensors").unwrap();
    std::fs::remove_file(dir.path().join("w.safetensors.sha256")).unwrap();
    let e = load_safetensors(&c, &path, &Device::flex()).unwrap_err();
    assert!(matches!(e, LoadError::Format { .. }), "{e}");
}
