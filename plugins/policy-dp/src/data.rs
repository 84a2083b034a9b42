//! Training data: each episode's frames prepared once — images resized to the policy's image
//! size (bytes, so that 20 demonstrations of 300 frames at 84² take 127 MB) or point clouds
//! sampled to K points —, its normalised states and actions, the padded windows Diffusion
//! Policy samples, and batches (random crops of the images).

use burn::tensor::{Device, Tensor, TensorData};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::image::ResizedImage;
use crate::model::{DpBatch, ObsTensor};
use crate::{DpError, DpNormalizer, DpPolicyConfig, Observation};

/// What one frame shows the policy besides the state.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameObs {
    /// The camera image, resized.
    Image(ResizedImage),
    /// The point cloud, `[K, 3]` flat (normalised once training has fitted the normaliser).
    Points(Vec<f32>),
}

/// One episode, ready to sample from.
pub(crate) struct ImageEpisode {
    pub label: String,
    pub images: Vec<FrameObs>,
    /// Normalised `[T, S]`.
    pub states: Vec<f32>,
    /// Normalised `[T, A]`.
    pub actions: Vec<f32>,
}

impl ImageEpisode {
    pub fn frames(&self) -> usize {
        self.images.len()
    }
}

/// A training sample: episode index and first frame of the T_p-frame window (negative: padded
/// with the first frame, as Diffusion Policy pads T_o − 1 frames before each episode).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Window {
    pub episode: usize,
    pub start: i64,
}

/// Every window of the episodes `idx`: starts from −(T_o − 1) to T − T_p + T_a − 1, the frames
/// past the end repeating the last (Diffusion Policy's `SequenceSampler` padding).
pub(crate) fn windows(
    episodes: &[ImageEpisode],
    idx: &[usize],
    config: &DpPolicyConfig,
) -> Vec<Window> {
    let (t_o, t_p, t_a) = (
        config.obs_horizon as i64,
        config.prediction_horizon as i64,
        config.action_horizon as i64,
    );
    let mut out = Vec::new();
    for &e in idx {
        let t = episodes[e].frames() as i64;
        for start in -(t_o - 1)..=(t - t_p + t_a - 1) {
            out.push(Window { episode: e, start });
        }
    }
    out
}

/// A batch on the host: images or points, states, actions, noise and diffusion steps.
pub(crate) struct HostBatch {
    pub observation: Observation,
    /// Images `[B·T_o, 3, c, c]` or points `[B·T_o, K, 3]`, flat.
    pub images: Vec<f32>,
    pub states: Vec<f32>,
    pub actions: Vec<f32>,
    pub noise: Vec<f32>,
    pub timesteps: Vec<usize>,
    pub size: usize,
}

/// A standard normal draw (Box–Muller).
pub(crate) fn gaussian(rng: &mut ChaCha8Rng) -> f32 {
    let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.random::<f64>();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// The batch of `windows`: random crops when `augment` (training), centred ones otherwise;
/// noise and steps from `rng`.
pub(crate) fn assemble(
    episodes: &[ImageEpisode],
    windows: &[Window],
    config: &DpPolicyConfig,
    rng: &mut ChaCha8Rng,
    augment: bool,
) -> Result<HostBatch, DpError> {
    let (t_o, t_p) = (config.obs_horizon, config.prediction_horizon);
    let (s, a, c) = (config.state_dim, config.action_dim, config.crop_size);
    let b = windows.len();
    let per_frame = match config.observation {
        Observation::Image => 3 * c * c,
        Observation::PointCloud => 3 * config.points,
    };
    let mut batch = HostBatch {
        observation: config.observation,
        images: Vec::with_capacity(b * t_o * per_frame),
        states: Vec::with_capacity(b * t_o * s),
        actions: Vec::with_capacity(b * t_p * a),
        noise: Vec::with_capacity(b * t_p * a),
        timesteps: Vec::with_capacity(b),
        size: b,
    };
    for w in windows {
        let e = &episodes[w.episode];
        let last = e.frames() as i64 - 1;
        let frame = |k: usize| (w.start + k as i64).clamp(0, last) as usize;
        for k in 0..t_o {
            let f = frame(k);
            match &e.images[f] {
                FrameObs::Image(image) => {
                    let (top, left) = if augment {
                        let room = image.side - c;
                        (rng.random_range(0..=room), rng.random_range(0..=room))
                    } else {
                        image.centre(c)
                    };
                    image.crop_into(c, top, left, &mut batch.images)?;
                }
                FrameObs::Points(points) => batch.images.extend_from_slice(points),
            }
            batch
                .states
                .extend_from_slice(&e.states[f * s..(f + 1) * s]);
        }
        for k in 0..t_p {
            let f = frame(k);
            batch
                .actions
                .extend_from_slice(&e.actions[f * a..(f + 1) * a]);
        }
    }
    batch.noise = (0..b * t_p * a).map(|_| gaussian(rng)).collect();
    batch.timesteps = (0..b)
        .map(|_| rng.random_range(0..config.train_timesteps))
        .collect();
    Ok(batch)
}

impl HostBatch {
    /// The batch's tensors: `(observation, actions, noise)`.
    pub fn upload(
        self,
        config: &DpPolicyConfig,
        device: &Device,
    ) -> (DpBatch, Tensor<3>, Tensor<3>) {
        let (b, t_o, t_p) = (self.size, config.obs_horizon, config.prediction_horizon);
        let (s, a, c) = (config.state_dim, config.action_dim, config.crop_size);
        let t3 = |v: Vec<f32>, shape: [usize; 3]| {
            Tensor::<3>::from_data(TensorData::new(v, shape), device)
        };
        let obs = match self.observation {
            Observation::Image => ObsTensor::Images(Tensor::<4>::from_data(
                TensorData::new(self.images, [b * t_o, 3, c, c]),
                device,
            )),
            Observation::PointCloud => {
                ObsTensor::Points(t3(self.images, [b * t_o, config.points, 3]))
            }
        };
        let obs = DpBatch {
            obs,
            states: t3(self.states, [b, t_o, s]),
        };
        (
            obs,
            t3(self.actions, [b, t_p, a]),
            t3(self.noise, [b, t_p, a]),
        )
    }
}

/// Fits the normalisers on the training episodes' raw states, actions and (point-cloud
/// policies) points, per axis, as DP3 fits its point-cloud normaliser.
pub(crate) fn fit_normalizer(
    states: &[&[f32]],
    actions: &[&[f32]],
    frames: &[&FrameObs],
    config: &DpPolicyConfig,
) -> Result<DpNormalizer, DpError> {
    let points: Vec<f32> = frames
        .iter()
        .filter_map(|f| match f {
            FrameObs::Points(p) => Some(p.as_slice()),
            FrameObs::Image(_) => None,
        })
        .flatten()
        .copied()
        .collect();
    Ok(DpNormalizer {
        state: skil_nn::MinMaxNormalizer::fit_flat(&states.concat(), config.state_dim)?,
        action: skil_nn::MinMaxNormalizer::fit_flat(&actions.concat(), config.action_dim)?,
        points: match config.observation {
            Observation::PointCloud => Some(skil_nn::MinMaxNormalizer::fit_flat(&points, 3)?),
            Observation::Image => None,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn windows_pad_as_diffusion_policy_and_batches_have_their_shapes() {
        let config = DpPolicyConfig::cpu(1, 1)
            .with_image_size(4)
            .with_crop_size(2)
            .with_horizons(2, 4, 2);
        let image = |v: u8| {
            FrameObs::Image(ResizedImage {
                side: 4,
                pixels: vec![v; 48],
            })
        };
        let episode = ImageEpisode {
            label: "e".into(),
            images: (0..5).map(|t| image(t * 50)).collect(),
            states: (0..5).map(|t| t as f32).collect(),
            actions: (0..5).map(|t| 10.0 + t as f32).collect(),
        };
        let eps = [episode];
        let w = windows(&eps, &[0], &config);
        // T = 5, T_o = 2, T_p = 4, T_a = 2: starts −1 ..= 5 − 4 + 1 = 2.
        assert_eq!(w.iter().map(|w| w.start).collect::<Vec<_>>(), [-1, 0, 1, 2]);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let b = assemble(&eps, &[w[0], w[3]], &config, &mut rng, true).expect("batch");
        assert_eq!(b.images.len(), 2 * 2 * 3 * 4);
        // Window −1 observes frames 0, 0; window 2 observes 2, 3 and acts over 2, 3, 4, 4.
        assert_eq!(b.states, [0.0, 0.0, 2.0, 3.0]);
        assert_eq!(b.actions, [10.0, 10.0, 11.0, 12.0, 12.0, 13.0, 14.0, 14.0]);
        assert!(
            (b.images[0] - 0.0).abs() < 1e-6 && (b.images[12 * 3] - 150.0 / 255.0).abs() < 1e-6
        );
        assert!(b.timesteps.iter().all(|t| *t < config.train_timesteps));
    }
}
