//! The spec's `[success]` predicates, evaluated on the simulated world: `all` must all hold and,
//! when given, one of `any` must hold.

use crate::spec::{JointLimitSide, Predicate, SuccessSection};
use bevy_ecs::prelude::*;

use crate::contact::is_held;
use crate::error::SimResult;
use crate::view::SceneView;

/// The task's success condition.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SuccessCheck {
    section: SuccessSection,
}

impl SuccessCheck {
    /// The check of a spec's `[success]` (none: never succeeds).
    pub fn new(section: Option<&SuccessSection>) -> Self {
        Self {
            section: section.cloned().unwrap_or_default(),
        }
    }

    /// Whether the spec states any predicate.
    pub fn is_empty(&self) -> bool {
        self.section.all.is_empty() && self.section.any.is_empty()
    }

    /// Whether the condition holds in `world` now.
    pub fn holds(&self, world: &World) -> SimResult<bool> {
        if self.is_empty() {
            return Ok(false);
        }
        for p in &self.section.all {
            if !predicate_holds(world, p)? {
                return Ok(false);
            }
        }
        if self.section.any.is_empty() {
            return Ok(true);
        }
        for p in &self.section.any {
            if predicate_holds(world, p)? {
                return Ok(true);
            }
        }
        Ok(false)
    }

    /// Each predicate with whether it holds, for reports (`all` first, then `any`).
    pub fn explain(&self, world: &World) -> Vec<(String, bool)> {
        self.section
            .all
            .iter()
            .chain(&self.section.any)
            .map(|p| (describe(p), predicate_holds(world, p).unwrap_or(false)))
            .collect()
    }
}

/// One predicate.
pub fn predicate_holds(world: &World, p: &Predicate) -> SimResult<bool> {
    let view = SceneView::new(world);
    Ok(match p {
        Predicate::ObjectInRegion {
            object,
            region,
            margin,
        } => {
            let point = view.frame_pose(object)?.translation.vector;
            let (region_object, _) = region.split_once('.').unwrap_or((region, ""));
            let footprint = view.object(region_object)?.blueprint.footprint;
            let local = view
                .frame_pose(region)?
                .inverse_transform_vector(&(point - view.frame_pose(region)?.translation.vector));
            local.x.abs() <= footprint[0] + margin && local.y.abs() <= footprint[1] + margin
        }
        Predicate::PartInBox { part, min, max } => {
            let p = view.frame_pose(part)?.translation.vector;
            (0..3).all(|i| p[i] >= min[i] && p[i] <= max[i])
        }
        Predicate::JointAbove {
            object,
            joint,
            threshold,
            normalised,
        } => {
            let j = view.joint(object, joint)?;
            let value = if *normalised {
                j.progress()
            } else {
                j.position
            };
            value >= *threshold
        }
        Predicate::JointAtLimit {
            object,
            joint,
            limit,
            tolerance,
        } => {
            let j = view.joint(object, joint)?;
            let end = match limit {
                JointLimitSide::Lower => j.limits[0],
                JointLimitSide::Upper => j.limits[1],
            };
            (j.position - end).abs() <= *tolerance
        }
        Predicate::Lifted { object, height } => {
            let o = view.object(object)?;
            view.frame_pose(object)?.translation.z - o.start.translation.z >= *height
        }
        Predicate::Grasped(o) => is_held(world, o)?,
        Predicate::NotGrasped(o) => !is_held(world, o)?,
    })
}

/// A one-line description of a predicate.
pub fn describe(p: &Predicate) -> String {
    match p {
        Predicate::ObjectInRegion {
            object,
            region,
            margin,
        } => format!("{object} in {region} (margin {margin} m)"),
        Predicate::PartInBox { part, min, max } => format!("{part} in box {min:?}..{max:?}"),
        Predicate::JointAbove {
            object,
            joint,
            threshold,
            normalised,
        } => format!(
            "{object}.{joint} {} ≥ {threshold}",
            if *normalised { "progress" } else { "position" }
        ),
        Predicate::JointAtLimit {
            object,
            joint,
            limit,
            tolerance,
        } => format!("{object}.{joint} within {tolerance} of its {limit:?} limit"),
        Predicate::Lifted { object, height } => format!("{object} lifted by {height} m"),
        Predicate::Grasped(o) => format!("{o} grasped"),
        Predicate::NotGrasped(o) => format!("{o} not grasped"),
    }
}
