//! Where a network runs, by name: `cpu` (burn's `flex` backend, always built), `cuda[:N]`
//! (burn's CUDA runtime, feature `cuda`) and `wgpu[:N]` (Vulkan, Metal or DX12 through wgpu,
//! feature `wgpu`; without an index the best adapter, which on a machine without a GPU is a
//! software driver such as Mesa's lavapipe). The names are what `[policy.params] device`,
//! `[features.params] device` and `skil … --device` take.

use std::fmt;
use std::str::FromStr;

use burn::tensor::Device;

/// The device names this module reads, for messages.
pub const DEVICE_NAMES: &str = "cpu, cuda[:N], wgpu[:N]";

/// A device by name; [`DeviceName::device`] opens it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeviceName {
    /// The CPU (burn's `flex` backend).
    #[default]
    Cpu,
    /// CUDA device N.
    Cuda(usize),
    /// A wgpu adapter: discrete GPU N, or the best available one.
    Wgpu(Option<usize>),
}

/// Why a device name cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DeviceError {
    /// Not a device name.
    #[error("unknown device `{0}` (expected one of {DEVICE_NAMES})")]
    Unknown(String),
    /// A known device whose backend this build leaves out.
    #[error(
        "device `{name}` needs the `{feature}` backend, which this build leaves out: build with \
         `--features {feature}` (e.g. `cargo install --path framework/cli --features {feature}`)"
    )]
    NotBuilt {
        /// The device asked for.
        name: String,
        /// The cargo feature that builds it.
        feature: &'static str,
    },
}

impl FromStr for DeviceName {
    type Err = DeviceError;

    fn from_str(text: &str) -> Result<Self, DeviceError> {
        let unknown = || DeviceError::Unknown(text.to_string());
        let (kind, index) = match text.split_once(':') {
            Some((k, i)) => (k, Some(i.parse::<usize>().map_err(|_| unknown())?)),
            None => (text, None),
        };
        match (kind, index) {
            ("cpu" | "flex", None) => Ok(Self::Cpu),
            ("cuda", i) => Ok(Self::Cuda(i.unwrap_or(0))),
            ("wgpu", i) => Ok(Self::Wgpu(i)),
            _ => Err(unknown()),
        }
    }
}

impl fmt::Display for DeviceName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Cpu => f.write_str("cpu"),
            Self::Cuda(i) => write!(f, "cuda:{i}"),
            Self::Wgpu(None) => f.write_str("wgpu"),
            Self::Wgpu(Some(i)) => write!(f, "wgpu:{i}"),
        }
    }
}

impl DeviceName {
    /// The burn device, or why this build cannot open it. Opening is lazy: a missing driver
    /// shows when the first tensor is made.
    pub fn device(&self) -> Result<Device, DeviceError> {
        match *self {
            Self::Cpu => Ok(Device::flex()),
            Self::Cuda(index) => {
                #[cfg(feature = "cuda")]
                return Ok(Device::cuda(index));
                #[cfg(not(feature = "cuda"))]
                {
                    let _ = index;
                    Err(self.not_built("cuda"))
                }
            }
            Self::Wgpu(index) => {
                #[cfg(feature = "wgpu")]
                return Ok(Device::wgpu(match index {
                    Some(i) => burn::tensor::DeviceKind::DiscreteGpu(i),
                    None => burn::tensor::DeviceKind::DefaultDevice,
                }));
                #[cfg(not(feature = "wgpu"))]
                {
                    let _ = index;
                    Err(self.not_built("wgpu"))
                }
            }
        }
    }

    #[cfg(any(not(feature = "cuda"), not(feature = "wgpu")))]
    fn not_built(&self, feature: &'static str) -> DeviceError {
        DeviceError::NotBuilt {
            name: self.to_string(),
            feature,
        }
    }
}

/// The device `name` names, opened (`cpu` when `None`); a bad name and a backend the build
/// leaves out are one message, for a plugin's parameter error.
pub fn open_device(name: Option<&str>) -> Result<Device, String> {
    let name: DeviceName = match name {
        Some(n) => n.parse().map_err(|e: DeviceError| e.to_string())?,
        None => DeviceName::Cpu,
    };
    name.device().map_err(|e| e.to_string())
}

/// The device `table`'s `device` key names (`cpu` when it has none), opened; an error names
/// `prefix`'s key.
pub fn device_param(table: &toml::Table, prefix: &str) -> Result<Device, String> {
    match table.get("device") {
        None => open_device(None),
        Some(toml::Value::String(s)) => open_device(Some(s)),
        Some(v) => Err(format!("expected a string ({DEVICE_NAMES}), got {v}")),
    }
    .map_err(|e| format!("{prefix}.device: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_print_back() {
        for (text, name) in [
            ("cpu", DeviceName::Cpu),
            ("cuda", DeviceName::Cuda(0)),
            ("cuda:1", DeviceName::Cuda(1)),
            ("wgpu", DeviceName::Wgpu(None)),
            ("wgpu:2", DeviceName::Wgpu(Some(2))),
        ] {
            let parsed: DeviceName = text.parse().unwrap();
            assert_eq!(parsed, name);
            let again: DeviceName = parsed.to_string().parse().unwrap();
            assert_eq!(again, name);
        }
        assert_eq!("flex".parse::<DeviceName>().unwrap(), DeviceName::Cpu);
        for bad in ["gpu", "cuda:x", "cpu:1", "wgpu:", ""] {
            let err = bad.parse::<DeviceName>().unwrap_err();
            assert!(
                err.to_string()
                    .contains("expected one of cpu, cuda[:N], wgpu[:N]"),
                "{err}"
            );
        }
    }

    #[test]
    fn the_cpu_always_opens_and_a_missing_backend_says_which_feature() {
        assert!(DeviceName::Cpu.device().is_ok());
        #[cfg(not(feature = "cuda"))]
        {
            let err = DeviceName::Cuda(0).device().unwrap_err().to_string();
            assert!(err.contains("`cuda:0` needs the `cuda` backend"), "{err}");
            assert!(err.contains("--features cuda"), "{err}");
        }
        let mut t = toml::Table::new();
        assert_eq!(device_param(&t, "policy.params"), Ok(Device::flex()));
        t.insert("device".into(), toml::Value::Integer(3));
        let err = device_param(&t, "policy.params").unwrap_err();
        assert!(
            err.starts_with("policy.params.device: expected a string"),
            "{err}"
        );
    }
}
