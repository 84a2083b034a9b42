//! The simulator's checks of its sections, run after they parse: numbers within the framework's
//! [`limits`], unique object names, and every object, part and joint name the expert, the
//! success predicates and the keypoint mask use must be an object of `[scene]`. Errors are
//! located in the spec's files as the framework's own checks are ([`SpecChecks`]).

use std::collections::BTreeSet;

use skil_core::spec::limits;
use skil_core::spec::{SpecChecks, SpecError, TaskSpec};

use super::{ColourSpec, Predicate, SceneSection, SimSpec};

/// Every problem of the simulator's sections of `spec`.
pub(super) fn check(spec: &TaskSpec, sim: &SimSpec) -> Vec<SpecError> {
    let mut e = SpecChecks::new(spec);
    let objects: BTreeSet<&str> = sim
        .scene
        .iter()
        .flat_map(|s| s.objects.iter().map(|o| o.name.as_str()))
        .collect();
    if let Some(scene) = &sim.scene {
        check_scene(&mut e, scene);
    }
    // Only cross-check object names when the spec has a scene to refer to.
    let object_known = |e: &mut SpecChecks, frame: &str, key: &str| {
        if sim.scene.is_none() {
            return;
        }
        let object = frame.split('.').next().unwrap_or(frame);
        if !objects.contains(object) {
            let known: Vec<&str> = objects.iter().copied().collect();
            e.add(
                key,
                format!(
                    "no object named `{object}` in [scene] (objects: {})",
                    if known.is_empty() {
                        "none".into()
                    } else {
                        known.join(", ")
                    }
                ),
            );
        }
    };
    if let Some(expert) = &sim.expert {
        if let Some(noise) = &expert.noise {
            e.within(
                noise.position,
                limits::EXPERT_NOISE,
                "expert.noise.position",
            );
        }
        for (i, ph) in expert.phase.iter().enumerate() {
            let key = format!("expert.phase[{i}]");
            let acts = ph.move_to.is_some() as u8 + ph.move_by.is_some() as u8;
            e.require(
                acts <= 1,
                &key,
                format!(
                    "phase `{}` has both move_to and move_by; use one per phase",
                    ph.name
                ),
            );
            e.require(
                acts + ph.gripper.is_some() as u8 + ph.wait.is_some() as u8 >= 1,
                &key,
                format!(
                    "phase `{}` does nothing: give it move_to, move_by, gripper or wait",
                    ph.name
                ),
            );
            if let Some(m) = &ph.move_to {
                object_known(&mut e, &m.frame, &format!("{key}.move_to.frame"));
                e.within_each(&m.offset, limits::OFFSET, &format!("{key}.move_to.offset"));
                e.within(
                    m.yaw_deg,
                    limits::YAW_DEG,
                    &format!("{key}.move_to.yaw_deg"),
                );
            }
            if let Some(by) = &ph.move_by {
                e.within_each(by, limits::OFFSET, &format!("{key}.move_by"));
            }
            if let Some(s) = ph.speed {
                e.within(s, limits::TCP_SPEED, &format!("{key}.speed"));
            }
            if let Some(tol) = ph.tolerance {
                e.within(tol, limits::TOLERANCE, &format!("{key}.tolerance"));
            }
            if let Some(w) = &ph.wait {
                e.require(
                    w.timeout_steps >= 1,
                    &format!("{key}.wait.timeout_steps"),
                    "must be ≥ 1",
                );
                if let Some(obj) = &w.object {
                    object_known(&mut e, obj, &format!("{key}.wait.object"));
                }
            }
        }
    }
    if let Some(success) = &sim.success {
        e.require(
            !(success.all.is_empty() && success.any.is_empty()),
            "success",
            "needs at least one predicate in `all` or `any`",
        );
        for (list, preds) in [("all", &success.all), ("any", &success.any)] {
            for (i, p) in preds.iter().enumerate() {
                let key = format!("success.{list}[{i}]");
                for (obj, sub) in predicate_objects(p) {
                    object_known(&mut e, obj, &format!("{key}.{sub}"));
                }
                predicate_numbers(&mut e, p, &key);
            }
        }
    }
    if let Some(mask) = spec.keypoints.as_ref().and_then(|k| k.mask.as_ref()) {
        for (i, obj) in mask
            .params
            .get("objects")
            .and_then(|v| v.as_array())
            .into_iter()
            .flatten()
            .enumerate()
        {
            if let Some(name) = obj.as_str() {
                object_known(&mut e, name, &format!("keypoints.mask.objects[{i}]"));
            }
        }
    }
    e.into_errors()
}

/// The components of an RGB colour at `key` lie in [0, 1].
fn colour(e: &mut SpecChecks, c: &Option<ColourSpec>, key: &str) {
    if let Some(ColourSpec::Rgb(rgb)) = c {
        e.within_each(rgb, limits::UNIT_INTERVAL, key);
    }
}

fn check_scene(e: &mut SpecChecks, scene: &SceneSection) {
    colour(e, &scene.background, "scene.background");
    if let Some(t) = &scene.table {
        e.within_each(&t.size, limits::SIZE, "scene.table.size");
        if let Some(p) = &t.position {
            e.within_each(p, limits::COORDINATE, "scene.table.position");
        }
        colour(e, &t.colour, "scene.table.colour");
    }
    if let Some(p) = &scene.physics {
        e.within(p.dt, limits::PHYSICS_STEP, "scene.physics.dt");
        e.require(p.substeps >= 1, "scene.physics.substeps", "must be ≥ 1");
    }
    let mut seen = BTreeSet::new();
    for (i, o) in scene.objects.iter().enumerate() {
        let key = format!("scene.objects[{i}]");
        e.require(
            seen.insert(o.name.as_str()),
            &format!("{key}.name"),
            format!("object name `{}` is used twice", o.name),
        );
        e.require(
            !o.name.contains('.') && !o.name.is_empty(),
            &format!("{key}.name"),
            "object names must be non-empty and contain no `.` (it separates object and part)",
        );
        if let Some(p) = &o.position {
            e.range(p.x, limits::COORDINATE, &format!("{key}.position.x"));
            e.range(p.y, limits::COORDINATE, &format!("{key}.position.y"));
            if let Some(z) = p.z {
                e.range(z, limits::COORDINATE, &format!("{key}.position.z"));
            }
        }
        if let Some(y) = o.yaw_deg {
            e.range(y, limits::YAW_DEG, &format!("{key}.yaw_deg"));
        }
        let overlap: Vec<u64> = o
            .train_instances
            .iter()
            .filter(|s| o.test_instances.contains(s))
            .copied()
            .collect();
        e.require(
            overlap.is_empty(),
            &format!("{key}.test_instances"),
            format!("instances {overlap:?} are in both the train and the test set"),
        );
    }
    for (k, s) in &scene.situations {
        let key = format!("scene.situations.{k}");
        e.require(
            matches!(k.as_str(), "0" | "1" | "2" | "3"),
            &key,
            format!("situations are numbered 0–3 as in the paper, found `{k}`"),
        );
        colour(e, &s.table_colour, &format!("{key}.table_colour"));
        colour(e, &s.background, &format!("{key}.background"));
    }
}

/// The numbers of a success predicate at `key` (`success.all[i]`); the variant is the key of
/// the predicate's table.
fn predicate_numbers(e: &mut SpecChecks, p: &Predicate, key: &str) {
    match p {
        Predicate::ObjectInRegion { margin, .. } => {
            e.within(
                *margin,
                limits::DISTANCE,
                &format!("{key}.object_in_region.margin"),
            );
        }
        Predicate::PartInBox { min, max, .. } => {
            e.boxed(min, max, &format!("{key}.part_in_box"), false);
        }
        Predicate::JointAbove {
            threshold,
            normalised,
            ..
        } => {
            let limit = if *normalised {
                limits::UNIT_INTERVAL
            } else {
                limits::JOINT_VALUE
            };
            e.within(*threshold, limit, &format!("{key}.joint_above.threshold"));
        }
        Predicate::JointAtLimit { tolerance, .. } => {
            e.within(
                *tolerance,
                limits::DISTANCE,
                &format!("{key}.joint_at_limit.tolerance"),
            );
        }
        Predicate::Lifted { height, .. } => {
            e.within(*height, limits::SIZE, &format!("{key}.lifted.height"));
        }
        Predicate::Grasped(_) | Predicate::NotGrasped(_) => {}
    }
}

fn predicate_objects(p: &Predicate) -> Vec<(&str, &'static str)> {
    match p {
        Predicate::ObjectInRegion { object, region, .. } => {
            vec![(object.as_str(), "object"), (region.as_str(), "region")]
        }
        Predicate::PartInBox { part, .. } => vec![(part.as_str(), "part")],
        Predicate::JointAbove { object, .. }
        | Predicate::JointAtLimit { object, .. }
        | Predicate::Lifted { object, .. } => vec![(object.as_str(), "object")],
        Predicate::Grasped(o) => vec![(o.as_str(), "grasped")],
        Predicate::NotGrasped(o) => vec![(o.as_str(), "not_grasped")],
    }
}
