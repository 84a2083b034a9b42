//! Semantic checks run after parsing: counts, horizons, sizes, ranges, cross-references between
//! sections, referenced files, and plugin names.

use std::path::Path;

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::limits::{self, Limit};
use super::{CameraSection, SpecError, TaskSpec};
use crate::types::{CameraExtrinsics, CameraIntrinsics};

/// Collects errors located in the spec's files: the checks of the framework's sections, and of
/// an environment's own sections (the simulator checks `[scene]` with it).
pub struct SpecChecks<'a> {
    spec: &'a TaskSpec,
    list: Vec<SpecError>,
}

/// The framework's name inside this module.
type Errors<'a> = SpecChecks<'a>;

impl<'a> SpecChecks<'a> {
    /// No errors yet, about `spec`.
    pub fn new(spec: &'a TaskSpec) -> Self {
        Self {
            spec,
            list: Vec::new(),
        }
    }

    /// The errors found.
    pub fn into_errors(self) -> Vec<SpecError> {
        self.list
    }

    /// An error about `key` (a dotted path).
    pub fn add(&mut self, key: &str, message: impl Into<String>) {
        self.list.push(self.spec.error_at(key, message));
    }

    /// An error about `key` unless `ok`.
    pub fn require(&mut self, ok: bool, key: &str, message: impl Into<String>) {
        if !ok {
            self.add(key, message);
        }
    }

    /// `value` at `key` must lie within `limit`.
    pub fn within(&mut self, value: f64, limit: Limit, key: &str) {
        self.require(
            limit.contains(value),
            key,
            format!("must lie in {limit}, found {value}"),
        );
    }

    /// Every component of the vector at `key` must lie within `limit` (errors name the index).
    pub fn within_each(&mut self, values: &[f64], limit: Limit, key: &str) -> bool {
        let before = self.list.len();
        for (i, v) in values.iter().enumerate() {
            self.within(*v, limit, &format!("{key}[{i}]"));
        }
        self.list.len() == before
    }

    /// A `[min, max]` range at `key`: both ends within `limit`, and min ≤ max.
    pub fn range(&mut self, r: [f64; 2], limit: Limit, key: &str) {
        if self.within_each(&r, limit, key) {
            self.require(
                r[0] <= r[1],
                key,
                format!(
                    "expected [min, max] with min ≤ max, found [{}, {}]",
                    r[0], r[1]
                ),
            );
        }
    }

    /// An axis-aligned box of the base frame at `key`: corners within [`limits::COORDINATE`]
    /// and min ≤ max on every axis.
    pub fn boxed(&mut self, min: &[f64; 3], max: &[f64; 3], key: &str, strict: bool) {
        let ok_min = self.within_each(min, limits::COORDINATE, &format!("{key}.min"));
        let ok_max = self.within_each(max, limits::COORDINATE, &format!("{key}.max"));
        if ok_min && ok_max {
            let ordered = (0..3).all(|k| {
                if strict {
                    min[k] < max[k]
                } else {
                    min[k] <= max[k]
                }
            });
            self.require(
                ordered,
                key,
                format!(
                    "min must be {} max on every axis, found min {min:?} max {max:?}",
                    if strict { "<" } else { "≤" }
                ),
            );
        }
    }
}

/// Checks that need no plugin registry.
pub(super) fn structure(spec: &TaskSpec) -> Vec<SpecError> {
    let mut e = Errors::new(spec);
    let t = &spec.task;
    e.require(!t.name.trim().is_empty(), "task.name", "must not be empty");
    e.require(t.max_steps >= 1, "task.max_steps", "must be ≥ 1, found 0");
    e.within(t.control_hz, limits::CONTROL_RATE, "task.control_hz");
    e.require(
        !spec.robot.plugin.is_empty(),
        "robot.plugin",
        "must name a robot plugin",
    );

    if let Some(cam) = &spec.camera {
        camera(&mut e, cam);
    }
    if let Some(kp) = &spec.keypoints {
        e.require(
            kp.count >= 1,
            "keypoints.count",
            "must be ≥ 1 (the paper uses 10–30 keypoints)",
        );
        if let Some(p) = kp
            .mask
            .as_ref()
            .and_then(|m| m.params.get("path"))
            .and_then(|v| v.as_str())
        {
            file_exists(&mut e, spec, Path::new(p), "keypoints.mask.path");
        }
        if let Some(r) = &kp.reference {
            let sources =
                r.image.is_some() as u8 + r.episode.is_some() as u8 + r.render_seed.is_some() as u8;
            e.require(
                sources == 1,
                "keypoints.reference",
                "give exactly one of `image`, `episode` (with optional `frame`) or `render_seed`",
            );
            e.require(
                r.frame.is_none() || r.episode.is_some(),
                "keypoints.reference.frame",
                "`frame` needs `episode`",
            );
            if let Some(img) = &r.image {
                file_exists(&mut e, spec, img, "keypoints.reference.image");
            }
        }
    }
    if let Some(p) = &spec.policy {
        e.require(p.obs_horizon >= 1, "policy.obs_horizon", "must be ≥ 1");
        e.require(
            p.action_horizon >= 1,
            "policy.action_horizon",
            "must be ≥ 1",
        );
        e.require(
            p.prediction_horizon >= 1,
            "policy.prediction_horizon",
            "must be ≥ 1",
        );
        e.require(
            p.action_horizon <= p.prediction_horizon,
            "policy.action_horizon",
            format!(
                "action horizon {} exceeds the prediction horizon {}",
                p.action_horizon, p.prediction_horizon
            ),
        );
        if p.obs_horizon >= 1 && p.action_horizon <= p.prediction_horizon {
            // The executed slice is [T_o − 1, T_o − 1 + T_a) of the predicted horizon.
            e.require(
                p.obs_horizon - 1 + p.action_horizon <= p.prediction_horizon,
                "policy.prediction_horizon",
                format!(
                    "the executed actions [T_o−1, T_o−1+T_a) = [{}, {}) do not fit in the prediction horizon {}",
                    p.obs_horizon - 1,
                    p.obs_horizon - 1 + p.action_horizon,
                    p.prediction_horizon
                ),
            );
        }
        if let Some(preset) = &p.preset {
            e.require(
                matches!(preset.as_str(), "cpu" | "paper"),
                "policy.preset",
                format!("expected \"cpu\" or \"paper\", found \"{preset}\""),
            );
        }
        if let Some(tr) = &p.train {
            e.require(tr.demos >= 1, "policy.train.demos", "must be ≥ 1");
            e.require(tr.epochs >= 1, "policy.train.epochs", "must be ≥ 1");
            e.require(tr.batch_size >= 1, "policy.train.batch_size", "must be ≥ 1");
            e.require(
                tr.checkpoint_every >= 1,
                "policy.train.checkpoint_every",
                "must be ≥ 1",
            );
            e.within(tr.lr, limits::LEARNING_RATE, "policy.train.lr");
            e.within(
                tr.weight_decay,
                limits::WEIGHT_DECAY,
                "policy.train.weight_decay",
            );
            e.within(
                tr.validation_fraction,
                limits::VALIDATION_FRACTION,
                "policy.train.validation_fraction",
            );
        }
        if let Some(ev) = &p.eval {
            e.require(
                ev.episodes_per_instance >= 1,
                "policy.eval.episodes_per_instance",
                "must be ≥ 1",
            );
            e.require(
                ev.ensemble.is_none(),
                "policy.eval.ensemble",
                "is not read by any policy: the test-time ensemble is the policy's own \
                 `[policy.params] ensemble` (skil, skil-h; a checkpoint evaluated with another \
                 value than it was trained with needs `--allow-spec-change`); move the value \
                 there or remove it",
            );
        }
    }
    if let Some(s) = &spec.safety {
        if let Some(ws) = &s.workspace {
            e.boxed(&ws.min, &ws.max, "safety.workspace", true);
        }
        e.within(s.margin, limits::SAFETY_MARGIN, "safety.margin");
        if let Some(v) = s.max_ee_speed {
            e.within(v, limits::TCP_SPEED, "safety.max_ee_speed");
        }
        if let Some(v) = s.max_joint_speed {
            e.within(v, limits::JOINT_SPEED, "safety.max_joint_speed");
        }
        for (i, o) in s.obstacles.iter().enumerate() {
            // The variant is the obstacle's table key: `{ box = { size = … } }`.
            let at =
                |variant: &str, field: &str| format!("safety.obstacles[{i}].{variant}.{field}");
            match o {
                super::Obstacle::Box {
                    size,
                    position,
                    rpy,
                } => {
                    e.within_each(size, limits::SIZE, &at("box", "size"));
                    e.within_each(position, limits::COORDINATE, &at("box", "position"));
                    e.within_each(rpy, limits::ANGLE_RAD, &at("box", "rpy"));
                }
                super::Obstacle::Sphere { radius, position } => {
                    e.within(*radius, limits::SIZE, &at("sphere", "radius"));
                    e.within_each(position, limits::COORDINATE, &at("sphere", "position"));
                }
                super::Obstacle::Cylinder {
                    radius,
                    length,
                    position,
                    rpy,
                } => {
                    e.within(*radius, limits::SIZE, &at("cylinder", "radius"));
                    e.within(*length, limits::SIZE, &at("cylinder", "length"));
                    e.within_each(position, limits::COORDINATE, &at("cylinder", "position"));
                    e.within_each(rpy, limits::ANGLE_RAD, &at("cylinder", "rpy"));
                }
            }
        }
    }
    e.list
}

fn camera(e: &mut Errors, cam: &CameraSection) {
    e.require(
        cam.width > 0,
        "camera.width",
        "image width must be > 0 pixels",
    );
    e.require(
        cam.height > 0,
        "camera.height",
        "image height must be > 0 pixels",
    );
    match (&cam.fov_y_deg, &cam.intrinsics) {
        (Some(f), None) => e.within(*f, limits::FIELD_OF_VIEW, "camera.fov_y_deg"),
        (None, Some(k)) => {
            e.within(k.fx, limits::FOCAL_LENGTH, "camera.intrinsics.fx");
            e.within(k.fy, limits::FOCAL_LENGTH, "camera.intrinsics.fy");
            // The principal point lies on the image.
            let cx = Limit::closed(0.0, f64::from(cam.width), "px");
            let cy = Limit::closed(0.0, f64::from(cam.height), "px");
            e.within(k.cx, cx, "camera.intrinsics.cx");
            e.within(k.cy, cy, "camera.intrinsics.cy");
        }
        _ => e.add("camera", "give exactly one of `fov_y_deg` or `intrinsics`"),
    }
    match (&cam.position, &cam.look_at, &cam.pose) {
        (Some(eye), Some(at), None) => {
            let ok = e.within_each(eye, limits::COORDINATE, "camera.position")
                & e.within_each(at, limits::COORDINATE, "camera.look_at");
            e.require(
                !ok || camera_model(cam).is_some(),
                "camera.look_at",
                "the camera looks at its own position, or straight along `up`",
            );
        }
        (None, None, Some(p)) => {
            e.within_each(&p.position, limits::COORDINATE, "camera.pose.position");
            e.require(
                p.quaternion.iter().map(|x| x * x).sum::<f64>() > 1e-12,
                "camera.pose.quaternion",
                "must be a non-zero quaternion [w, x, y, z]",
            );
        }
        _ => e.add("camera", "give either `position` and `look_at`, or `pose`"),
    }
    if let Some(n) = &cam.depth_noise {
        e.within(n.std, limits::DEPTH_NOISE, "camera.depth_noise.std");
        e.within(
            n.dropout,
            limits::UNIT_INTERVAL,
            "camera.depth_noise.dropout",
        );
    }
}

fn file_exists(e: &mut Errors, spec: &TaskSpec, p: &Path, key: &str) {
    if !spec.resolve_path(p).is_file() {
        let beside = spec.path().parent().unwrap_or(Path::new(".")).join(p);
        e.add(
            key,
            format!(
                "file not found: {} (paths are relative to the spec's folder, then the current folder)",
                beside.display()
            ),
        );
    }
}

/// The camera model of a `[camera]` section; `None` when its pose is degenerate.
pub(super) fn camera_model(cam: &CameraSection) -> Option<(CameraIntrinsics, CameraExtrinsics)> {
    let intr = match (&cam.fov_y_deg, &cam.intrinsics) {
        (Some(f), _) => CameraIntrinsics::from_fov_y(cam.width, cam.height, *f),
        (None, Some(k)) => CameraIntrinsics {
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            width: cam.width,
            height: cam.height,
        },
        (None, None) => return None,
    };
    let extr = match (&cam.position, &cam.look_at, &cam.pose) {
        (Some(eye), Some(at), _) => {
            CameraExtrinsics::look_at(Point3::from(*eye), Point3::from(*at), Vector3::from(cam.up))?
        }
        (_, _, Some(p)) => {
            let [w, x, y, z] = p.quaternion;
            CameraExtrinsics {
                camera_to_base: Isometry3::from_parts(
                    Translation3::from(Vector3::from(p.position)),
                    UnitQuaternion::try_new(Quaternion::new(w, x, y, z), 1e-12)?,
                ),
            }
        }
        _ => return None,
    };
    Some((intr, extr))
}
