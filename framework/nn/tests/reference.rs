//! Every block against the NumPy reference in `scripts/make_fixtures.py` (fixtures in
//! `tests/fixtures/`). Run with `--nocapture` to see the measured errors.

use std::path::PathBuf;

use burn::module::{Module, Param};
use burn::nn::LinearConfig;
use burn::nn::conv::Conv1dConfig;
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor, TensorData};
use serde_json::Value;
use skil_nn::params::{NamedTensor, NamedTensors, export_params, load_params, read_safetensors};
use skil_nn::{
    ConditionalUnet1DConfig, CosineWarmup, DdpmScheduleConfig, Ema, KeypointEncoderConfig,
    MinMaxNormalizer, OptimizerConfig, PredictionType, keep_mask_from_float,
};

/// Relative tolerance: |got − want| ≤ TOL · max(1, |want|).
const TOL: f64 = 1e-4;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

fn json(name: &str) -> Value {
    let text = std::fs::read_to_string(fixture(name)).expect("read fixture");
    serde_json::from_str(&text).expect("parse fixture")
}

fn floats(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(floats).collect(),
        Value::Number(n) => vec![n.as_f64().expect("number")],
        other => panic!("not numeric: {other}"),
    }
}

fn safetensors(name: &str) -> NamedTensors {
    let bytes = std::fs::read(fixture(name)).expect("read fixture");
    read_safetensors(&bytes, "").expect("parse fixture")
}

/// Splits a fixture into parameters (`param.` stripped) and the rest.
fn split(all: &NamedTensors) -> (NamedTensors, NamedTensors) {
    let mut params = NamedTensors::new();
    let mut io = NamedTensors::new();
    for (k, v) in all {
        match k.strip_prefix("param.") {
            Some(p) => params.insert(p.to_string(), v.clone()),
            None => io.insert(k.clone(), v.clone()),
        };
    }
    (params, io)
}

fn tensor<const D: usize>(t: &NamedTensor, device: &Device) -> Tensor<D> {
    let shape: [usize; D] = t.shape.clone().try_into().expect("rank");
    Tensor::from_data(TensorData::new(t.values.clone(), shape), device)
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f64> {
    t.try_into_vec_as::<f32>()
        .expect("read")
        .into_iter()
        .map(f64::from)
        .collect()
}

/// Asserts closeness and returns (max abs error, max relative error).
fn compare(what: &str, got: &[f64], want: &[f64]) -> (f64, f64) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    let (mut abs, mut rel) = (0.0f64, 0.0f64);
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let e = (g - w).abs();
        assert!(
            e <= TOL * w.abs().max(1.0),
            "{what}[{i}]: got {g}, want {w} (error {e:e})"
        );
        abs = abs.max(e);
        rel = rel.max(e / w.abs().max(1e-12));
    }
    eprintln!(
        "{what}: max abs error {abs:.3e}, max rel error {rel:.3e} over {} values",
        got.len()
    );
    (abs, rel)
}

// ------------------------------------------------------------------- schedule

#[test]
fn schedule_alphas_cumprod_and_betas() {
    let f = json("schedule.json");
    let s = DdpmScheduleConfig::new().init().expect("schedule");
    compare("betas", s.betas(), &floats(&f["betas"]));
    compare(
        "alphas_cumprod",
        s.alphas_cumprod(),
        &floats(&f["alphas_cumprod"]),
    );
    // ᾱ spans 7 decades: check the relative error too.
    for (g, w) in s.alphas_cumprod().iter().zip(floats(&f["alphas_cumprod"])) {
        assert!((g - w).abs() <= 1e-9 * w, "alphas_cumprod {g} vs {w}");
    }
    let ts: Vec<usize> = floats(&f["ddim_timesteps"])
        .iter()
        .map(|t| *t as usize)
        .collect();
    assert_eq!(s.ddim(10).expect("ddim").timesteps(), ts.as_slice());
}

#[test]
fn schedule_add_noise() {
    let f = &json("schedule.json")["add_noise"];
    let device = Device::flex();
    let s = DdpmScheduleConfig::new().init().expect("schedule");
    let shape: [usize; 3] = floats(&f["shape"])
        .iter()
        .map(|x| *x as usize)
        .collect::<Vec<_>>()
        .try_into()
        .expect("rank 3");
    let t = |k: &str| {
        let v: Vec<f32> = floats(&f[k]).iter().map(|x| *x as f32).collect();
        Tensor::<3>::from_data(TensorData::new(v, shape), &device)
    };
    let ts: Vec<usize> = floats(&f["timesteps"])
        .iter()
        .map(|t| *t as usize)
        .collect();
    let noisy = s.add_noise(t("x0"), t("noise"), &ts).expect("add_noise");
    compare("add_noise", &values(noisy), &floats(&f["noisy"]));
}

fn ddim_run(prediction: PredictionType, key: &str) {
    let f = &json("schedule.json")["ddim"];
    let device = Device::flex();
    let s = DdpmScheduleConfig::new()
        .with_prediction_type(prediction)
        .init()
        .expect("schedule");
    let sampler = s.ddim(10).expect("ddim");
    let shape: [usize; 3] = floats(&f["shape"])
        .iter()
        .map(|x| *x as usize)
        .collect::<Vec<_>>()
        .try_into()
        .expect("rank 3");
    let a = shape[2];
    let to32 = |k: &str| -> Vec<f32> { floats(&f[k]).iter().map(|x| *x as f32).collect() };
    let m = Tensor::<2>::from_data(TensorData::new(to32("model_matrix"), [a, a]), &device);
    let c = Tensor::<3>::from_data(TensorData::new(to32("model_bias"), [1, 1, a]), &device);
    let x_t = Tensor::<3>::from_data(TensorData::new(to32("x_T"), shape), &device);
    // The fixture's model: x @ M + 0.01 t c (t the same for the whole batch).
    let mut seen = Vec::new();
    let out = sampler
        .sample(x_t, |x, t| {
            let [b, h, _] = x.dims();
            let tv = values(t.clone())[0];
            seen.push(tv as usize);
            let lin = x.reshape([b * h, a]).matmul(m.clone()).reshape([b, h, a]);
            Ok(lin + c.clone().mul_scalar(0.01 * tv))
        })
        .expect("sample");
    assert_eq!(seen, sampler.timesteps());
    compare(
        &format!("ddim 10-step {key}"),
        &values(out),
        &floats(&f["runs"][key]["final"]),
    );
}

#[test]
fn ddim_sampling_sample_prediction() {
    ddim_run(PredictionType::Sample, "sample");
}

#[test]
fn ddim_sampling_epsilon_prediction() {
    ddim_run(PredictionType::Epsilon, "epsilon");
}

// ------------------------------------------------------------------- encoder

#[test]
fn keypoint_encoder_forward_and_mask() {
    let device = Device::flex();
    let (params, io) = split(&safetensors("encoder.safetensors"));
    let enc = KeypointEncoderConfig::new(8)
        .with_d_model(16)
        .with_n_heads(4)
        .with_d_ff(32)
        .with_n_layers(2)
        .init(&device)
        .expect("init");
    let enc = load_params(enc, &params).expect("load");
    let x: Tensor<3> = tensor(&io["io.x"], &device);
    let out = enc.forward(x.clone(), None).expect("forward");
    compare(
        "encoder",
        &values(out),
        &io["io.out"]
            .values
            .iter()
            .map(|v| f64::from(*v))
            .collect::<Vec<_>>(),
    );
    let keep = keep_mask_from_float(tensor(&io["io.keep"], &device));
    let out = enc.forward_masked(x, keep, None).expect("forward");
    compare(
        "encoder masked",
        &values(out),
        &io["io.out_masked"]
            .values
            .iter()
            .map(|v| f64::from(*v))
            .collect::<Vec<_>>(),
    );
}

// ------------------------------------------------------------------- U-Net

fn unet_case(file: &str, down_dims: Vec<usize>, kernel: usize, horizons: &[usize]) {
    let device = Device::flex();
    let (params, io) = split(&safetensors(file));
    let unet = ConditionalUnet1DConfig::new(3)
        .with_global_cond_dim(5)
        .with_diffusion_step_embed_dim(8)
        .with_down_dims(down_dims)
        .with_kernel_size(kernel)
        .with_n_groups(4)
        .init(&device)
        .expect("init");
    let unet = load_params(unet, &params).expect("load");
    for h in horizons {
        let sample: Tensor<3> = tensor(&io[&format!("io.h{h}.sample")], &device);
        let t: Tensor<1> = tensor(&io[&format!("io.h{h}.timestep")], &device);
        let cond: Tensor<2> = tensor(&io[&format!("io.h{h}.cond")], &device);
        let out = unet.forward(sample, t, Some(cond)).expect("forward");
        let want: Vec<f64> = io[&format!("io.h{h}.out")]
            .values
            .iter()
            .map(|v| f64::from(*v))
            .collect();
        compare(&format!("{file} horizon {h}"), &values(out), &want);
    }
}

#[test]
fn unet_two_levels_horizons_4_and_8() {
    unet_case("unet_2level.safetensors", vec![8, 16], 5, &[4, 8]);
}

#[test]
fn unet_three_levels_horizon_8() {
    unet_case("unet_3level.safetensors", vec![8, 8, 16], 3, &[8]);
}

// ------------------------------------------------------------------- EMA

#[derive(Module, Debug)]
struct Tiny {
    linear: burn::nn::Linear,
    conv: burn::nn::conv::Conv1d,
}

fn named(f: &Value, shapes: &Value) -> NamedTensors {
    let mut out = NamedTensors::new();
    for (k, v) in f.as_object().expect("object") {
        let shape = floats(&shapes[k]).iter().map(|x| *x as usize).collect();
        let values = floats(v).iter().map(|x| *x as f32).collect();
        out.insert(k.clone(), NamedTensor { shape, values });
    }
    out
}

#[test]
fn ema_matches_diffusion_policy() {
    let f = json("ema.json");
    let device = Device::flex();
    let shapes = &f["shapes"];
    let fresh = || Tiny {
        linear: LinearConfig::new(3, 2).init(&device),
        conv: Conv1dConfig::new(2, 2, 3).init(&device),
    };
    let init = load_params(fresh(), &named(&f["init"], shapes)).expect("load init");
    let mut ema = Ema::new(init);
    for (i, step) in f["steps"].as_array().expect("steps").iter().enumerate() {
        let model = load_params(fresh(), &named(&step["params"], shapes)).expect("load");
        ema.update(&model).expect("update");
        let want_decay = step["decay"].as_f64().expect("decay");
        assert!((ema.decay() - want_decay).abs() < 1e-12, "decay {i}");
        let got = export_params(ema.model()).expect("export");
        let want = named(&step["ema"], shapes);
        for (name, w) in &want {
            let g: Vec<f64> = got[name].values.iter().map(|v| f64::from(*v)).collect();
            let w: Vec<f64> = w.values.iter().map(|v| f64::from(*v)).collect();
            compare(&format!("ema step {i} {name}"), &g, &w);
        }
    }
    assert_eq!(ema.step(), 6);
    for (s, d) in f["decay_at"].as_object().expect("decay_at") {
        let s: usize = s.parse().expect("step");
        let d = d.as_f64().expect("decay");
        assert!((ema.decay_at(s) - d).abs() < 1e-12, "decay_at({s})");
    }
    // Another architecture is refused.
    let other = Tiny {
        linear: LinearConfig::new(4, 2).init(&device),
        conv: Conv1dConfig::new(2, 2, 3).init(&device),
    };
    assert!(ema.update(&other).is_err());
}

// ------------------------------------------------------------------- normaliser

#[test]
fn unnormalised_outputs_clamp_to_the_data_limits() {
    // Dimension 0 spans [0, 2]; dimension 1 is constant 1 (a gripper held closed), which the
    // normaliser only shifts, so an output of 0.1 would un-normalise to 1.1.
    let n = MinMaxNormalizer::fit(&[[0.0f32, 1.0], [2.0, 1.0]], 2).expect("fit");
    let mut out = n.unnormalize(&[1.3, 0.1, -0.5, -0.2]).expect("unnormalize");
    assert!((out[1] - 1.1).abs() < 1e-6, "{out:?}");
    n.clamp_to_limits(&mut out).expect("clamp");
    assert_eq!(out, vec![2.0, 1.0, 0.5, 1.0]);
    assert!(
        n.clamp_to_limits(&mut [0.0; 3]).is_err(),
        "3 values are not rows of 2"
    );
}

#[test]
fn normalizer_limits_and_round_trip() {
    let f = json("normalizer.json");
    let rows: Vec<Vec<f32>> = f["data"]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| floats(r).iter().map(|x| *x as f32).collect())
        .collect();
    let n = MinMaxNormalizer::fit(&rows, 4).expect("fit");
    compare("normalizer scale", &n.scale, &floats(&f["scale"]));
    compare("normalizer offset", &n.offset, &floats(&f["offset"]));
    let x: Vec<f32> = floats(&f["x"]).iter().map(|v| *v as f32).collect();
    let y = n.normalize(&x).expect("normalize");
    compare(
        "normalized",
        &y.iter().map(|v| f64::from(*v)).collect::<Vec<_>>(),
        &floats(&f["normalized"]),
    );
    let back = n.unnormalize(&y).expect("unnormalize");
    compare(
        "round trip",
        &back.iter().map(|v| f64::from(*v)).collect::<Vec<_>>(),
        &x.iter().map(|v| f64::from(*v)).collect::<Vec<_>>(),
    );
    // The fitted data lands in [-1, 1]; the constant dimension is only shifted.
    let flat: Vec<f32> = rows.concat();
    let dn = n.normalize(&flat).expect("normalize");
    assert!(
        dn.iter()
            .all(|v| (-1.0 - 1e-6..=1.0 + 1e-6).contains(&f64::from(*v)))
    );
    assert_eq!(n.scale[2], 1.0);
    // Tensor path and serde.
    let device = Device::flex();
    let t = Tensor::<2>::from_data(TensorData::new(x.clone(), [5, 4]), &device);
    let yt = n.normalize_tensor(t).expect("tensor");
    compare(
        "normalized tensor",
        &values(yt.clone()),
        &floats(&f["normalized"]),
    );
    let bt = n.unnormalize_tensor(yt).expect("tensor");
    compare(
        "round trip tensor",
        &values(bt),
        &x.iter().map(|v| f64::from(*v)).collect::<Vec<_>>(),
    );
    let text = serde_json::to_string(&n).expect("serialise");
    let n2: MinMaxNormalizer = serde_json::from_str(&text).expect("deserialise");
    // serde_json without `float_roundtrip` may move the last bit of an f64.
    for (a, b) in [(&n.scale, &n2.scale), (&n.offset, &n2.offset)] {
        for (x, y) in a.iter().zip(b) {
            assert!(
                (x - y).abs() <= 1e-15 * x.abs().max(1.0),
                "serde {x} vs {y}"
            );
        }
    }
    assert!(n.normalize(&[1.0, 2.0, 3.0]).is_err());
}

// ------------------------------------------------------------------- optimiser

#[test]
fn cosine_warmup_lr_values() {
    let f = json("optim.json");
    let base = f["base_lr"].as_f64().expect("lr");
    let warmup = f["warmup_steps"].as_u64().expect("warmup") as usize;
    let total = f["total_steps"].as_u64().expect("total") as usize;
    let mut s = CosineWarmup::new(base, warmup, total).expect("schedule");
    let want = floats(&f["lrs"]);
    let got: Vec<f64> = (0..want.len()).map(|i| s.lr_at(i)).collect();
    compare("cosine warm-up lr", &got, &want);
    for (i, w) in want.iter().enumerate() {
        assert!((got[i] - w).abs() <= 1e-15, "lr {i}");
    }
    // As a burn LrScheduler: step() yields lr(0), lr(1), ...
    use burn::lr_scheduler::LrScheduler;
    let stepped: Vec<f64> = (0..want.len()).map(|_| LrScheduler::step(&mut s)).collect();
    assert_eq!(stepped, got);
    assert!(CosineWarmup::new(base, 30, 20).is_err());
}

#[derive(Module, Debug)]
struct Vector {
    p: Param<Tensor<1>>,
}

#[test]
fn adamw_matches_pytorch_update() {
    let f = &json("optim.json")["adamw"];
    let device = Device::flex().autodiff();
    let init: Vec<f32> = floats(&f["init"]).iter().map(|x| *x as f32).collect();
    let n = init.len();
    let mut model = Vector {
        p: Param::from_data(TensorData::new(init, [n]), &device),
    };
    let config = OptimizerConfig::new()
        .with_beta_1(f["beta_1"].as_f64().expect("b1") as f32)
        .with_beta_2(f["beta_2"].as_f64().expect("b2") as f32)
        .with_epsilon(f["epsilon"].as_f64().expect("eps") as f32)
        .with_weight_decay(f["weight_decay"].as_f64().expect("wd") as f32);
    let mut optim = config.init();
    let grads = f["grads"].as_array().expect("grads");
    let lrs = floats(&f["lrs"]);
    let want = f["params"].as_array().expect("params");
    for (k, g) in grads.iter().enumerate() {
        let g: Vec<f32> = floats(g).iter().map(|x| *x as f32).collect();
        let g = Tensor::<1>::from_data(TensorData::new(g, [n]), &device);
        let loss = (model.p.val() * g).sum();
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(lrs[k], model, grads);
        compare(
            &format!("adamw step {}", k + 1),
            &values(model.p.val()),
            &floats(&want[k]),
        );
    }
}
