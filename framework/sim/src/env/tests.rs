use std::path::{Path, PathBuf};

use skil_core::plugin::{Environment, EpisodeSetup, Split};
use skil_core::spec::TaskSpec;

use super::*;

fn task(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tasks")
        .join(rel)
}

const TASKS: [&str; 5] = [
    "real/pick_mouse.toml",
    "real/grasp_cup_handle.toml",
    "real/grasp_cup_wall.toml",
    "metaworld/button_press.toml",
    "dexart/laptop.toml",
];

fn setup(seed: u64, split: Split, situation: u8) -> EpisodeSetup {
    EpisodeSetup {
        seed,
        split,
        situation,
        instance: None,
    }
}

fn env_of(rel: &str) -> SimEnvironment {
    let spec = TaskSpec::load(&task(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"));
    SimEnvironment::from_spec(&spec).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

#[test]
fn every_task_builds_renders_and_settles() {
    for rel in TASKS {
        let mut env = env_of(rel);
        for split in [Split::Train, Split::Test] {
            env.reset(&setup(3, split, 0)).unwrap();
            let f = env.render().unwrap();
            f.check().unwrap();
            // Every task object is in view.
            let seg = f.segmentation.as_ref().unwrap();
            for o in env.scene().objects() {
                let ids = env.segments().ids_of(&o.name).unwrap();
                let seen = seg.as_slice().iter().filter(|id| ids.contains(id)).count();
                assert!(seen > 20, "{rel}: {} covers {seen} pixels", o.name);
            }
            let before: Vec<_> = env
                .scene()
                .objects()
                .iter()
                .map(|o| env.scene().frame_pose(&o.name).unwrap())
                .collect();
            for _ in 0..10 {
                env.step(0.1).unwrap();
            }
            assert!(!env.status().unwrap().failed, "{rel}: an object fell");
            for (o, p0) in env.scene().objects().iter().zip(before) {
                let p = env.scene().frame_pose(&o.name).unwrap();
                let drift = (p.translation.vector - p0.translation.vector).norm();
                assert!(drift < 5e-3, "{rel}: {} drifted {drift} m at rest", o.name);
            }
        }
    }
}

#[test]
fn same_seed_same_frames_other_seed_other_scene() {
    let mut a = env_of("real/grasp_cup_handle.toml");
    let mut b = env_of("real/grasp_cup_handle.toml");
    let frames = |env: &mut SimEnvironment, seed| {
        env.reset(&setup(seed, Split::Train, 3)).unwrap();
        let f0 = env.render().unwrap();
        env.step(0.1).unwrap();
        (f0, env.render().unwrap())
    };
    let (a0, a1) = frames(&mut a, 11);
    let (b0, b1) = frames(&mut b, 11);
    assert_eq!(a0, b0);
    assert_eq!(a1, b1);
    let (c0, _) = frames(&mut a, 12);
    assert_ne!(a0.rgb, c0.rgb);
}

#[test]
fn splits_use_their_instances() {
    let mut env = env_of("real/grasp_cup_handle.toml");
    for seed in 0..8 {
        env.reset(&setup(seed, Split::Train, 0)).unwrap();
        let train = env.current().instances[0].1;
        assert!([0, 1].contains(&train), "train instance {train}");
        env.reset(&setup(seed, Split::Test, 0)).unwrap();
        let test = env.current().instances[0].1;
        assert!((100..110).contains(&test), "test instance {test}");
    }
}

#[test]
fn situations_add_distractors_and_change_colours() {
    let mut env = env_of("real/pick_mouse.toml");
    env.reset(&setup(5, Split::Train, 0)).unwrap();
    let plain = env.current().clone();
    let pose0 = env.scene().frame_pose("mouse").unwrap();
    env.reset(&setup(5, Split::Train, 1)).unwrap();
    let distractors = env
        .segments()
        .iter()
        .filter(|s| s.kind == crate::segment::SegmentKind::Distractor)
        .count();
    assert_eq!(distractors, 3);
    // The same episode seed puts the task objects at the same poses in every situation.
    let pose1 = env.scene().frame_pose("mouse").unwrap();
    assert!((pose0.translation.vector - pose1.translation.vector).norm() < 1e-9);
    env.reset(&setup(5, Split::Train, 2)).unwrap();
    let table = |b: &crate::scene::BuiltScene| b.segments.get(1).unwrap().colour;
    assert_ne!(table(env.current()), table(&plain));
    assert_ne!(env.current().background, plain.background);
}

fn spec_of(extra: &str) -> TaskSpec {
    let text = format!(
        r#"[task]
name = "t"
[robot]
plugin = "franka"
[camera]
width = 32
height = 24
fov_y_deg = 50.0
position = [1.0, 0.0, 0.8]
look_at = [0.5, 0.0, 0.0]
[scene]
table = {{ size = [1.0, 1.0, 0.04] }}
{extra}"#
    );
    TaskSpec::parse_str(&text, Path::new("bad.toml")).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn bad_names_are_located_errors() {
    let spec = spec_of("[[scene.objects]]\nname = \"cup\"\ncategory = \"mug\"\n");
    let err = SimEnvironment::from_spec(&spec).unwrap_err().to_string();
    assert!(err.starts_with("bad.toml:15"), "{err}");
    assert!(
        err.contains("`scene.objects[0].category`: unknown object category `mug`"),
        "{err}"
    );

    let spec = spec_of(
        "[[scene.objects]]\nname = \"cup\"\ncategory = \"cup\"\n\
         [[expert.phase]]\nname = \"go\"\nmove_to = { frame = \"cup.spout\" }\n",
    );
    let err = SimEnvironment::from_spec(&spec).unwrap_err().to_string();
    assert!(
        err.contains("`expert.phase[0].move_to.frame`: frame `cup.spout` does not exist (known: body, handle, rim)"),
        "{err}"
    );

    let spec = spec_of(
        "[[scene.objects]]\nname = \"l\"\ncategory = \"laptop\"\n\
         [success]\nall = [{ joint_above = { object = \"l\", joint = \"door\", threshold = 0.5 } }]\n",
    );
    let err = SimEnvironment::from_spec(&spec).unwrap_err().to_string();
    assert!(
        err.contains("joint `l.door` does not exist (known: lid)"),
        "{err}"
    );
}

#[test]
fn a_camera_looking_at_nothing_is_an_error() {
    let text = r#"[task]
name = "t"
[robot]
plugin = "franka"
[camera]
width = 32
height = 24
fov_y_deg = 50.0
position = [1.0, 0.0, 0.8]
look_at = [2.0, 0.0, 1.5]
[scene]
table = { size = [1.0, 1.0, 0.04] }
"#;
    let spec = TaskSpec::parse_str(text, Path::new("sky.toml")).unwrap();
    let err = SimEnvironment::from_spec(&spec).unwrap_err().to_string();
    assert!(err.starts_with("sky.toml:10"), "{err}");
    assert!(
        err.contains("`camera.look_at`: the camera sees nothing of the scene"),
        "{err}"
    );
}

#[test]
fn a_named_instance_replaces_the_drawn_one_and_keeps_the_seeds_poses() {
    let mut env = env_of("real/grasp_cup_handle.toml");
    let cup_pose = |env: &SimEnvironment| env.scene().frame_pose("cup").unwrap().translation;
    env.reset(&setup(7, Split::Test, 0)).unwrap();
    let drawn = cup_pose(&env);
    // The test split lists cups 100–109: index 3 is cup 103, index 13 wraps to it too.
    for index in [3, 13] {
        env.reset(&EpisodeSetup {
            instance: Some(index),
            ..setup(7, Split::Test, 0)
        })
        .unwrap();
        assert_eq!(env.current().instances[0], ("cup".to_string(), 103));
        assert_eq!(cup_pose(&env), drawn, "the instance changed the poses");
    }
}
