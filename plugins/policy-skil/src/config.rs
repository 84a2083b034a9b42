//! The policy's configuration: dimensions, horizons, model widths and diffusion settings, with
//! the paper's sizes and a CPU-sized preset.

use burn::config::Config;
use skil_nn::{ConditionalUnet1DConfig, DdpmScheduleConfig, KeypointEncoderConfig, PredictionType};
use toml::Table;

use crate::PolicyError;

/// Configuration fields a checkpoint may differ in from the spec it is evaluated with: the
/// test-time ensemble size and the DDIM step count, which `[policy.params]` `ensemble` and
/// `inference_steps` set over the checkpoint's at evaluation. Every other field fixes the
/// network or what it was trained to predict.
pub const EVAL_OVERRIDES: [&str; 2] = ["ensemble", "inference_steps"];

/// The dimensions and horizons of a configuration: what the task (keypoint count, robot state
/// and action) and `[policy]` horizons fix, in the order comparisons report them.
pub const DIMENSIONS: [&str; 6] = [
    "num_keypoints",
    "state_dim",
    "action_dim",
    "obs_horizon",
    "prediction_horizon",
    "action_horizon",
];

/// Everything that fixes the SKIL policy network and its sampling (saved in every checkpoint).
///
/// Build one with [`SkilPolicyConfig::paper`] or [`SkilPolicyConfig::cpu`] and adjust it with
/// the `with_*` setters; [`validate`](Self::validate) checks it.
#[derive(Config, Debug, PartialEq)]
pub struct SkilPolicyConfig {
    /// Keypoints N (a descriptor token has N + 3 values).
    pub num_keypoints: usize,
    /// Robot state dimension S.
    pub state_dim: usize,
    /// Action dimension A.
    pub action_dim: usize,
    /// Observation horizon T_o.
    #[config(default = 2)]
    pub obs_horizon: usize,
    /// Prediction horizon T_p (a multiple of 2^(U-Net levels − 1)).
    #[config(default = 4)]
    pub prediction_horizon: usize,
    /// Action horizon T_a (actions executed per chunk; T_o − 1 + T_a ≤ T_p).
    #[config(default = 2)]
    pub action_horizon: usize,
    /// Encoder token width d.
    #[config(default = 128)]
    pub d_model: usize,
    /// Encoder attention heads.
    #[config(default = 8)]
    pub n_heads: usize,
    /// Encoder feed-forward width.
    #[config(default = 512)]
    pub d_ff: usize,
    /// Encoder layers.
    #[config(default = 1)]
    pub encoder_layers: usize,
    /// Encoder dropout (training only).
    #[config(default = 0.1)]
    pub encoder_dropout: f64,
    /// Hidden width of the fusion MLP over [W_t, S_t] of the T_o frames.
    #[config(default = 256)]
    pub fusion_hidden: usize,
    /// Width of the global condition the MLP outputs.
    #[config(default = 256)]
    pub cond_dim: usize,
    /// U-Net channels per level.
    #[config(default = "vec![256, 512, 1024]")]
    pub down_dims: Vec<usize>,
    /// U-Net kernel size.
    #[config(default = 5)]
    pub kernel_size: usize,
    /// U-Net GroupNorm groups.
    #[config(default = 8)]
    pub n_groups: usize,
    /// Width of the diffusion-step embedding.
    #[config(default = 256)]
    pub diffusion_step_embed_dim: usize,
    /// Fraction of keypoint tokens dropped per frame in training and in the test-time ensemble.
    #[config(default = 0.2)]
    pub token_dropout: f64,
    /// Samples of the batched test-time ensemble (1: no ensemble, no dropout).
    #[config(default = 20)]
    pub ensemble: usize,
    /// DDPM train steps.
    #[config(default = 100)]
    pub train_timesteps: usize,
    /// DDIM inference steps.
    #[config(default = 10)]
    pub inference_steps: usize,
    /// Normalise the keypoints' 3D positions with min–max limits (the similarities are in
    /// [−1, 1] already).
    #[config(default = true)]
    pub normalize_positions: bool,
    /// Express the keypoints' 3D points and the observed TCP positions relative to the TCP
    /// position of the newest frame of the window (`crate::frame`).
    #[config(default = false)]
    pub tcp_relative_observations: bool,
    /// Predict the actions' first three values relative to the TCP position of the newest frame
    /// of the window; for action spaces that start with an absolute TCP position (`franka`'s
    /// absolute mode).
    #[config(default = false)]
    pub tcp_relative_actions: bool,
}

/// The configuration fields added after checkpoint version 1 was first written, with the value
/// that reproduces what older checkpoints were trained with (read in their place when absent).
pub const ADDED_FIELDS: [(&str, bool); 2] = [
    ("tcp_relative_observations", false),
    ("tcp_relative_actions", false),
];

/// Largest keypoint count, state and action size [`SkilPolicyConfig::validate`] accepts.
pub const MAX_DIM: usize = 4096;
/// Largest observation, prediction and action horizon.
pub const MAX_HORIZON: usize = 1024;
/// Largest test-time ensemble.
pub const MAX_ENSEMBLE: usize = 1024;
/// Most encoder layers.
pub const MAX_LAYERS: usize = 64;
/// Most DDPM train steps.
pub const MAX_TRAIN_TIMESTEPS: usize = 10_000;
/// Largest layer width (`d_model`, `d_ff`, `fusion_hidden`, `cond_dim`, the diffusion-step
/// embedding, each of `down_dims`).
pub const MAX_WIDTH: usize = 8192;
/// Largest U-Net convolution kernel.
pub const MAX_KERNEL: usize = 64;
/// Most U-Net levels (`down_dims` entries).
pub const MAX_LEVELS: usize = 8;

impl SkilPolicyConfig {
    /// The paper's sizes: encoder hidden 128, 8 heads, FF 512; U-Net down_dims
    /// [256, 512, 1024], step embedding 256; fusion MLP 256 → 256; the simulation horizons
    /// (T_o 2, T_p 4, T_a 2).
    pub fn paper(num_keypoints: usize, state_dim: usize, action_dim: usize) -> Self {
        Self::new(num_keypoints, state_dim, action_dim)
    }

    /// The CPU-sized preset: encoder hidden 64, 4 heads, FF 128; U-Net down_dims [64, 128],
    /// step embedding 64; fusion MLP 128 → 64.
    pub fn cpu(num_keypoints: usize, state_dim: usize, action_dim: usize) -> Self {
        Self::new(num_keypoints, state_dim, action_dim)
            .with_d_model(64)
            .with_n_heads(4)
            .with_d_ff(128)
            .with_fusion_hidden(128)
            .with_cond_dim(64)
            .with_down_dims(vec![64, 128])
            .with_diffusion_step_embed_dim(64)
    }

    /// A preset by name (`cpu` or `paper`).
    pub fn preset(
        name: &str,
        num_keypoints: usize,
        state_dim: usize,
        action_dim: usize,
    ) -> Result<Self, PolicyError> {
        match name {
            "cpu" => Ok(Self::cpu(num_keypoints, state_dim, action_dim)),
            "paper" => Ok(Self::paper(num_keypoints, state_dim, action_dim)),
            other => Err(PolicyError::Config {
                field: "policy.preset".into(),
                message: format!("unknown preset `{other}` (known: cpu, paper)"),
            }),
        }
    }

    /// Sets the three horizons.
    pub fn with_horizons(self, obs: usize, prediction: usize, action: usize) -> Self {
        self.with_obs_horizon(obs)
            .with_prediction_horizon(prediction)
            .with_action_horizon(action)
    }

    /// Applies the model-size keys of a spec's `[policy.params]` table (`d_model`, `n_heads`,
    /// `d_ff`, `encoder_layers`, `encoder_dropout`, `fusion_hidden`, `cond_dim`, `down_dims`,
    /// `kernel_size`, `n_groups`, `diffusion_step_embed_dim`, `token_dropout`, `ensemble`,
    /// `train_timesteps`, `inference_steps`, `normalize_positions`, `tcp_relative_observations`,
    /// `tcp_relative_actions`). Other keys are left to the
    /// caller (`checkpoint`, `seed`); an ill-typed value is an error naming its key.
    pub fn apply_params(mut self, params: &Table, prefix: &str) -> Result<Self, PolicyError> {
        let key = |k: &str| format!("{prefix}.{k}");
        let int = |k: &str| -> Result<Option<usize>, PolicyError> {
            match params.get(k) {
                None => Ok(None),
                Some(toml::Value::Integer(i)) if *i >= 0 => Ok(Some(*i as usize)),
                Some(v) => Err(PolicyError::Config {
                    field: key(k),
                    message: format!("expected an integer ≥ 0, got {v}"),
                }),
            }
        };
        let float = |k: &str| -> Result<Option<f64>, PolicyError> {
            match params.get(k) {
                None => Ok(None),
                Some(toml::Value::Float(f)) => Ok(Some(*f)),
                Some(toml::Value::Integer(i)) => Ok(Some(*i as f64)),
                Some(v) => Err(PolicyError::Config {
                    field: key(k),
                    message: format!("expected a number, got {v}"),
                }),
            }
        };
        macro_rules! set_int {
            ($($name:ident),*) => {$(
                if let Some(v) = int(stringify!($name))? { self.$name = v; }
            )*};
        }
        set_int!(
            d_model,
            n_heads,
            d_ff,
            encoder_layers,
            fusion_hidden,
            cond_dim,
            kernel_size,
            n_groups,
            diffusion_step_embed_dim,
            ensemble,
            train_timesteps,
            inference_steps
        );
        if let Some(v) = float("encoder_dropout")? {
            self.encoder_dropout = v;
        }
        if let Some(v) = float("token_dropout")? {
            self.token_dropout = v;
        }
        let boolean = |k: &str| -> Result<Option<bool>, PolicyError> {
            params
                .get(k)
                .map(|v| {
                    v.as_bool().ok_or_else(|| PolicyError::Config {
                        field: key(k),
                        message: format!("expected a boolean, got {v}"),
                    })
                })
                .transpose()
        };
        if let Some(v) = boolean("normalize_positions")? {
            self.normalize_positions = v;
        }
        if let Some(v) = boolean("tcp_relative_observations")? {
            self.tcp_relative_observations = v;
        }
        if let Some(v) = boolean("tcp_relative_actions")? {
            self.tcp_relative_actions = v;
        }
        if let Some(v) = params.get("down_dims") {
            let arr = v.as_array().ok_or_else(|| PolicyError::Config {
                field: key("down_dims"),
                message: format!("expected an array of integers, got {v}"),
            })?;
            self.down_dims = arr
                .iter()
                .map(|x| match x.as_integer() {
                    Some(i) if i > 0 => Ok(i as usize),
                    _ => Err(PolicyError::Config {
                        field: key("down_dims"),
                        message: format!("expected positive integers, got {x}"),
                    }),
                })
                .collect::<Result<_, _>>()?;
        }
        Ok(self)
    }

    /// Whether any position is taken relative to the TCP (then the values of a training window
    /// depend on its newest frame and are normalised per window).
    pub fn tcp_relative(&self) -> bool {
        self.tcp_relative_observations || self.tcp_relative_actions
    }

    /// Descriptor token width N + 3.
    pub fn token_dim(&self) -> usize {
        self.num_keypoints + 3
    }

    /// Keypoint tokens dropped per frame: round(token_dropout · N), at most N − 1.
    pub fn dropped_tokens(&self) -> usize {
        let n = self.num_keypoints;
        ((self.token_dropout * n as f64).round() as usize).min(n.saturating_sub(1))
    }

    /// Checks dimensions, horizons and widths; the error names the field.
    pub fn validate(&self) -> Result<(), PolicyError> {
        let fail = |field: &str, message: String| {
            Err(PolicyError::Config {
                field: field.into(),
                message,
            })
        };
        for (field, v) in [
            ("num_keypoints", self.num_keypoints),
            ("state_dim", self.state_dim),
            ("action_dim", self.action_dim),
            ("obs_horizon", self.obs_horizon),
            ("prediction_horizon", self.prediction_horizon),
            ("action_horizon", self.action_horizon),
            ("fusion_hidden", self.fusion_hidden),
            ("cond_dim", self.cond_dim),
            ("ensemble", self.ensemble),
        ] {
            if v == 0 {
                return fail(field, "must be ≥ 1".into());
            }
        }
        // Upper bounds, so that a configuration read from a checkpoint or a spec cannot make
        // the network's or the schedule's allocation overflow or exhaust memory.
        let widths = [
            ("d_model", self.d_model),
            ("d_ff", self.d_ff),
            ("fusion_hidden", self.fusion_hidden),
            ("cond_dim", self.cond_dim),
            ("diffusion_step_embed_dim", self.diffusion_step_embed_dim),
        ];
        let down_dims = self.down_dims.iter().map(|&d| ("down_dims", d));
        for (field, v, max) in [
            ("num_keypoints", self.num_keypoints, MAX_DIM),
            ("state_dim", self.state_dim, MAX_DIM),
            ("action_dim", self.action_dim, MAX_DIM),
            ("obs_horizon", self.obs_horizon, MAX_HORIZON),
            ("prediction_horizon", self.prediction_horizon, MAX_HORIZON),
            ("action_horizon", self.action_horizon, MAX_HORIZON),
            ("ensemble", self.ensemble, MAX_ENSEMBLE),
            ("encoder_layers", self.encoder_layers, MAX_LAYERS),
            ("train_timesteps", self.train_timesteps, MAX_TRAIN_TIMESTEPS),
            ("kernel_size", self.kernel_size, MAX_KERNEL),
            ("n_heads", self.n_heads, MAX_WIDTH),
            ("n_groups", self.n_groups, MAX_WIDTH),
        ]
        .into_iter()
        .chain(
            widths
                .into_iter()
                .chain(down_dims)
                .map(|(f, v)| (f, v, MAX_WIDTH)),
        ) {
            if v > max {
                return fail(
                    field,
                    format!("{v} exceeds the largest accepted value {max}"),
                );
            }
        }
        if self.down_dims.len() > MAX_LEVELS {
            return fail(
                "down_dims",
                format!(
                    "{} levels exceed the largest accepted {MAX_LEVELS}",
                    self.down_dims.len()
                ),
            );
        }
        if self.obs_horizon - 1 + self.action_horizon > self.prediction_horizon {
            return fail(
                "action_horizon",
                format!(
                    "the executed slice [T_o−1 : T_o−1+T_a] = [{} : {}] must lie within the prediction horizon {}",
                    self.obs_horizon - 1,
                    self.obs_horizon - 1 + self.action_horizon,
                    self.prediction_horizon
                ),
            );
        }
        let multiple = 1usize << self.down_dims.len().saturating_sub(1);
        if !self.prediction_horizon.is_multiple_of(multiple) {
            return fail(
                "prediction_horizon",
                format!(
                    "{} must be a multiple of 2^(levels−1) = {multiple} for down_dims {:?}",
                    self.prediction_horizon, self.down_dims
                ),
            );
        }
        for (field, on, dim, what) in [
            (
                "tcp_relative_observations",
                self.tcp_relative_observations,
                self.state_dim,
                "state_dim",
            ),
            (
                "tcp_relative_actions",
                self.tcp_relative_actions,
                self.state_dim,
                "state_dim",
            ),
            (
                "tcp_relative_actions",
                self.tcp_relative_actions,
                self.action_dim,
                "action_dim",
            ),
        ] {
            if on && dim < 3 {
                return fail(
                    field,
                    format!("needs a TCP position (3 values) in front, but {what} is {dim}"),
                );
            }
        }
        if !(0.0..1.0).contains(&self.token_dropout) {
            return fail(
                "token_dropout",
                format!("{} must be in [0, 1)", self.token_dropout),
            );
        }
        if self.inference_steps == 0 || self.inference_steps > self.train_timesteps {
            return fail(
                "inference_steps",
                format!(
                    "{} must be in 1..={} (train_timesteps)",
                    self.inference_steps, self.train_timesteps
                ),
            );
        }
        self.encoder_config()
            .init(&burn::tensor::Device::flex())
            .map_err(|e| PolicyError::Config {
                field: "d_model / n_heads / encoder_dropout".into(),
                message: e.to_string(),
            })?;
        self.unet_config()
            .validate()
            .map_err(|e| PolicyError::Config {
                field: "down_dims / kernel_size / n_groups / diffusion_step_embed_dim".into(),
                message: e.to_string(),
            })?;
        Ok(())
    }

    /// The encoder's configuration.
    pub fn encoder_config(&self) -> KeypointEncoderConfig {
        KeypointEncoderConfig::new(self.token_dim())
            .with_d_model(self.d_model)
            .with_n_heads(self.n_heads)
            .with_d_ff(self.d_ff)
            .with_n_layers(self.encoder_layers)
            .with_dropout(self.encoder_dropout)
    }

    /// The U-Net's configuration.
    pub fn unet_config(&self) -> ConditionalUnet1DConfig {
        ConditionalUnet1DConfig::new(self.action_dim)
            .with_global_cond_dim(self.cond_dim)
            .with_diffusion_step_embed_dim(self.diffusion_step_embed_dim)
            .with_down_dims(self.down_dims.clone())
            .with_kernel_size(self.kernel_size)
            .with_n_groups(self.n_groups)
    }

    /// The DDPM schedule's configuration (sample prediction, clip to [−1, 1]).
    pub fn schedule_config(&self) -> DdpmScheduleConfig {
        DdpmScheduleConfig::new()
            .with_num_train_timesteps(self.train_timesteps)
            .with_prediction_type(PredictionType::Sample)
    }

    /// The first field in which `other` differs from `self`, as `(name, ours, theirs)`.
    pub fn first_difference(&self, other: &Self) -> Option<(String, String, String)> {
        self.first_difference_except(other, &[])
    }

    /// The first field in which a checkpoint's configuration `other` differs from `self` (the
    /// configuration a spec describes), leaving out the [`EVAL_OVERRIDES`], as
    /// `(name, ours, theirs)`. The [`DIMENSIONS`] are compared first, so a checkpoint of
    /// another task is reported by its dimension, not by a width that differs as well.
    pub fn first_incompatibility(&self, other: &Self) -> Option<(String, String, String)> {
        self.first_difference_except(other, &EVAL_OVERRIDES)
    }

    fn first_difference_except(
        &self,
        other: &Self,
        skip: &[&str],
    ) -> Option<(String, String, String)> {
        let a = serde_json::to_value(self).ok()?;
        let b = serde_json::to_value(other).ok()?;
        let (a, b) = (a.as_object()?, b.as_object()?);
        let rest = a.keys().filter(|k| !DIMENSIONS.contains(&k.as_str()));
        DIMENSIONS
            .iter()
            .map(|k| k.to_string())
            .chain(rest.cloned())
            .filter(|k| !skip.contains(&k.as_str()))
            .find_map(|k| {
                let ours = a.get(&k)?;
                let theirs = b.get(&k);
                (theirs != Some(ours)).then(|| {
                    let theirs = theirs.map_or("missing".to_string(), |x| x.to_string());
                    (k, ours.to_string(), theirs)
                })
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_that_overflow_or_exhaust_memory_are_refused() {
        // Found by fuzzing checkpoints: a huge `train_timesteps` made the schedule's
        // allocation panic ("capacity overflow") after the checkpoint had validated.
        let base = || SkilPolicyConfig::cpu(5, 3, 2);
        let cases = [
            ("train_timesteps", base().with_train_timesteps(usize::MAX)),
            ("action_horizon", base().with_action_horizon(usize::MAX)),
            ("d_model", base().with_d_model(1 << 40)),
            ("down_dims", base().with_down_dims(vec![8; 70])),
            ("down_dims", base().with_down_dims(vec![8, usize::MAX])),
            ("ensemble", base().with_ensemble(1 << 30)),
            // A kernel this size overflowed the convolution's fan-in product.
            ("kernel_size", base().with_kernel_size(usize::MAX / 2)),
        ];
        for (field, config) in cases {
            let err = config.validate().expect_err(field);
            assert!(
                matches!(&err, PolicyError::Config { field: f, .. } if f == field),
                "{field}: {err}"
            );
        }
        SkilPolicyConfig::paper(20, 7, 4)
            .with_train_timesteps(MAX_TRAIN_TIMESTEPS)
            .validate()
            .expect("the bound itself is accepted");
    }

    #[test]
    fn presets_validate_and_params_apply() {
        SkilPolicyConfig::paper(20, 7, 4).validate().expect("paper");
        SkilPolicyConfig::cpu(20, 7, 4)
            .with_horizons(4, 16, 8)
            .validate()
            .expect("cpu real horizons");
        let bad = SkilPolicyConfig::cpu(20, 7, 4).with_horizons(2, 4, 4);
        let err = bad.validate().expect_err("slice outside");
        assert!(err.to_string().contains("action_horizon"), "{err}");
        let bad = SkilPolicyConfig::paper(20, 7, 4).with_prediction_horizon(6);
        let err = bad.validate().expect_err("horizon multiple");
        assert!(err.to_string().contains("prediction_horizon"), "{err}");
        let t: Table = "d_model = 32\ndown_dims = [32, 64]\ntoken_dropout = 0.25"
            .parse()
            .expect("toml");
        let c = SkilPolicyConfig::cpu(5, 3, 2)
            .apply_params(&t, "policy.params")
            .expect("params");
        assert_eq!((c.d_model, c.down_dims.clone()), (32, vec![32, 64]));
        assert_eq!(c.token_dropout, 0.25);
        let t: Table = "d_model = \"big\"".parse().expect("toml");
        let err = SkilPolicyConfig::cpu(5, 3, 2)
            .apply_params(&t, "policy.params")
            .expect_err("type");
        assert!(err.to_string().contains("policy.params.d_model"), "{err}");
        let diff = SkilPolicyConfig::cpu(5, 3, 2)
            .first_difference(&SkilPolicyConfig::cpu(6, 3, 2))
            .expect("differs");
        assert_eq!(diff.0, "num_keypoints");
        assert_eq!(SkilPolicyConfig::cpu(20, 3, 2).dropped_tokens(), 4);
    }

    #[test]
    fn incompatibility_names_a_dimension_first_and_skips_the_eval_overrides() {
        let spec = SkilPolicyConfig::cpu(20, 8, 8).with_horizons(4, 16, 8);
        let name = |d: Option<(String, String, String)>| d.map(|d| d.0);
        // Another task: another action dimension, and the paper's widths besides.
        let other = SkilPolicyConfig::paper(20, 8, 4).with_horizons(4, 16, 8);
        assert_eq!(
            spec.first_incompatibility(&other),
            Some(("action_dim".into(), "8".into(), "4".into()))
        );
        let fewer = SkilPolicyConfig::paper(10, 8, 8).with_horizons(2, 16, 8);
        assert_eq!(
            name(spec.first_incompatibility(&fewer)).as_deref(),
            Some("num_keypoints")
        );
        let obs = spec.clone().with_obs_horizon(2);
        assert_eq!(
            spec.first_incompatibility(&obs),
            Some(("obs_horizon".into(), "4".into(), "2".into()))
        );
        // Evaluation sets the ensemble and DDIM steps over the checkpoint's.
        let eval = spec.clone().with_ensemble(3).with_inference_steps(2);
        assert_eq!(spec.first_incompatibility(&eval), None);
        assert_eq!(
            name(spec.first_difference(&eval)).as_deref(),
            Some("ensemble")
        );
        let width = spec.clone().with_d_model(32);
        assert_eq!(
            name(spec.first_incompatibility(&width)).as_deref(),
            Some("d_model")
        );
    }
}
