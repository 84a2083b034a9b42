//! Adapters from shared-library plugins (the C ABI of `skil-abi`) to the traits of this crate.
//!
//! [`load_library`] opens a library with [`skil_abi::host::Library`] (which checks the ABI version
//! and layout hash and never unloads it) and returns one factory per exported kind (feature
//! extractor, keypoint proposer, policy, robot, environment). Each factory
//! hands the plugin its `params` table (flat typed entries plus the table's TOML text), and wraps
//! the instance in an adapter that converts this crate's types to the ABI's flat buffers and
//! back, checking every result the plugin returns before building a typed value from it.
//!
//! Errors: load problems are [`PluginError::Library`]; an invalid parameter is
//! [`PluginError::Param`] with the full key (`keypoints.params.<key>`); anything else a call
//! returns — including a panic caught at the boundary, reported as `panicked: <message>` — is
//! [`PluginError::Failed`].

mod env;
mod robot;

use std::path::Path;
use std::sync::Arc;

use skil_abi::AbiFeatureShape;
use skil_abi::host::{
    CallError, CallErrorKind, ExportInfo, FeatureExtractorInstance, FeatureInput, HostParam,
    HostParams, KeypointProposerInstance, Library, MaskInput, ObsInput, PolicyInstance,
};
use toml::{Table, Value};

use super::{
    AnyFactory, BackboneId, Environment, FeatureExtractor, KeypointProposer, ParamDoc,
    PluginContext, PluginError, PluginInfo, PluginKind, PluginOrigin, PluginResult, Policy,
    PolicyInfo, Robot,
};
use crate::types::{ActionChunk, FeatureMap, Mask, ObsWindow, Pixel, RgbImage, ShapeError};

/// Loads the library at `path`, checks its ABI, and returns a factory per exported plugin.
pub(crate) fn load_library(path: &Path) -> PluginResult<Vec<(PluginInfo, AnyFactory)>> {
    let library = Library::open(path).map_err(|e| PluginError::Library {
        path: path.to_path_buf(),
        message: e.reason(),
    })?;
    Ok(exports(&library))
}

/// The spec section whose `params` table a plugin of `kind` reads.
fn params_section(kind: PluginKind) -> &'static str {
    match kind {
        PluginKind::FeatureExtractor => "features.params",
        PluginKind::KeypointProposer => "keypoints.params",
        PluginKind::MaskSource => "keypoints.mask",
        PluginKind::Policy => "policy.params",
        PluginKind::Robot => "robot.params",
        PluginKind::Environment => "task.params",
        PluginKind::Tracker => "tracker.params",
    }
}

/// A factory per kind the library exports.
fn exports(library: &Library) -> Vec<(PluginInfo, AnyFactory)> {
    let mut out = Vec::new();
    if let Some(factory) = library.feature_extractor() {
        let info = plugin_info(PluginKind::FeatureExtractor, factory.info(), library.path());
        let name = info.name.clone();
        let make = Arc::new(move |context: &PluginContext<'_>| {
            let kind = PluginKind::FeatureExtractor;
            let instance = factory
                .create(&host_params(context.params(), kind)?)
                .map_err(|e| call_error(&name, kind, e))?;
            Ok(Box::new(DynFeatureExtractor {
                name: name.clone(),
                instance,
            }) as Box<dyn FeatureExtractor>)
        });
        out.push((info, AnyFactory::FeatureExtractor(make)));
    }
    if let Some(factory) = library.keypoint_proposer() {
        let info = plugin_info(PluginKind::KeypointProposer, factory.info(), library.path());
        let name = info.name.clone();
        let make = Arc::new(move |context: &PluginContext<'_>| {
            let kind = PluginKind::KeypointProposer;
            let instance = factory
                .create(&host_params(context.params(), kind)?)
                .map_err(|e| call_error(&name, kind, e))?;
            Ok(Box::new(DynKeypointProposer {
                name: name.clone(),
                instance,
            }) as Box<dyn KeypointProposer>)
        });
        out.push((info, AnyFactory::KeypointProposer(make)));
    }
    if let Some(factory) = library.policy() {
        let info = plugin_info(PluginKind::Policy, factory.info(), library.path());
        let name = info.name.clone();
        let make = Arc::new(move |context: &PluginContext<'_>| {
            let kind = PluginKind::Policy;
            let instance = factory
                .create(&host_params(context.params(), kind)?)
                .map_err(|e| call_error(&name, kind, e))?;
            let i = instance.info();
            Ok(Box::new(DynPolicy {
                name: name.clone(),
                info: PolicyInfo {
                    obs_horizon: i.obs_horizon,
                    action_horizon: i.action_horizon,
                    action_dim: i.action_dim,
                },
                instance,
            }) as Box<dyn Policy>)
        });
        out.push((info, AnyFactory::Policy(make)));
    }
    if let Some(factory) = library.robot() {
        let info = plugin_info(PluginKind::Robot, factory.info(), library.path());
        let name = info.name.clone();
        let body = factory.body();
        let make = Arc::new(move |context: &PluginContext<'_>| {
            let kind = PluginKind::Robot;
            let instance = factory
                .create(&host_params(context.params(), kind)?)
                .map_err(|e| call_error(&name, kind, e))?;
            Ok(Box::new(robot::DynRobot::new(name.clone(), &body, instance)) as Box<dyn Robot>)
        });
        out.push((info, AnyFactory::Robot(make)));
    }
    if let Some(factory) = library.environment() {
        let info = plugin_info(PluginKind::Environment, factory.info(), library.path());
        let name = info.name.clone();
        let make = Arc::new(move |context: &PluginContext<'_>| {
            let kind = PluginKind::Environment;
            let instance = factory
                .create(&host_params(context.params(), kind)?)
                .map_err(|e| call_error(&name, kind, e))?;
            Ok(Box::new(env::DynEnvironment::new(name.clone(), instance)) as Box<dyn Environment>)
        });
        out.push((info, AnyFactory::Environment(make)));
    }
    out
}

fn plugin_info(kind: PluginKind, info: ExportInfo, path: &Path) -> PluginInfo {
    PluginInfo {
        kind,
        name: info.name,
        description: info.description,
        params: info
            .params
            .iter()
            .map(|d| ParamDoc::new(&d.name, &d.ty, &d.default, &d.doc))
            .collect(),
        // The registry replaces this with the canonical path.
        origin: PluginOrigin::Library(path.to_path_buf()),
    }
}

/// The `params` table as the ABI passes it: TOML text plus flat top-level entries.
fn host_params(table: &Table, kind: PluginKind) -> PluginResult<HostParams> {
    let mut params = HostParams::new();
    let text = toml::to_string(table).map_err(|e| PluginError::Param {
        key: params_section(kind).to_string(),
        message: format!("cannot be written as TOML for the plugin: {e}"),
    })?;
    params.set_toml(text);
    for (key, value) in table {
        let value = match value {
            Value::Boolean(b) => HostParam::Bool(*b),
            Value::Integer(i) => HostParam::Integer(*i),
            Value::Float(x) => HostParam::Float(*x),
            Value::String(s) => HostParam::String(s.clone()),
            other => HostParam::Other(other.to_string()),
        };
        params.push(key.clone(), value);
    }
    Ok(params)
}

/// A call error of plugin `name` as a [`PluginError`].
fn call_error(name: &str, kind: PluginKind, e: CallError) -> PluginError {
    match e.kind {
        CallErrorKind::Param { key } => PluginError::Param {
            key: format!("{}.{key}", params_section(kind)),
            message: e.message,
        },
        _ => PluginError::failed(name, e),
    }
}

/// A feature extractor of a shared library.
struct DynFeatureExtractor {
    name: String,
    instance: FeatureExtractorInstance,
}

impl FeatureExtractor for DynFeatureExtractor {
    fn backbone_id(&self) -> BackboneId {
        BackboneId {
            model: self.instance.model().to_string(),
            weights: self.instance.weights().to_string(),
        }
    }

    fn feature_dim(&self) -> usize {
        self.instance.feature_dim()
    }

    fn extract(&mut self, image: &RgbImage) -> PluginResult<FeatureMap> {
        let f = self
            .instance
            .extract(image.width(), image.height(), image.as_slice())
            .map_err(|e| call_error(&self.name, PluginKind::FeatureExtractor, e))?;
        let s = f.shape;
        if s.dim != self.instance.feature_dim() {
            return Err(PluginError::failed(
                &self.name,
                format!(
                    "returned features of dimension {} but declared {}",
                    s.dim,
                    self.instance.feature_dim()
                ),
            ));
        }
        if (s.image_width, s.image_height) != (image.width(), image.height()) {
            return Err(PluginError::failed(
                &self.name,
                format!(
                    "returned a feature map of a {}×{} image for a {}×{} image",
                    s.image_width,
                    s.image_height,
                    image.width(),
                    image.height()
                ),
            ));
        }
        FeatureMap::new(
            s.grid_h,
            s.grid_w,
            s.dim,
            s.patch_size,
            (s.image_width, s.image_height),
            f.data,
        )
        .map_err(|e| {
            PluginError::failed(&self.name, format!("returned a malformed feature map: {e}"))
        })
    }
}

/// A keypoint proposer of a shared library.
struct DynKeypointProposer {
    name: String,
    instance: KeypointProposerInstance,
}

impl KeypointProposer for DynKeypointProposer {
    fn propose(
        &mut self,
        features: &FeatureMap,
        mask: &Mask,
        count: usize,
        seed: u64,
    ) -> PluginResult<Vec<Pixel>> {
        let (image_width, image_height) = features.image_size();
        let shape = AbiFeatureShape {
            grid_h: features.grid_h(),
            grid_w: features.grid_w(),
            dim: features.dim(),
            patch_size: features.patch_size(),
            image_width,
            image_height,
        };
        let pixels = self
            .instance
            .propose(
                FeatureInput {
                    shape,
                    data: features.as_slice(),
                },
                MaskInput {
                    width: mask.width(),
                    height: mask.height(),
                    data: mask.as_slice(),
                },
                count,
                seed,
            )
            .map_err(|e| call_error(&self.name, PluginKind::KeypointProposer, e))?;
        if pixels.len() > count {
            return Err(PluginError::failed(
                &self.name,
                format!("proposed {} pixels, {count} were asked for", pixels.len()),
            ));
        }
        pixels
            .into_iter()
            .map(|p| {
                let pixel = Pixel::new(p.u, p.v);
                if p.u < mask.width() && p.v < mask.height() {
                    Ok(pixel)
                } else {
                    Err(PluginError::failed(
                        &self.name,
                        format!(
                            "proposed pixel ({}, {}) outside the {}×{} mask",
                            p.u,
                            p.v,
                            mask.width(),
                            mask.height()
                        ),
                    ))
                }
            })
            .collect()
    }
}

/// A policy of a shared library.
struct DynPolicy {
    name: String,
    info: PolicyInfo,
    instance: PolicyInstance,
}

impl Policy for DynPolicy {
    fn info(&self) -> PolicyInfo {
        self.info.clone()
    }

    /// The trait's `reset` cannot fail; a plugin error is logged.
    fn reset(&mut self) {
        if let Err(e) = self.instance.reset() {
            tracing::warn!(plugin = %self.name, "reset failed: {e}");
        }
    }

    fn act(&mut self, obs: &ObsWindow) -> PluginResult<ActionChunk> {
        let frames: Vec<_> = obs.frames().collect();
        let Some(first) = frames.first() else {
            return Err(ShapeError::new("observation window", "at least one frame", "none").into());
        };
        let state_dim = first.robot_state.len();
        let keypoints = first.descriptors.as_ref().map_or(0, |d| d.count());
        let mut state = Vec::with_capacity(frames.len() * state_dim);
        let mut descriptors = Vec::new();
        let mut stamps = Vec::with_capacity(frames.len());
        for (t, frame) in frames.iter().enumerate() {
            if frame.robot_state.len() != state_dim {
                return Err(ShapeError::new(
                    format!("robot state of observation frame {t}"),
                    format!("{state_dim} values (as frame 0)"),
                    format!("{} values", frame.robot_state.len()),
                )
                .into());
            }
            let n = frame.descriptors.as_ref().map_or(0, |d| d.count());
            if n != keypoints {
                return Err(ShapeError::new(
                    format!("descriptors of observation frame {t}"),
                    format!("{keypoints} keypoints (as frame 0)"),
                    format!("{n} keypoints"),
                )
                .into());
            }
            state.extend_from_slice(&frame.robot_state);
            if let Some(d) = &frame.descriptors {
                descriptors.extend_from_slice(d.as_slice());
            }
            stamps.push(frame.stamp);
        }
        let out = self
            .instance
            .act(ObsInput {
                frames: frames.len(),
                state_dim,
                keypoints,
                state: &state,
                descriptors: &descriptors,
                stamps: &stamps,
            })
            .map_err(|e| call_error(&self.name, PluginKind::Policy, e))?;
        if out.dim != self.info.action_dim {
            return Err(PluginError::failed(
                &self.name,
                format!(
                    "returned actions of dimension {} but declared {}",
                    out.dim, self.info.action_dim
                ),
            ));
        }
        ActionChunk::from_raw(out.dim, out.data).map_err(|e| {
            PluginError::failed(
                &self.name,
                format!("returned a malformed action chunk: {e}"),
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_cross_as_flat_entries_and_toml_text() {
        let table: Table = "k = 3\nname = \"x\"\non = true\ntol = 0.5\nxs = [1, 2]"
            .parse()
            .unwrap();
        let p = host_params(&table, PluginKind::KeypointProposer).unwrap();
        let entries = p.entries();
        assert!(entries.contains(&("k".into(), HostParam::Integer(3))));
        assert!(entries.contains(&("name".into(), HostParam::String("x".into()))));
        assert!(entries.contains(&("on".into(), HostParam::Bool(true))));
        assert!(entries.contains(&("tol".into(), HostParam::Float(0.5))));
        assert!(entries.contains(&("xs".into(), HostParam::Other("[1, 2]".into()))));
    }

    #[test]
    fn param_errors_get_the_section_prefix_and_panics_say_so() {
        let e = CallError {
            kind: CallErrorKind::Param { key: "k".into() },
            message: "expected an integer".into(),
        };
        assert_eq!(
            call_error("p", PluginKind::KeypointProposer, e).to_string(),
            "`keypoints.params.k`: expected an integer"
        );
        let e = CallError {
            kind: CallErrorKind::Panicked,
            message: "boom".into(),
        };
        assert_eq!(
            call_error("p", PluginKind::FeatureExtractor, e),
            PluginError::Failed {
                plugin: "p".into(),
                message: "panicked: boom".into()
            }
        );
    }

    #[test]
    fn a_missing_file_is_a_library_error_naming_it() {
        let err = load_library(Path::new("/nonexistent/libnothing.so"))
            .err()
            .unwrap();
        let PluginError::Library { path, message } = &err else {
            panic!("expected a library error, got {err:?}");
        };
        assert_eq!(path, Path::new("/nonexistent/libnothing.so"));
        assert!(message.contains("cannot open"), "{message}");
        assert!(err.to_string().contains("/nonexistent/libnothing.so"));
    }
}
