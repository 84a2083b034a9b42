//! The blocks train: a few AdamW steps of encoder → U-Net on a fixed batch with the DDPM
//! noising and the sample-prediction loss lower the loss, with dropout active, and the EMA
//! follows; and a batch's gradient computed in parts on threads is the whole batch's.

use burn::module::Module;
use burn::optim::{GradientsParams, SgdConfig};
use burn::tensor::{Device, Distribution, Tensor, TensorData};
use skil_nn::parallel::{batch_parts, parallel_gradients};
use skil_nn::params::export_params;
use skil_nn::{
    ConditionalUnet1D, ConditionalUnet1DConfig, CosineWarmup, DdpmScheduleConfig, DropoutStream,
    Ema, KeypointEncoder, KeypointEncoderConfig, OptimizerConfig, keep_mask_from_float,
};

#[derive(Module, Debug)]
struct Policy {
    encoder: KeypointEncoder,
    unet: ConditionalUnet1D,
}

fn policy(device: &Device, n: usize, a: usize) -> Policy {
    Policy {
        encoder: KeypointEncoderConfig::new(n + 3)
            .with_d_model(16)
            .with_n_heads(4)
            .with_d_ff(32)
            .init(device)
            .expect("encoder"),
        unet: ConditionalUnet1DConfig::new(a)
            .with_global_cond_dim(16)
            .with_diffusion_step_embed_dim(8)
            .with_down_dims(vec![8, 16])
            .init(device)
            .expect("unet"),
    }
}

#[test]
fn encoder_and_unet_train_with_adamw() {
    let device = Device::flex().autodiff();
    device.seed(7);
    let (b, n, h, a) = (8, 6, 4, 3);
    let mut policy = policy(&device, n, a);
    let schedule = DdpmScheduleConfig::new().init().expect("schedule");
    let kp = Tensor::<3>::random([b, n, n + 3], Distribution::Normal(0.0, 1.0), &device);
    let actions = Tensor::<3>::random([b, h, a], Distribution::Uniform(-1.0, 1.0), &device);
    let noise = Tensor::<3>::random([b, h, a], Distribution::Normal(0.0, 1.0), &device);
    let steps: Vec<usize> = (0..b).map(|i| (i * 13) % 100).collect();
    let keep_values: Vec<f32> = (0..b * n)
        .map(|i| if i % 5 == 0 { 0.0 } else { 1.0 })
        .collect();
    let keep = keep_mask_from_float(Tensor::from_data(
        TensorData::new(keep_values, [b, n]),
        &device,
    ));
    let ts = Tensor::<1>::from_data(
        TensorData::new(steps.iter().map(|t| *t as f32).collect::<Vec<_>>(), [b]),
        &device,
    );
    let noisy = schedule
        .add_noise(actions.clone(), noise.clone(), &steps)
        .expect("noise");
    let target = schedule.target(actions, noise);

    let config = OptimizerConfig::new().with_lr(3e-3).with_warmup_steps(2);
    let mut optim = config.init();
    let lr: CosineWarmup = config.schedule(40).expect("schedule");
    let mut ema = Ema::new(policy.clone());
    // Each step's dropout masks come from a stream seeded with the step.
    let loss_of = |p: &Policy, step: u64| {
        let cond = p
            .encoder
            .forward_masked(
                kp.clone(),
                keep.clone(),
                Some(&mut DropoutStream::new(step)),
            )
            .expect("encode");
        let pred = p
            .unet
            .forward(noisy.clone(), ts.clone(), Some(cond))
            .expect("unet");
        (pred - target.clone()).square().mean()
    };
    let first = loss_of(&policy, 0).into_scalar::<f32>();
    let mut last = first;
    for step in 0..40 {
        let loss = loss_of(&policy, step as u64);
        last = loss.clone().into_scalar::<f32>();
        let grads = GradientsParams::from_grads(loss.backward(), &policy);
        policy = optim.step(lr.lr_at(step), policy, grads);
        ema.update(&policy).expect("ema");
    }
    eprintln!("training loss {first} -> {last} after 40 AdamW steps");
    assert!(
        last.is_finite() && last < 0.7 * first,
        "loss {first} -> {last}"
    );
    // The EMA copy evaluates on the inner (non-autodiff) backend too.
    let eval = ema.model().valid();
    let cond = eval
        .encoder
        .forward(kp.clone().inner(), None)
        .expect("encode");
    let out = eval
        .unet
        .forward(noisy.inner(), ts.inner(), Some(cond))
        .expect("unet");
    assert_eq!(out.dims(), [b, h, a]);
}

/// One SGD step of size 1 from the gradient of a batch of 7 with dropout (p = 0.1 everywhere in
/// the encoder) and a token keep-mask, computed whole and in 2 and 3 parts on threads
/// (`DropoutStream::rows` for the parts' masks): the loss values and every updated parameter
/// agree to float rounding. With `DropoutStream::new` in the parts instead the masks differ, and
/// so does the update: the check can fail.
#[test]
fn a_batch_in_parts_on_threads_gives_the_whole_batch_update() {
    let device = Device::flex().autodiff();
    device.seed(3);
    let (b, n, h, a) = (7, 5, 4, 3);
    let model = policy(&device, n, a);
    let schedule = DdpmScheduleConfig::new().init().expect("schedule");
    let kp = Tensor::<3>::random([b, n, n + 3], Distribution::Normal(0.0, 1.0), &device);
    let actions = Tensor::<3>::random([b, h, a], Distribution::Uniform(-1.0, 1.0), &device);
    let noise = Tensor::<3>::random([b, h, a], Distribution::Normal(0.0, 1.0), &device);
    let steps: Vec<usize> = (0..b).map(|i| (i * 29) % 100).collect();
    let keep_values: Vec<f32> = (0..b * n).map(|i| f32::from(i % 4 != 1)).collect();
    let keep = keep_mask_from_float(Tensor::from_data(
        TensorData::new(keep_values, [b, n]),
        &device,
    ));
    let update = |parts: usize, rows: bool| {
        let (grads, loss) = parallel_gradients(
            &model,
            &device,
            b,
            &batch_parts(b, parts),
            |p: &Policy, r: std::ops::Range<usize>| {
                let (lo, len) = (r.start, r.len());
                let mut stream = if rows {
                    DropoutStream::rows(11, lo, len, b)?
                } else {
                    DropoutStream::new(11)
                };
                let noisy = schedule.add_noise(
                    actions.clone().narrow(0, lo, len),
                    noise.clone().narrow(0, lo, len),
                    &steps[r.clone()],
                )?;
                let ts = Tensor::<1>::from_data(
                    TensorData::new(
                        steps[r.clone()]
                            .iter()
                            .map(|t| *t as f32)
                            .collect::<Vec<_>>(),
                        [len],
                    ),
                    &device,
                );
                let cond = p.encoder.forward_masked(
                    kp.clone().narrow(0, lo, len),
                    keep.clone().narrow(0, lo, len),
                    Some(&mut stream),
                )?;
                let pred = p.unet.forward(noisy, ts, Some(cond))?;
                let target = schedule.target(
                    actions.clone().narrow(0, lo, len),
                    noise.clone().narrow(0, lo, len),
                );
                Ok::<_, skil_nn::NnError>((pred - target).square().mean())
            },
        )
        .expect("gradients");
        let moved = SgdConfig::new().init().step(1.0, model.clone(), grads);
        (loss, export_params(&moved).expect("export"))
    };
    let (whole_loss, whole) = update(1, true);
    let largest = |x: &skil_nn::params::NamedTensors, y: &skil_nn::params::NamedTensors| {
        x.iter()
            .flat_map(|(name, t)| t.values.iter().zip(&y[name].values))
            .map(|(u, v)| (u - v).abs())
            .fold(0.0f32, f32::max)
    };
    let before = export_params(&model).expect("export");
    assert!(largest(&whole, &before) > 1e-3, "the step moved nothing");
    for parts in [2, 3] {
        let (loss, moved) = update(parts, true);
        assert!(
            (loss - whole_loss).abs() <= 1e-5 * whole_loss.abs().max(1.0),
            "{parts} parts: loss {loss} against {whole_loss}"
        );
        let worst = largest(&moved, &whole);
        assert!(
            worst <= 1e-5,
            "{parts} parts: a parameter differs by {worst}"
        );
    }
    let (_, other_masks) = update(2, false);
    assert!(
        largest(&other_masks, &whole) > 1e-4,
        "parts drawing their own masks should not give the whole batch's update"
    );
}
