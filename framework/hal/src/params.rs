//! Parameter readers the robot plugins share: positive numbers, joint vectors within limits,
//! and the `control_period` / `backend` keys every robot accepts.

use skil_core::plugin::{ParamDoc, ParamReader, PluginError, PluginResult};
use skil_kinematics::JointLimits;

/// Reads float parameter `key` (default `default`), which must be finite and > 0.
pub fn positive_param<'a>(
    p: &mut ParamReader<'a>,
    key: &'a str,
    default: f64,
) -> PluginResult<f64> {
    let x = p.f64(key, default)?;
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(p.invalid(key, format!("must be a number > 0, got {x}")))
    }
}

/// Checks an arm home configuration built in code (not read from `[robot.params]`) against
/// `limits`; the error names the element as `robot.params.home[i]`, where a user would set it.
pub fn check_home(home: &[f64], limits: &[JointLimits]) -> PluginResult<()> {
    for (i, (q, l)) in home.iter().zip(limits).enumerate() {
        if !l.contains(*q) {
            return Err(PluginError::Param {
                key: format!("robot.params.home[{i}]"),
                message: format!("{q} is outside the joint limits [{}, {}]", l.lower, l.upper),
            });
        }
    }
    Ok(())
}

/// Reads joint-vector parameter `key`: one value per entry of `limits`, each within its limits
/// (errors name the element, e.g. `robot.params.home[3]`).
pub fn joint_vector_param<'a>(
    p: &mut ParamReader<'a>,
    key: &'a str,
    default: &[f64],
    limits: &[JointLimits],
) -> PluginResult<Vec<f64>> {
    let Some(v) = p.f64_array_opt(key)? else {
        return Ok(default.to_vec());
    };
    if v.len() != limits.len() {
        return Err(p.invalid(
            key,
            format!("expected {} joint values, found {}", limits.len(), v.len()),
        ));
    }
    for (i, (x, l)) in v.iter().zip(limits).enumerate() {
        if !l.contains(*x) {
            return Err(p.invalid(
                &format!("{key}[{i}]"),
                format!("{x} is outside the joint limits [{}, {}]", l.lower, l.upper),
            ));
        }
    }
    Ok(v)
}

/// Reads the `backend` parameter. Only `kinematic` can be named: the HAL starts on a
/// [`super::KinematicBackend`] and an environment (the simulator) replaces it with its own.
pub fn backend_param(p: &mut ParamReader<'_>) -> PluginResult<()> {
    match p.str("backend", "kinematic")? {
        "kinematic" => Ok(()),
        other => Err(p.invalid(
            "backend",
            format!("only \"kinematic\" is available, found \"{other}\""),
        )),
    }
}

/// Documentation of the parameters every in-tree robot reads: `control_period` and `backend`.
pub fn common_param_docs() -> Vec<ParamDoc> {
    vec![
        ParamDoc::new(
            "control_period",
            "float, seconds",
            "0.1",
            "time of one control tick",
        ),
        ParamDoc::new(
            "backend",
            "string: kinematic",
            "\"kinematic\"",
            "what executes commands (kinematic: exactly, for tests and dry runs)",
        ),
    ]
}
