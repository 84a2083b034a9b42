//! Physics sanity: resting objects stay, pushed objects fall, joints respect their limits and
//! springs.

use std::sync::Arc;

use bevy_ecs::prelude::*;
use nalgebra::{Isometry3, Vector3};
use rapier3d::prelude::Vector as GVec;
use skil_kinematics::convert_glam::isometry_from_pose;
use toml::Table;

use super::*;
use crate::colour::Rgb;
use crate::objects::category;
use crate::segment::{SegmentKind, SegmentTable};
use crate::step::step_physics;

/// A world with a 1 m × 1 m table whose top is z = 0 and the given physics step.
fn world(dt: f64) -> (World, SegmentTable) {
    let mut w = World::new();
    w.insert_resource(Physics::default());
    w.insert_resource(PhysicsSettings { dt, substeps: 10 });
    let mut segs = SegmentTable::new();
    spawn_table(
        &mut w,
        [1.0, 1.0, 0.04],
        [0.0, 0.0, 0.0],
        Rgb([0.5; 3]),
        &mut segs,
    )
    .unwrap();
    (w, segs)
}

fn add(
    w: &mut World,
    segs: &mut SegmentTable,
    name: &str,
    cat: &str,
    seed: u64,
    pose: Isometry3<f64>,
) -> Entity {
    let bp = category(cat, &Table::new(), "p")
        .unwrap()
        .generate(seed)
        .unwrap();
    spawn_object(w, name, SegmentKind::Object, Arc::new(bp), pose, segs).unwrap()
}

fn run(w: &mut World, seconds: f64) {
    w.insert_resource(StepRequest(seconds));
    step_physics(w);
}

fn root_pose(w: &World, e: Entity) -> Isometry3<f64> {
    let o = w.get::<SceneObject>(e).unwrap();
    isometry_from_pose(w.resource::<Physics>().0.bodies[o.bodies[0]].position())
}

fn joint(w: &mut World, name: &str) -> JointState {
    let mut q = w.query::<&ObjectJoint>();
    let j = q.iter(w).find(|j| j.name == name).unwrap().clone();
    j.state(w.resource::<Physics>()).unwrap()
}

#[test]
fn objects_resting_on_the_table_stay_put() {
    let (mut w, mut segs) = world(0.002);
    let start = [
        (
            "cup",
            Isometry3::new(Vector3::new(-0.2, 0.0, 0.0), Vector3::new(0.0, 0.0, 0.7)),
        ),
        ("mouse", Isometry3::translation(0.15, 0.2, 0.0)),
        ("box", Isometry3::translation(0.2, -0.2, 0.0)),
    ];
    let ents: Vec<Entity> = start
        .iter()
        .map(|(c, p)| add(&mut w, &mut segs, c, c, 0, *p))
        .collect();
    run(&mut w, 2.0);
    for ((c, p0), e) in start.iter().zip(ents) {
        let p = root_pose(&w, e);
        let drift = (p.translation.vector - p0.translation.vector).norm();
        let turn = p.rotation.angle_to(&p0.rotation);
        assert!(
            drift < 2e-3 && turn < 0.02,
            "{c} moved {drift} m, turned {turn} rad"
        );
    }
}

#[test]
fn an_object_pushed_off_the_table_falls() {
    let (mut w, mut segs) = world(0.002);
    let e = add(
        &mut w,
        &mut segs,
        "box",
        "box",
        0,
        Isometry3::translation(0.42, 0.0, 0.0),
    );
    let h = w.get::<SceneObject>(e).unwrap().bodies[0];
    w.resource_mut::<Physics>().0.bodies[h].set_linvel(GVec::new(2.5, 0.0, 0.0), true);
    run(&mut w, 1.0);
    let p = root_pose(&w, e);
    assert!(
        p.translation.z < -0.5,
        "the box is at z = {} after leaving the table",
        p.translation.z
    );
}

#[test]
fn a_lid_stops_at_its_joint_limit_and_friction_holds_it() {
    let (mut w, mut segs) = world(0.002);
    let e = add(
        &mut w,
        &mut segs,
        "laptop",
        "laptop",
        1,
        Isometry3::identity(),
    );
    let start = joint(&mut w, "lid");
    let bp = w.get::<SceneObject>(e).unwrap().blueprint.clone();
    let j = bp.find_joint("lid").unwrap();
    assert!(
        (start.position - j.initial).abs() < 1e-4,
        "{start:?} vs {}",
        j.initial
    );
    // Friction holds the partly open lid against gravity.
    run(&mut w, 0.5);
    let held = joint(&mut w, "lid");
    assert!(
        (held.position - j.initial).abs() < 0.02,
        "the lid sagged from {} to {}",
        j.initial,
        held.position
    );
    // Push the lid open harder than its friction: it opens and stops at the upper limit.
    let lid = w.get::<SceneObject>(e).unwrap().bodies[1];
    let mut max: f64 = 0.0;
    for _ in 0..60 {
        w.resource_mut::<Physics>().0.bodies[lid].add_torque(GVec::new(0.0, 3.0, 0.0), true);
        run(&mut w, 0.02);
        w.resource_mut::<Physics>().0.bodies[lid].reset_torques(true);
        max = max.max(joint(&mut w, "lid").position);
    }
    assert!(
        max <= j.limits[1] + 0.03,
        "lid went to {max} past its limit {}",
        j.limits[1]
    );
    assert!(
        max > j.limits[1] - 0.05,
        "lid only reached {max} of {}",
        j.limits[1]
    );
    // Let go: friction holds it open.
    run(&mut w, 0.5);
    let open = joint(&mut w, "lid").position;
    assert!(open > j.limits[1] - 0.1, "the lid fell back to {open}");
}

#[test]
fn a_pressed_button_springs_back() {
    let (mut w, mut segs) = world(0.0025);
    let e = add(
        &mut w,
        &mut segs,
        "button_box",
        "button_box",
        0,
        Isometry3::identity(),
    );
    assert!(joint(&mut w, "button").position.abs() < 1e-4);
    let button = w.get::<SceneObject>(e).unwrap().bodies[1];
    // A press along +y (into the box) moves the button to its limit and no further.
    let mut max: f64 = 0.0;
    for _ in 0..40 {
        w.resource_mut::<Physics>().0.bodies[button].add_force(GVec::new(0.0, 20.0, 0.0), true);
        run(&mut w, 0.0125);
        max = max.max(joint(&mut w, "button").position);
        w.resource_mut::<Physics>().0.bodies[button].reset_forces(true);
    }
    let s = joint(&mut w, "button");
    assert!(s.progress() > 0.9, "pressed to {s:?}");
    assert!(max <= s.limits[1] + 0.003, "pressed past the limit: {max}");
    run(&mut w, 1.0);
    let s = joint(&mut w, "button");
    assert!(
        s.position < 0.003,
        "the spring did not push the button back: {s:?}"
    );
}

#[test]
fn steps_cover_the_control_period() {
    let s = PhysicsSettings {
        dt: 0.002,
        substeps: 50,
    };
    assert_eq!(s.steps_for(0.1), 50);
    assert_eq!(s.steps_for(0.0001), 1);
    assert_eq!(s.steps_for(0.0), 0);
}

#[test]
fn every_train_and_test_instance_rests_still() {
    for cat in ["cup", "mouse"] {
        for seed in [0u64, 1, 100, 101, 102, 103, 104, 105, 106, 107, 108, 109] {
            let (mut w, mut segs) = world(0.002);
            let p0 = Isometry3::new(Vector3::new(0.0, 0.0, 1e-4), Vector3::new(0.0, 0.0, 0.3));
            let e = add(&mut w, &mut segs, cat, cat, seed, p0);
            run(&mut w, 1.0);
            let p = root_pose(&w, e);
            let drift = (p.translation.vector - p0.translation.vector).norm();
            assert!(
                drift < 2e-3,
                "{cat} instance {seed} drifted {drift} m in 1 s at rest"
            );
        }
    }
}
