//! [`RemoteExpert`]: the env's own scripted expert (`ExpertAction`, e.g. MetaWorld's scripted
//! policies) as a `Policy`, so demonstrations take the runtime's one control path: its actions
//! pass the guard and are recorded as a learned policy's would be.

use skil_core::plugin::{PluginError, PluginResult, Policy, PolicyInfo};
use skil_core::types::{ActionChunk, ObsWindow};

use crate::remote_env::{PLUGIN_NAME, RemoteHandle};

/// The scripted expert of a remote environment.
#[derive(Debug, Clone)]
pub struct RemoteExpert {
    handle: RemoteHandle,
    action_dim: usize,
}

impl RemoteExpert {
    /// The expert of the environment behind `handle`; fails when the server has none.
    pub fn new(handle: RemoteHandle) -> PluginResult<Self> {
        let info = handle.info();
        if !info.has_expert {
            return Err(PluginError::failed(
                PLUGIN_NAME,
                format!(
                    "the env server ({}, task {:?}) has no scripted expert (has_expert = false)",
                    info.server, info.task
                ),
            ));
        }
        Ok(Self {
            handle,
            action_dim: info.action.dim,
        })
    }
}

impl Policy for RemoteExpert {
    fn info(&self) -> PolicyInfo {
        PolicyInfo {
            obs_horizon: 1,
            action_horizon: 1,
            action_dim: self.action_dim,
        }
    }

    fn reset(&mut self) {}

    /// One action per tick: the expert reads the env's state at the moment of the call.
    fn act(&mut self, _obs: &ObsWindow) -> PluginResult<ActionChunk> {
        let action = self
            .handle
            .expert_action()
            .map_err(|e| PluginError::failed(PLUGIN_NAME, e))?;
        ActionChunk::from_raw(self.action_dim, action)
            .map_err(|e| PluginError::failed(PLUGIN_NAME, e))
    }
}
