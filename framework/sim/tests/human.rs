//! Human demonstrations: a task's expert program performed by a human hand in place of the
//! spec's robot, recorded as videos without robot state or actions (SKIL-H's human videos).

mod common;

use common::{registry, task_path};
use skil_core::spec::TaskSpec;
use skil_dataset::Dataset;
use skil_sim::{CollectOptions, Embodiment, SimRun, collect};

fn human_registry() -> skil_core::plugin::Registry {
    let r = registry();
    skil_robot_human::register(&r).expect("human-hand registers");
    r
}

#[test]
fn a_human_hand_picks_the_mouse_in_videos_without_state_or_actions() {
    let spec = TaskSpec::load(&task_path("real/pick_mouse.toml")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut run = SimRun::for_embodiment(&spec, &human_registry(), Embodiment::Human).unwrap();
    assert_eq!(
        run.robot_plugin(),
        "franka",
        "the dataset stays the spec robot's"
    );
    let options = CollectOptions {
        episodes: 2,
        ..CollectOptions::default()
    };
    let summary = collect(&spec, &mut run, dir.path(), &options, |_, _, _| {}).unwrap();
    // The pinch carries the mouse onto the mat by contact (the simulator welds nothing), and
    // the success predicate also wants it released there.
    assert_eq!((summary.written, summary.successes), (2, 2), "{summary:?}");

    let data = Dataset::open(dir.path()).unwrap();
    let meta = data.meta();
    assert_eq!(
        (meta.robot.as_str(), meta.dims.state, meta.dims.action),
        ("franka", 8, 8)
    );
    for (i, e) in meta.episodes.iter().enumerate() {
        assert_eq!(e.embodiment, "human");
        assert!(!e.has_state && !e.has_actions && e.success == Some(true));
        let bytes = std::fs::read(dir.path().join(&e.file)).unwrap();
        let file = skil_tensor_io::TensorFile::parse(&bytes).unwrap();
        for (name, present) in [
            ("rgb", true),
            ("depth", true),
            ("seg", true),
            ("state", false),
            ("action", false),
        ] {
            assert_eq!(file.contains(name), present, "episode {i}: `{name}`");
        }
        let ep = data.load_episode(i).unwrap();
        assert_eq!((ep.state_dim(), ep.action_dim()), (0, None));

        // No robot in view: the robot segments are the hand's links, drawn in skin colour.
        let labels = e.labels.as_ref().unwrap();
        let parts: Vec<&str> = labels
            .iter()
            .filter(|l| l.object == "robot")
            .map(|l| l.part.as_str())
            .collect();
        assert!(
            parts.contains(&"thumb") && parts.contains(&"index_finger"),
            "{parts:?}"
        );
        assert!(!parts.iter().any(|p| p.starts_with("panda")), "{parts:?}");
        let palm = labels.ids_of("robot.hand").unwrap();
        let frame = data.camera_frame(i, &ep, ep.frames() / 2, 0.1).unwrap();
        let seg = frame.segmentation.as_ref().unwrap();
        let skin: Vec<[u8; 3]> = seg
            .as_slice()
            .iter()
            .zip(frame.rgb.as_slice().chunks_exact(3))
            .filter(|(id, _)| palm.contains(id))
            .map(|(_, px)| [px[0], px[1], px[2]])
            .collect();
        assert!(skin.len() > 20, "the palm is in view mid-episode");
        let warm = skin.iter().filter(|p| p[0] > p[1] && p[1] > p[2]).count();
        assert!(
            warm * 10 >= skin.len() * 9,
            "skin-coloured: {:?}",
            &skin[..5]
        );
    }
}

#[test]
fn the_human_embodiment_needs_the_hand_plugin_and_names_it() {
    let spec = TaskSpec::load(&task_path("real/pick_mouse.toml")).unwrap();
    let err = SimRun::for_embodiment(&spec, &registry(), Embodiment::Human).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("human-hand") && text.contains("skil-robot-human"),
        "{text}"
    );
    assert!(Embodiment::parse("robot").is_ok());
    assert!(
        Embodiment::parse("cat")
            .unwrap_err()
            .contains("`robot` or `human`")
    );
}
