//! Training and runtime see the same observations.
//!
//! An episode of `tasks/real/pick_mouse.toml` runs through the runtime with keypoint perception
//! and a policy that logs every observation window it is given. The episode is recorded, as
//! `skil collect` records demonstrations, and the recording's descriptors are computed the way
//! training computes them (the dataset's descriptor cache). For every tick at which the policy
//! was asked to act, the window it received must be, frame by frame, training's window for the
//! same tick: the descriptors and the robot state of ticks `t − T_o + 1 … t`, the first frame
//! repeated before the episode's start (Diffusion Policy's padding), and the stamps `k · dt`.
//! An off-by-one between what is recorded and what is acted on, a different padding, or a
//! perception path that differs from the cache's would all fail here.

use std::path::Path;
use std::sync::{Arc, Mutex};

use skil_core::plugin::{
    BackboneId, EpisodeSetup, FeatureExtractor, PluginResult, Policy, PolicyInfo, Registry, Split,
};
use skil_core::spec::KeypointSource;
use skil_core::spec::TaskSpec;
use skil_core::types::{ActionChunk, FeatureMap, ObsWindow, Pixel, RgbImage};
use skil_dataset::{CameraMeta, Dataset, DatasetHeader, DatasetWriter, EpisodeInfo};
use skil_keypoints::{
    DepthConfig, DescriptorCache, GroundTruthAnchors, KeypointPerception, Reference,
};
use skil_runtime::{RecordLayout, Runtime, Supplied};
use skil_sim::SimEnvironment;

/// Observation horizon T_o of the policy under test (the task's).
const T_O: usize = 4;
/// Actions per chunk: the policy is asked to act every `EXECUTE` ticks, as SKIL's is.
const EXECUTE: usize = 3;
/// Ticks to run.
const TICKS: usize = 14;

/// A cheap, deterministic backbone: each 14 × 14 patch's mean colour and its centre.
struct PatchColour;

impl FeatureExtractor for PatchColour {
    fn backbone_id(&self) -> BackboneId {
        BackboneId {
            model: "patch-colour@14".into(),
            weights: "none".into(),
        }
    }
    fn feature_dim(&self) -> usize {
        5
    }
    fn extract(&mut self, image: &RgbImage) -> PluginResult<FeatureMap> {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let (gw, gh) = (w / 14, h / 14);
        let mut data = Vec::with_capacity(gw * gh * 5);
        for gy in 0..gh {
            for gx in 0..gw {
                let mut sum = [0.0f32; 3];
                for v in gy * 14..(gy + 1) * 14 {
                    for u in gx * 14..(gx + 1) * 14 {
                        let c = image.rgb(Pixel::new(u as u32, v as u32));
                        for k in 0..3 {
                            sum[k] += f32::from(c[k]) / 255.0;
                        }
                    }
                }
                data.extend(sum.map(|s| 2.0 * s / 196.0 - 1.0));
                data.push((gx as f32 + 0.5) / gw as f32);
                data.push((gy as f32 + 0.5) / gh as f32);
            }
        }
        Ok(FeatureMap::new(gh, gw, 5, 14, (w as u32, h as u32), data)?)
    }
}

/// One call of `act`: the window's frames as (stamp, descriptors, state).
type Window = Vec<(f64, Vec<f32>, Vec<f32>)>;

/// Asks for small absolute TCP moves around the start pose and logs every window it is given.
struct Spy {
    log: Arc<Mutex<Vec<Window>>>,
    start: Option<Vec<f32>>,
    calls: usize,
}

impl Policy for Spy {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: T_O,
            action_horizon: EXECUTE,
            action_dim: 8,
        }
    }
    fn reset(&mut self) {
        self.start = None;
        self.calls = 0;
    }
    fn act(&mut self, obs: &ObsWindow) -> PluginResult<ActionChunk> {
        let window: Window = obs
            .frames()
            .map(|f| {
                let d = f
                    .descriptors
                    .as_ref()
                    .unwrap_or_else(|| panic!("perception ran for frame {}", f.stamp));
                (f.stamp, d.as_slice().to_vec(), f.robot_state.clone())
            })
            .collect();
        self.log.lock().expect("log").push(window);
        let latest = obs.latest().expect("a frame").robot_state.clone();
        let start = self.start.get_or_insert(latest).clone();
        self.calls += 1;
        let mut out = Vec::with_capacity(EXECUTE * 8);
        for k in 0..EXECUTE {
            let s = 0.004 * (self.calls * EXECUTE + k) as f32;
            let mut a = start[..7].to_vec();
            a[0] += s;
            a[1] -= 0.5 * s;
            a.push(0.04);
            out.extend(a);
        }
        Ok(ActionChunk::from_raw(8, out)?)
    }
}

#[test]
fn the_policy_sees_exactly_the_windows_training_builds() {
    windows_match(KeypointSource::Matched);
}

#[test]
fn with_ground_truth_keypoints_too() {
    windows_match(KeypointSource::GroundTruth);
}

fn windows_match(source: KeypointSource) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let registry = Registry::new();
    skil_robot_franka::register(&registry).expect("franka");
    skil_sim::register(&registry).expect("sim");
    let mut spec =
        TaskSpec::load(&root.join("tasks/real/pick_mouse.toml")).unwrap_or_else(|e| panic!("{e}"));
    spec.policy = None;
    let setup = EpisodeSetup {
        seed: 3,
        split: Split::Train,
        situation: 0,
        instance: None,
    };

    // The reference: a few pixels of the mouse on the episode's first frame.
    let mut env = SimEnvironment::from_spec(&spec).unwrap_or_else(|e| panic!("{e}"));
    skil_core::plugin::Environment::reset(&mut env, &setup).expect("reset");
    let first = env.render_frame();
    let seg = first.segmentation.as_ref().expect("segmented");
    let mouse = first
        .labels
        .as_ref()
        .expect("labels")
        .ids_of("mouse")
        .unwrap();
    let pixels: Vec<Pixel> = (0..seg.height())
        .flat_map(|v| (0..seg.width()).map(move |u| Pixel::new(u, v)))
        .filter(|&p| mouse.contains(&seg.id(p)))
        .step_by(17)
        .take(6)
        .collect();
    let mut extractor = PatchColour;
    let features = extractor.extract(&first.rgb).unwrap();
    let reference = Reference::from_feature_map(
        &features,
        pixels,
        extractor.backbone_id(),
        Reference::hash_image(&first.rgb),
    )
    .unwrap();
    let anchors = GroundTruthAnchors::from_reference_frame(reference.pixels(), &first).unwrap();
    let reference = reference
        .with_anchors(anchors)
        .unwrap()
        .with_source(source)
        .unwrap();
    let n = reference.count();

    // The episode through the runtime, recorded.
    let log = Arc::new(Mutex::new(Vec::new()));
    let mut perception = KeypointPerception::new(
        Box::new(PatchColour),
        reference.clone(),
        DepthConfig::default(),
    )
    .unwrap();
    perception
        .process(&first)
        .expect("perception of the first frame");
    perception.reset();
    // The simulator as `skil eval` supplies it (the task names no environment plugin).
    let supplied = Supplied {
        environment: Some(Box::new(
            SimEnvironment::from_spec(&spec).unwrap_or_else(|e| panic!("{e}")),
        )),
        policy: None,
    };
    let mut rt = Runtime::from_spec_with(&spec, &registry, supplied)
        .unwrap_or_else(|e| panic!("{e}"))
        .with_perception(Box::new(perception))
        .with_policy(Box::new(Spy {
            log: log.clone(),
            start: None,
            calls: 0,
        }));
    rt.record_episodes(Some(RecordLayout {
        width: first.rgb.width(),
        height: first.rgb.height(),
        state_dim: 8,
        action_dim: Some(8),
        segmentation: true,
    }));
    rt.reset_episode(setup).expect("reset");
    for _ in 0..TICKS {
        assert!(rt.tick().is_none(), "{:?}", rt.last_rejection());
    }
    let recorded = rt.take_recording().expect("the recording");
    assert_eq!(recorded.frames(), TICKS);

    // Training's descriptors of the recording.
    let dir = tempfile::tempdir().unwrap();
    let header = DatasetHeader::new(
        "consistency",
        &spec.task.name,
        "franka",
        CameraMeta::new(&first.intrinsics, &first.extrinsics),
        8,
        8,
    );
    let mut writer = DatasetWriter::create(dir.path(), header, false).unwrap();
    let info = EpisodeInfo {
        labels: first.labels.as_deref().cloned(),
        ..EpisodeInfo::demo("franka")
    };
    writer.write_episode(&recorded, info).unwrap();
    let data = Dataset::open(dir.path()).unwrap();
    let dt = 1.0 / spec.task.control_hz;
    let cache = DescriptorCache::compute(
        &data,
        &mut PatchColour,
        &reference,
        &DepthConfig::default(),
        dt,
        &mut |_, _| {},
    )
    .unwrap();
    let episode = &cache.episodes()[0];
    let episode_data = data.load_episode(0).unwrap();

    // Every window the policy got is training's window of that tick.
    let windows = log.lock().unwrap().clone();
    assert_eq!(windows.len(), TICKS.div_ceil(EXECUTE), "one call per chunk");
    for (call, window) in windows.iter().enumerate() {
        let tick = call * EXECUTE;
        assert_eq!(window.len(), T_O, "call {call}");
        for (k, (stamp, descriptors, state)) in window.iter().enumerate() {
            let frame = (tick + k + 1).saturating_sub(T_O);
            assert!(
                (stamp - frame as f64 * dt).abs() < 1e-9,
                "call {call}, slot {k}: stamp {stamp}, training's frame {frame}"
            );
            assert_eq!(
                descriptors.as_slice(),
                episode.frame(frame).as_slice(),
                "call {call} (tick {tick}), slot {k}: descriptors of frame {frame}"
            );
            assert_eq!(
                state.as_slice(),
                episode_data.state_at(frame),
                "call {call} (tick {tick}), slot {k}: state of frame {frame}"
            );
        }
    }
    // The robot moved, so the check compared different frames.
    let (a, b) = (episode_data.state_at(0), episode_data.state_at(TICKS - 1));
    assert!((a[0] - b[0]).abs() > 0.01, "{a:?} vs {b:?}");
    assert_eq!(episode.frame(0).count(), n);
}
