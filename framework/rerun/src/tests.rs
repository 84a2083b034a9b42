use nalgebra::Point3;
use skil_core::types::{DescriptorFrame, KeypointDescriptor};

use crate::camera::positions;
use crate::{RerunTarget, paths};

#[test]
fn descriptor_positions_are_the_last_three_values_of_each_token() {
    let d = DescriptorFrame::from_descriptors(&[
        KeypointDescriptor {
            similarity: vec![1.0, 0.5],
            position: Point3::new(0.1, 0.2, 0.3),
        },
        KeypointDescriptor {
            similarity: vec![0.5, 1.0],
            position: Point3::new(-1.0, 2.0, 4.0),
        },
    ])
    .unwrap();
    assert_eq!(positions(&d), vec![[0.1, 0.2, 0.3], [-1.0, 2.0, 4.0]]);
}

#[test]
fn link_names_become_single_path_parts() {
    assert_eq!(paths::link("panda_link0"), "world/robot/panda_link0");
    assert_eq!(
        paths::link("hand/finger left"),
        "world/robot/hand_finger_left"
    );
    assert_eq!(paths::action(3, "executed"), "action/3/executed");
}

#[test]
fn a_bare_address_is_the_viewers_proxy_url() {
    assert_eq!(
        RerunTarget::url("127.0.0.1:9876"),
        "rerun+http://127.0.0.1:9876/proxy"
    );
    assert_eq!(
        RerunTarget::url("rerun+http://host:1/proxy"),
        "rerun+http://host:1/proxy"
    );
}

mod runtime {
    use std::collections::{BTreeMap, BTreeSet};
    use std::path::Path;

    use rerun::RecordingStreamBuilder;
    use rerun::log::{Chunk, LogMsg};
    use skil_core::plugin::{EpisodeSetup, PluginResult, Registry, Split};
    use skil_core::spec::TaskSpec;
    use skil_core::types::{CameraFrame, DescriptorFrame, KeypointDescriptor, Pixel};
    use skil_runtime::{Perception, PerceptionStage};

    use crate::{Layout, Recording};

    /// Two fixed keypoints at fixed pixels: what a perception stage reports, without a backbone.
    struct FixedKeypoints;

    impl Perception for FixedKeypoints {
        fn perceive(&mut self, _frame: &CameraFrame) -> PluginResult<DescriptorFrame> {
            let d = |x: f64| KeypointDescriptor {
                similarity: vec![1.0, 0.0],
                position: nalgebra::Point3::new(x, 0.1, 0.2),
            };
            Ok(DescriptorFrame::from_descriptors(&[d(0.5), d(0.6)]).expect("2×5 descriptors"))
        }
        fn keypoint_pixels(&self) -> Option<Vec<Pixel>> {
            Some(vec![Pixel::new(10, 20), Pixel::new(30, 40)])
        }
    }

    /// Entity path → archetypes, with row counts, of the logged messages (static or not).
    fn logged(msgs: Vec<LogMsg>) -> BTreeMap<String, BTreeMap<String, usize>> {
        let mut out: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
        for msg in msgs {
            let LogMsg::ArrowMsg(_, arrow) = msg else {
                continue;
            };
            let chunk = Chunk::from_arrow_msg(&arrow).expect("a chunk");
            let archetypes: BTreeSet<String> = chunk
                .component_descriptors()
                .filter_map(|d| d.archetype.map(|a| a.short_name().to_string()))
                .collect();
            let entity = chunk.entity_path().to_string();
            for a in archetypes {
                *out.entry(entity.clone()).or_default().entry(a).or_default() += chunk.num_rows();
            }
        }
        out
    }

    #[test]
    fn attached_to_a_runtime_it_logs_every_stream_of_each_tick() {
        let spec = TaskSpec::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tasks/metaworld/button_press.toml"),
        )
        .expect("spec");
        let registry = Registry::new();
        skil_robot_sawyer_sim::register(&registry).expect("sawyer-sim registers");
        let mut run = skil_sim::SimRun::from_spec(&spec, &registry).expect("simulator");
        let (stream, storage) = RecordingStreamBuilder::new("skil")
            .memory()
            .expect("memory sink");
        let recording = Recording::from_stream(stream, Layout::Episodes);
        run.runtime_mut()
            .world_mut()
            .insert_resource(PerceptionStage::new(Box::new(FixedKeypoints)));
        recording.attach(run.runtime_mut());
        let setup = EpisodeSetup {
            seed: 1,
            split: Split::Train,
            situation: 0,
            instance: None,
        };
        run.reset(&setup).expect("reset");
        let ticks = 4;
        for _ in 0..ticks {
            run.runtime_mut().tick();
        }
        recording.finish().expect("flushed");
        let found = logged(storage.take());
        let rows = |entity: &str, archetype: &str| {
            found
                .get(entity)
                .and_then(|a| a.get(archetype))
                .copied()
                .unwrap_or(0)
        };
        for (entity, archetype) in [
            ("/world/camera/image/rgb", "Image"),
            ("/world/camera/image/depth", "DepthImage"),
            ("/world/camera", "Transform3D"),
            ("/world/camera/image/keypoints", "Points2D"),
            ("/world/camera/image/trails", "LineStrips2D"),
            ("/world/keypoints", "Points3D"),
            ("/world/keypoint_trails", "LineStrips3D"),
            ("/action/0/commanded", "Scalars"),
            ("/action/0/executed", "Scalars"),
            ("/guard/verdict", "Scalars"),
        ] {
            assert_eq!(
                rows(entity, archetype),
                ticks,
                "{entity} {archetype}: {found:#?}"
            );
        }
        assert_eq!(rows("/world/camera/image", "Pinhole"), 1, "logged once");
        assert_eq!(
            rows("/episode", "TextLog"),
            1,
            "the start; the episode has not ended"
        );
        let links: Vec<_> = found
            .iter()
            .filter(|(e, a)| e.starts_with("/world/robot/") && a.contains_key("Transform3D"))
            .collect();
        assert!(
            links.len() > 5,
            "every link is placed each tick: {links:#?}"
        );
        assert!(
            found
                .iter()
                .any(|(e, a)| e.starts_with("/world/robot/") && a.contains_key("Cylinders3D")),
            "the links' solids: {found:#?}"
        );
    }
}
