//! Ground-truth keypoint tracks in the simulator: anchors taken on one episode's first frame
//! follow their segments into other episodes, where the objects stand elsewhere.
//!
//! The property: a keypoint anchored on the mouse of `tasks/real/pick_mouse.toml` in one episode
//! projects, in another episode's frame (the mouse moved and turned, the robot at home so nothing
//! occludes it), onto a pixel that the segmentation labels as the mouse, and its 3D point agrees
//! with the depth seen at that pixel. Random pixels of the table would not: the test would fail
//! if the anchors ignored the segment's motion.

use std::path::Path;

use skil_core::plugin::{Environment, EpisodeSetup, Split};
use skil_core::spec::TaskSpec;
use skil_core::types::{CameraFrame, Pixel};
use skil_keypoints::GroundTruthAnchors;
use skil_sim::SimEnvironment;

fn frame_of(env: &mut SimEnvironment, seed: u64) -> CameraFrame {
    env.reset(&EpisodeSetup {
        seed,
        split: Split::Train,
        situation: 0,
        instance: None,
    })
    .expect("reset");
    env.render_frame()
}

/// Every `step`-th pixel of `frame` whose segment belongs to `object`.
fn pixels_on(frame: &CameraFrame, object: &str, step: usize) -> Vec<Pixel> {
    let seg = frame.segmentation.as_ref().expect("the simulator segments");
    let labels = frame.labels.as_ref().expect("the simulator labels");
    let ids = labels.ids_of(object).expect("object in scene");
    (0..seg.height())
        .flat_map(|v| (0..seg.width()).map(move |u| Pixel::new(u, v)))
        .filter(|&p| ids.contains(&seg.id(p)))
        .step_by(step)
        .collect()
}

#[test]
fn anchors_follow_their_segment_into_another_episode() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let spec =
        TaskSpec::load(&root.join("tasks/real/pick_mouse.toml")).unwrap_or_else(|e| panic!("{e}"));
    let mut env = SimEnvironment::from_spec(&spec).unwrap_or_else(|e| panic!("{e}"));

    let reference = frame_of(&mut env, 1);
    assert!(
        reference.segment_poses.is_some(),
        "the simulator reports poses"
    );
    let pixels = pixels_on(&reference, "mouse", 7);
    assert!(pixels.len() >= 10, "{} mouse pixels", pixels.len());
    let anchors = GroundTruthAnchors::from_reference_frame(&pixels, &reference).unwrap();
    assert!(
        anchors
            .anchors()
            .iter()
            .all(|a| a.segment.object == "mouse")
    );

    // On the reference frame itself the tracks are the reference pixels.
    let here = anchors.positions(&reference).unwrap();
    assert_eq!(GroundTruthAnchors::project(&reference, &here), pixels);

    for seed in [2, 3, 4] {
        let frame = frame_of(&mut env, seed);
        let seg = frame.segmentation.as_ref().unwrap();
        let mouse = frame.labels.as_ref().unwrap().ids_of("mouse").unwrap();
        let points = anchors.positions(&frame).unwrap();
        let projected = GroundTruthAnchors::project(&frame, &points);
        let mut on_mouse = 0;
        let mut errors = Vec::new();

        for (point, &p) in points.iter().zip(&projected) {
            if !mouse.contains(&seg.id(p)) {
                continue;
            }
            on_mouse += 1;
            // Where the anchor is visible, the camera sees the mouse's surface at the anchor.
            let seen = frame.point_in_base(p).expect("depth on the mouse");
            errors.push((seen - point).norm());
        }
        // Whole-pixel rounding (≈ 2.7 mm across at this range) moves the seen point along the
        // mouse's slopes, and anchors the turned mouse hides behind its own dome are seen further
        // off; but the typical error is millimetres, where anchors that ignored the mouse's
        // motion (up to 20 cm and 90° between episodes) would be centimetres off.
        errors.sort_by(f64::total_cmp);
        let median = errors[errors.len() / 2];
        assert!(median < 0.006, "seed {seed}: median error {median} m");
        // Rounding to whole pixels puts a few border points just off the mouse.
        assert!(
            on_mouse * 10 >= points.len() * 9,
            "seed {seed}: {on_mouse} of {} tracks land on the mouse",
            points.len()
        );
    }
}
