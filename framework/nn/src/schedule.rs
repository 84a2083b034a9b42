//! DDPM noise schedule and DDIM sampling, as Hugging Face diffusers' `DDPMScheduler` and
//! `DDIMScheduler` with Diffusion Policy's settings (100 train steps, `squaredcos_cap_v2`,
//! `set_alpha_to_one`, `steps_offset` 0, clip to [−1, 1], "leading" timestep spacing).

use burn::config::Config;
use burn::tensor::{Tensor, TensorData};

use crate::NnError;

/// How β_t is laid out over the train steps.
#[derive(Config, Debug, Copy, PartialEq)]
pub enum BetaSchedule {
    /// `squaredcos_cap_v2` (Nichol & Dhariwal's cosine schedule): `ᾱ(s) = cos²((s + 0.008) /
    /// 1.008 · π/2)`, `β_i = min(1 − ᾱ((i+1)/T) / ᾱ(i/T), max_beta)`.
    SquaredCosCapV2,
    /// `linear`: β from `beta_start` to `beta_end`.
    Linear,
}

/// What the denoising network predicts.
#[derive(Config, Debug, Copy, PartialEq)]
pub enum PredictionType {
    /// The clean sample x₀ (SKIL, DP3).
    Sample,
    /// The noise ε (Diffusion Policy's default).
    Epsilon,
}

/// Configuration of a [`DdpmSchedule`]; defaults are SKIL's (DP3's).
#[derive(Config, Debug)]
pub struct DdpmScheduleConfig {
    /// Train steps T.
    #[config(default = 100)]
    pub num_train_timesteps: usize,
    /// β layout.
    #[config(default = "BetaSchedule::SquaredCosCapV2")]
    pub beta_schedule: BetaSchedule,
    /// First β of the linear schedule (ignored by `squaredcos_cap_v2`).
    #[config(default = 1e-4)]
    pub beta_start: f64,
    /// Last β of the linear schedule (ignored by `squaredcos_cap_v2`).
    #[config(default = 0.02)]
    pub beta_end: f64,
    /// Cap on β for `squaredcos_cap_v2`.
    #[config(default = 0.999)]
    pub max_beta: f64,
    /// What the network predicts.
    #[config(default = "PredictionType::Sample")]
    pub prediction_type: PredictionType,
    /// Clip the predicted x₀ to [−c, c] while sampling (`None`: no clipping).
    #[config(default = "Some(1.0)")]
    pub clip_sample: Option<f64>,
}

/// The forward (noising) process: β_t, ᾱ_t = Π(1 − β_s), and [`add_noise`](Self::add_noise).
#[derive(Debug, Clone)]
pub struct DdpmSchedule {
    betas: Vec<f64>,
    alphas_cumprod: Vec<f64>,
    prediction_type: PredictionType,
    clip_sample: Option<f64>,
}

impl DdpmScheduleConfig {
    /// The schedule; fails on a non-positive step count or an invalid β range.
    pub fn init(&self) -> Result<DdpmSchedule, NnError> {
        let n = self.num_train_timesteps;
        if n == 0 {
            return Err(NnError::Config(
                "num_train_timesteps must be positive".into(),
            ));
        }
        let betas: Vec<f64> = match self.beta_schedule {
            BetaSchedule::SquaredCosCapV2 => {
                let alpha_bar = |s: f64| {
                    ((s + 0.008) / 1.008 * std::f64::consts::FRAC_PI_2)
                        .cos()
                        .powi(2)
                };
                (0..n)
                    .map(|i| {
                        let (a, b) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
                        (1.0 - alpha_bar(b) / alpha_bar(a)).min(self.max_beta)
                    })
                    .collect()
            }
            BetaSchedule::Linear => (0..n)
                .map(|i| {
                    let f = if n == 1 {
                        0.0
                    } else {
                        i as f64 / (n - 1) as f64
                    };
                    self.beta_start + f * (self.beta_end - self.beta_start)
                })
                .collect(),
        };
        if betas.iter().any(|b| !(*b > 0.0 && *b < 1.0)) {
            return Err(NnError::Config(format!(
                "every beta must lie in (0, 1) (beta_start {}, beta_end {}, max_beta {})",
                self.beta_start, self.beta_end, self.max_beta
            )));
        }
        if let Some(c) = self.clip_sample
            && (c.is_nan() || c <= 0.0)
        {
            return Err(NnError::Config(format!("clip_sample {c} must be positive")));
        }
        let mut acc = 1.0;
        let alphas_cumprod = betas
            .iter()
            .map(|b| {
                acc *= 1.0 - b;
                acc
            })
            .collect();
        Ok(DdpmSchedule {
            betas,
            alphas_cumprod,
            prediction_type: self.prediction_type,
            clip_sample: self.clip_sample,
        })
    }
}

/// `[B, 1, …, 1]` tensor of per-sample coefficients, on `like`'s device.
fn per_sample<const D: usize>(values: Vec<f32>, like: &Tensor<D>) -> Tensor<D> {
    let mut shape = [1usize; D];
    shape[0] = values.len();
    Tensor::from_data(TensorData::new(values, shape), &like.device())
}

impl DdpmSchedule {
    /// Train steps T.
    pub fn num_train_timesteps(&self) -> usize {
        self.betas.len()
    }

    /// β_t, t = 0..T.
    pub fn betas(&self) -> &[f64] {
        &self.betas
    }

    /// ᾱ_t = Π_{s ≤ t} (1 − β_s), t = 0..T.
    pub fn alphas_cumprod(&self) -> &[f64] {
        &self.alphas_cumprod
    }

    /// What the network predicts.
    pub fn prediction_type(&self) -> PredictionType {
        self.prediction_type
    }

    /// `√ᾱ_t · x₀ + √(1 − ᾱ_t) · ε` per sample, `timesteps[b]` the step of sample b.
    pub fn add_noise<const D: usize>(
        &self,
        original: Tensor<D>,
        noise: Tensor<D>,
        timesteps: &[usize],
    ) -> Result<Tensor<D>, NnError> {
        let dims = original.dims();
        if noise.dims() != dims {
            return Err(NnError::Shape {
                what: "noise (must match the clean sample)".into(),
                expected: format!("{dims:?}"),
                actual: noise.dims().to_vec(),
            });
        }
        if timesteps.len() != dims[0] {
            return Err(NnError::Shape {
                what: "timesteps (one per sample)".into(),
                expected: format!("[{}]", dims[0]),
                actual: vec![timesteps.len()],
            });
        }
        let n = self.num_train_timesteps();
        if let Some(t) = timesteps.iter().find(|t| **t >= n) {
            return Err(NnError::Config(format!("timestep {t} is outside 0..{n}")));
        }
        let a: Vec<f32> = timesteps
            .iter()
            .map(|t| self.alphas_cumprod[*t].sqrt() as f32)
            .collect();
        let s: Vec<f32> = timesteps
            .iter()
            .map(|t| (1.0 - self.alphas_cumprod[*t]).sqrt() as f32)
            .collect();
        let a = per_sample(a, &original);
        let s = per_sample(s, &original);
        Ok(original * a + noise * s)
    }

    /// The training target for the network's output: x₀ for `Sample`, ε for `Epsilon`.
    pub fn target<const D: usize>(&self, original: Tensor<D>, noise: Tensor<D>) -> Tensor<D> {
        match self.prediction_type {
            PredictionType::Sample => original,
            PredictionType::Epsilon => noise,
        }
    }

    /// A DDIM sampler over this schedule with `num_inference_steps` steps (η = 0,
    /// `set_alpha_to_one`, `steps_offset` 0, "leading" spacing).
    pub fn ddim(&self, num_inference_steps: usize) -> Result<DdimSampler, NnError> {
        let n = self.num_train_timesteps();
        if num_inference_steps == 0 || num_inference_steps > n {
            return Err(NnError::Config(format!(
                "num_inference_steps {num_inference_steps} must be in 1..={n}"
            )));
        }
        let step_ratio = n / num_inference_steps;
        let timesteps = (0..num_inference_steps)
            .rev()
            .map(|i| i * step_ratio)
            .collect();
        Ok(DdimSampler {
            alphas_cumprod: self.alphas_cumprod.clone(),
            final_alpha_cumprod: 1.0,
            timesteps,
            step_ratio,
            prediction_type: self.prediction_type,
            clip_sample: self.clip_sample,
        })
    }
}

/// Deterministic DDIM sampling (η = 0), as diffusers' `DDIMScheduler.step` with
/// `use_clipped_model_output = false`: with `Sample` prediction the ε used for the direction is
/// derived from the unclipped x₀.
#[derive(Debug, Clone)]
pub struct DdimSampler {
    alphas_cumprod: Vec<f64>,
    final_alpha_cumprod: f64,
    timesteps: Vec<usize>,
    step_ratio: usize,
    prediction_type: PredictionType,
    clip_sample: Option<f64>,
}

impl DdimSampler {
    /// The steps visited, in order: `[(n−1)·r, …, r, 0]` with `r = T / n`.
    pub fn timesteps(&self) -> &[usize] {
        &self.timesteps
    }

    /// One DDIM update from `timestep` to `timestep − r` given the network's output there.
    pub fn step<const D: usize>(
        &self,
        model_output: Tensor<D>,
        timestep: usize,
        sample: Tensor<D>,
    ) -> Result<Tensor<D>, NnError> {
        if model_output.dims() != sample.dims() {
            return Err(NnError::Shape {
                what: "model output (must match the sample)".into(),
                expected: format!("{:?}", sample.dims()),
                actual: model_output.dims().to_vec(),
            });
        }
        let n = self.alphas_cumprod.len();
        if timestep >= n {
            return Err(NnError::Config(format!(
                "timestep {timestep} is outside 0..{n}"
            )));
        }
        let a_t = self.alphas_cumprod[timestep];
        let a_prev = match timestep.checked_sub(self.step_ratio) {
            Some(p) => self.alphas_cumprod[p],
            None => self.final_alpha_cumprod,
        };
        let b_t = 1.0 - a_t;
        let (x0, eps) = match self.prediction_type {
            PredictionType::Epsilon => {
                let x0 =
                    (sample - model_output.clone().mul_scalar(b_t.sqrt())).div_scalar(a_t.sqrt());
                (x0, model_output)
            }
            PredictionType::Sample => {
                let eps =
                    (sample - model_output.clone().mul_scalar(a_t.sqrt())).div_scalar(b_t.sqrt());
                (model_output, eps)
            }
        };
        let x0 = match self.clip_sample {
            Some(c) => x0.clamp(-c, c),
            None => x0,
        };
        Ok(x0.mul_scalar(a_prev.sqrt()) + eps.mul_scalar((1.0 - a_prev).sqrt()))
    }

    /// The full sampling loop from `noise` (x_T): for each of [`timesteps`](Self::timesteps),
    /// `x = step(model(x, t), t, x)`, where `model` gets the sample and the step as a `[B]`
    /// float tensor (the [`ConditionalUnet1D`](crate::ConditionalUnet1D) signature).
    pub fn sample<F>(&self, noise: Tensor<3>, mut model: F) -> Result<Tensor<3>, NnError>
    where
        F: FnMut(Tensor<3>, Tensor<1>) -> Result<Tensor<3>, NnError>,
    {
        let [b, _, _] = noise.dims();
        let device = noise.device();
        let mut x = noise;
        for &t in &self.timesteps {
            let steps = Tensor::<1>::full([b], t as f32, &device);
            let out = model(x.clone(), steps)?;
            x = self.step(out, t, x)?;
        }
        Ok(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leading_timesteps_and_errors() {
        let s = DdpmScheduleConfig::new().init().expect("schedule");
        let d = s.ddim(10).expect("ddim");
        assert_eq!(d.timesteps(), &[90, 80, 70, 60, 50, 40, 30, 20, 10, 0]);
        assert!(s.ddim(0).is_err());
        assert!(s.ddim(101).is_err());
        let device = burn::tensor::Device::flex();
        let x = Tensor::<3>::zeros([2, 4, 3], &device);
        assert!(s.add_noise(x.clone(), x.clone(), &[1]).is_err());
        assert!(s.add_noise(x.clone(), x.clone(), &[1, 100]).is_err());
        let y = Tensor::<3>::zeros([2, 4, 2], &device);
        let err = d.step(y, 90, x).expect_err("shape");
        assert!(err.to_string().contains("[2, 4, 2]"), "{err}");
    }
}
