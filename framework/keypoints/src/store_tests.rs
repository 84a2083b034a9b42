//! Checks of the reference file and the descriptor cache.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::*;
use skil_core::plugin::{BackboneId, FeatureExtractor, PluginResult};
use skil_core::types::{CameraExtrinsics, CameraIntrinsics, FeatureMap, Pixel, RgbImage};
use skil_dataset::{CameraMeta, Dataset, DatasetHeader, DatasetWriter, EpisodeData, EpisodeInfo};

fn backbone(weights: &str) -> BackboneId {
    BackboneId {
        model: "colour-2x2".into(),
        weights: weights.into(),
    }
}

/// Features per 2×2 patch: the mean colour and a constant; counts its calls.
struct CountingColour {
    id: BackboneId,
    calls: Arc<AtomicUsize>,
}

impl FeatureExtractor for CountingColour {
    fn backbone_id(&self) -> BackboneId {
        self.id.clone()
    }
    fn feature_dim(&self) -> usize {
        4
    }
    fn extract(&mut self, image: &RgbImage) -> PluginResult<FeatureMap> {
        self.calls.fetch_add(1, Ordering::SeqCst);
        let (gw, gh) = (image.width() as usize / 2, image.height() as usize / 2);
        let mut data = Vec::with_capacity(gw * gh * 4);
        for gy in 0..gh {
            for gx in 0..gw {
                let mut f = [0.0f32, 0.0, 0.0, 10.0];
                for (dy, dx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                    let c = image.rgb(Pixel::new((2 * gx + dx) as u32, (2 * gy + dy) as u32));
                    for k in 0..3 {
                        f[k] += c[k] as f32 / 4.0;
                    }
                }
                data.extend(f);
            }
        }
        Ok(FeatureMap::new(
            gh,
            gw,
            4,
            2,
            (image.width(), image.height()),
            data,
        )?)
    }
}

const W: u32 = 8;
const H: u32 = 8;

/// An 8×8 grey image with a red 2×2 square whose top-left corner is at `(u, v)`.
fn image_with_square(u: u32, v: u32) -> Vec<u8> {
    let mut rgb = vec![60u8; (W * H * 3) as usize];
    for y in v..v + 2 {
        for x in u..u + 2 {
            let i = ((y * W + x) * 3) as usize;
            rgb[i..i + 3].copy_from_slice(&[250, 10, 10]);
        }
    }
    rgb
}

/// A dataset of `episodes` episodes of 3 frames in which the red square moves right.
fn write_dataset(dir: &Path, episodes: usize, start: u32) {
    let k = CameraIntrinsics::from_fov_y(W, H, 60.0);
    let e = CameraExtrinsics {
        camera_to_base: nalgebra::Isometry3::identity(),
    };
    let header = DatasetHeader::new("00", "t", "franka", CameraMeta::new(&k, &e), 2, 1);
    let mut writer = DatasetWriter::create(dir, header, true).unwrap();
    for ep in 0..episodes {
        let mut data = EpisodeData::new(W, H, 2, Some(1), false);
        for t in 0..3u32 {
            let rgb = image_with_square(start + 2 * t, 2 + ep as u32 * 2);
            data.push_raw(&rgb, &[1.0; 64], None, &[0.0; 2], Some(&[0.0]))
                .unwrap();
        }
        writer
            .write_episode(&data, EpisodeInfo::demo("franka"))
            .unwrap();
    }
}

fn reference_for(ex: &mut CountingColour, pixels: Vec<Pixel>) -> Reference {
    let image = RgbImage::from_raw(W, H, image_with_square(0, 2)).unwrap();
    let map = ex.extract(&image).unwrap();
    Reference::from_feature_map(
        &map,
        pixels,
        ex.backbone_id(),
        Reference::hash_image(&image),
    )
    .unwrap()
}

fn extractor(weights: &str) -> (CountingColour, Arc<AtomicUsize>) {
    let calls = Arc::new(AtomicUsize::new(0));
    (
        CountingColour {
            id: backbone(weights),
            calls: calls.clone(),
        },
        calls,
    )
}

#[test]
fn reference_file_round_trips_and_is_written_atomically() {
    let dir = tempfile::tempdir().unwrap();
    let (mut ex, _) = extractor("w1");
    let reference = reference_for(&mut ex, vec![Pixel::new(1, 3), Pixel::new(6, 6)]);
    let path = dir.path().join(REFERENCE_FILE);
    reference.save(&path).unwrap();
    let loaded = Reference::load(&path).unwrap();
    assert_eq!(loaded, reference);
    assert_eq!(loaded.fingerprint(), reference.fingerprint());
    assert_eq!(loaded.image_size(), (W, H));
    assert_eq!(loaded.backbone(), &backbone("w1"));
    // Equal references give equal bytes, and no temporary file is left behind.
    let first = std::fs::read(&path).unwrap();
    reference.save(&path).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), first);
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names, vec![REFERENCE_FILE.to_string()]);
    // The fingerprint changes with any part of the reference.
    let other = reference_for(&mut ex, vec![Pixel::new(1, 3), Pixel::new(6, 5)]);
    assert_ne!(other.fingerprint(), reference.fingerprint());
}

#[test]
fn reference_file_errors_name_the_file_and_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.safetensors");
    let e = Reference::load(&missing).unwrap_err().to_string();
    assert!(
        e.contains("nope.safetensors") && e.contains("skil reference"),
        "{e}"
    );

    let garbage = dir.path().join("garbage.safetensors");
    std::fs::write(&garbage, b"not a file at all").unwrap();
    let e = Reference::load(&garbage).unwrap_err().to_string();
    assert!(
        e.contains("garbage.safetensors") && e.contains("not a safetensors file"),
        "{e}"
    );

    // A valid safetensors file that is not a reference (e.g. a weights file).
    let weights = dir.path().join("weights.safetensors");
    let mut file = skil_tensor_io::TensorWriter::new();
    file.push("w", &[4], &[0f32; 4]).unwrap();
    std::fs::write(&weights, file.to_bytes().unwrap()).unwrap();
    let e = Reference::load(&weights).unwrap_err().to_string();
    assert!(e.contains("not a reference file"), "{e}");

    // A reference made with other weights loads, and is refused where it is used.
    let (mut ex, _) = extractor("w1");
    let reference = reference_for(&mut ex, vec![Pixel::new(1, 3)]);
    let path = dir.path().join(REFERENCE_FILE);
    reference.save(&path).unwrap();
    let loaded = Reference::load(&path).unwrap();
    let e = loaded.check_backbone(&backbone("w2")).unwrap_err();
    assert!(matches!(e, KeypointError::BackboneMismatch { .. }));
    assert!(e.to_string().contains("skil reference"), "{e}");
}

#[test]
fn descriptor_cache_is_reused_when_the_key_matches_and_recomputed_when_not() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), 2, 0);
    let data = Dataset::open(dir.path()).unwrap();
    let depth = DepthConfig::default();
    let (mut ex, calls) = extractor("w1");
    let reference = reference_for(&mut ex, vec![Pixel::new(1, 3), Pixel::new(6, 6)]);
    calls.store(0, Ordering::SeqCst);

    let mut seen = Vec::new();
    let (cache, status) = DescriptorCache::load_or_compute(
        &data,
        &mut ex,
        &reference,
        &depth,
        0.1,
        &mut |done, total| seen.push((done, total)),
    )
    .unwrap();
    assert_eq!(status, CacheStatus::Computed);
    assert_eq!(calls.load(Ordering::SeqCst), 6);
    assert_eq!(seen.last(), Some(&(6, 6)));
    assert_eq!(cache.episodes().len(), 2);
    assert!(cache.file().starts_with(dir.path().join(cache::CACHE_DIR)));
    assert!(cache.file().is_file());

    // The descriptors equal those of the perception stage run frame by frame.
    let (stage_ex, _) = extractor("w1");
    let mut stage = KeypointPerception::new(Box::new(stage_ex), reference.clone(), depth).unwrap();
    for (i, ep) in cache.episodes().iter().enumerate() {
        let episode = data.load_episode(i).unwrap();
        stage.reset();
        assert_eq!(ep.frames(), 3);
        for t in 0..3 {
            let frame = data.camera_frame(i, &episode, t, 0.1).unwrap();
            let got = stage.process(&frame).unwrap();
            assert_eq!(ep.frame(t), got.described.descriptors);
            assert_eq!(ep.pixels(t), got.matches.pixels());
        }
        // The red reference keypoint follows the square as it moves right by 2 pixels a frame.
        let us: Vec<u32> = (0..3).map(|t| ep.pixels(t)[0].u).collect();
        assert!(us[0] < us[1] && us[1] < us[2], "{us:?}");
    }

    // Same key: reused, no frame recomputed, same content.
    let (again, status) =
        DescriptorCache::load_or_compute(&data, &mut ex, &reference, &depth, 0.1, &mut |_, _| {})
            .unwrap();
    assert_eq!(status, CacheStatus::Reused);
    assert_eq!(calls.load(Ordering::SeqCst), 6);
    assert_eq!(again, cache);

    // Other weights: another key, recomputed (with a reference made with them).
    let (mut ex2, calls2) = extractor("w2");
    let reference2 = reference_for(&mut ex2, vec![Pixel::new(1, 3), Pixel::new(6, 6)]);
    calls2.store(0, Ordering::SeqCst);
    let (c2, status) =
        DescriptorCache::load_or_compute(&data, &mut ex2, &reference2, &depth, 0.1, &mut |_, _| {})
            .unwrap();
    assert_eq!(status, CacheStatus::Computed);
    assert_eq!(calls2.load(Ordering::SeqCst), 6);
    assert_ne!(c2.cache_key(), cache.cache_key());

    // Another reference with the same backbone: another key, recomputed.
    let moved = reference_for(&mut ex, vec![Pixel::new(1, 3), Pixel::new(5, 6)]);
    calls.store(0, Ordering::SeqCst);
    let (c3, status) =
        DescriptorCache::load_or_compute(&data, &mut ex, &moved, &depth, 0.1, &mut |_, _| {})
            .unwrap();
    assert_eq!(status, CacheStatus::Computed);
    assert_eq!(calls.load(Ordering::SeqCst), 6);
    assert_ne!(c3.cache_key(), cache.cache_key());

    // Other depth settings: another key.
    let near = DepthConfig {
        max_depth: 0.5,
        ..depth
    };
    assert_ne!(
        DescriptorCache::key(&ex.backbone_id(), &reference, &near),
        cache.cache_key()
    );

    // The dataset's episodes change under the same key: the cache is stale and recomputed.
    write_dataset(dir.path(), 2, 1);
    let data = Dataset::open(dir.path()).unwrap();
    assert!(
        DescriptorCache::load(&data, &ex.backbone_id(), &reference, &depth)
            .unwrap()
            .is_none()
    );
    calls.store(0, Ordering::SeqCst);
    let (_, status) =
        DescriptorCache::load_or_compute(&data, &mut ex, &reference, &depth, 0.1, &mut |_, _| {})
            .unwrap();
    assert_eq!(status, CacheStatus::Computed);
    assert_eq!(calls.load(Ordering::SeqCst), 6);
}

#[test]
fn descriptor_cache_refuses_a_reference_of_another_backbone_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), 1, 0);
    let data = Dataset::open(dir.path()).unwrap();
    let (mut ex1, _) = extractor("w1");
    let reference = reference_for(&mut ex1, vec![Pixel::new(1, 3)]);
    let (mut ex2, calls) = extractor("w2");
    let e = DescriptorCache::load_or_compute(
        &data,
        &mut ex2,
        &reference,
        &DepthConfig::default(),
        0.1,
        &mut |_, _| {},
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            CacheError::Keypoints {
                source: KeypointError::BackboneMismatch { .. },
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(calls.load(Ordering::SeqCst), 0);
    assert!(!dir.path().join(cache::CACHE_DIR).exists());
}

/// Overwrites the end of episode `index`'s file with zeros, as a disk or copy error would.
fn damage_episode(dir: &Path, index: usize) -> std::path::PathBuf {
    let path = dir.join(skil_dataset::episode_file_name(index));
    let len = std::fs::metadata(&path).unwrap().len();
    let file = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
    file.set_len(len / 2).unwrap();
    path
}

#[test]
fn a_changed_episode_file_is_refused_even_when_the_cache_is_fresh() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), 3, 0);
    let data = Dataset::open(dir.path()).unwrap();
    let depth = DepthConfig::default();
    let (mut ex, calls) = extractor("w1");
    let reference = reference_for(&mut ex, vec![Pixel::new(1, 3)]);
    DescriptorCache::load_or_compute(&data, &mut ex, &reference, &depth, 0.1, &mut |_, _| {})
        .unwrap();
    let damaged = damage_episode(dir.path(), 2);
    calls.store(0, Ordering::SeqCst);
    let e =
        DescriptorCache::load_or_compute(&data, &mut ex, &reference, &depth, 0.1, &mut |_, _| {})
            .unwrap_err()
            .to_string();
    assert!(
        e.contains(&damaged.display().to_string()) && e.contains("sha256"),
        "{e}"
    );
    let e = DescriptorCache::load(&data, &ex.backbone_id(), &reference, &depth).unwrap_err();
    assert!(e.to_string().contains("the file changed"), "{e}");
    assert_eq!(calls.load(Ordering::SeqCst), 0);
}

#[test]
fn every_file_is_checked_before_any_frame_is_described() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), 3, 0);
    let data = Dataset::open(dir.path()).unwrap();
    let (mut ex, calls) = extractor("w1");
    let reference = reference_for(&mut ex, vec![Pixel::new(1, 3)]);
    calls.store(0, Ordering::SeqCst);
    damage_episode(dir.path(), 1);
    damage_episode(dir.path(), 2);
    let e = DescriptorCache::load_or_compute(
        &data,
        &mut ex,
        &reference,
        &DepthConfig::default(),
        0.1,
        &mut |_, _| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("episode_00001") && e.contains("1 other episode files changed too"),
        "{e}"
    );
    // Episode 0 is intact, but nothing was described before the damage was found.
    assert_eq!(calls.load(Ordering::SeqCst), 0);
    assert!(!dir.path().join(cache::CACHE_DIR).exists());
}

#[test]
fn only_new_or_changed_episodes_are_described_again() {
    let dir = tempfile::tempdir().unwrap();
    write_dataset(dir.path(), 2, 0);
    let data = Dataset::open(dir.path()).unwrap();
    let depth = DepthConfig::default();
    let (mut ex, calls) = extractor("w1");
    let reference = reference_for(&mut ex, vec![Pixel::new(1, 3), Pixel::new(6, 6)]);
    DescriptorCache::load_or_compute(&data, &mut ex, &reference, &depth, 0.1, &mut |_, _| {})
        .unwrap();
    // The same two episodes and a third: only the third's 3 frames are described.
    write_dataset(dir.path(), 3, 0);
    let data = Dataset::open(dir.path()).unwrap();
    calls.store(0, Ordering::SeqCst);
    let mut seen = Vec::new();
    let (cache, status) = DescriptorCache::load_or_compute(
        &data,
        &mut ex,
        &reference,
        &depth,
        0.1,
        &mut |done, total| seen.push((done, total)),
    )
    .unwrap();
    assert_eq!(
        status,
        CacheStatus::Updated {
            recomputed: 1,
            reused: 2
        }
    );
    assert_eq!(calls.load(Ordering::SeqCst), 3);
    assert_eq!(seen.last(), Some(&(3, 3)));
    // The result is what describing everything gives, and it is now up to date.
    let other = tempfile::tempdir().unwrap();
    write_dataset(other.path(), 3, 0);
    let fresh = Dataset::open(other.path()).unwrap();
    let all =
        DescriptorCache::compute(&fresh, &mut ex, &reference, &depth, 0.1, &mut |_, _| {}).unwrap();
    assert_eq!(cache.episodes(), all.episodes());
    let (_, status) =
        DescriptorCache::load_or_compute(&data, &mut ex, &reference, &depth, 0.1, &mut |_, _| {})
            .unwrap();
    assert_eq!(status, CacheStatus::Reused);
}
