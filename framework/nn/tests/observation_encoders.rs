//! The baselines' observation encoders against direct loop implementations of the same
//! definitions (PyTorch's `conv2d`, `group_norm`, `max_pool2d` with −∞ padding, `layer_norm`,
//! robomimic's spatial softmax, DP3's point MLP with max pooling), computed in f64 from the
//! modules' own (randomised) parameters.

use std::collections::BTreeMap;

use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skil_nn::params::{ParamSlot, load_params_from};
use skil_nn::{BasicBlock, NnError, PointEncoderConfig, ResNetEncoderConfig, SpatialSoftmaxConfig};

/// An NCHW array.
#[derive(Clone, Debug)]
struct Array {
    shape: [usize; 4],
    data: Vec<f64>,
}

impl Array {
    fn zeros(shape: [usize; 4]) -> Self {
        Self {
            shape,
            data: vec![0.0; shape.iter().product()],
        }
    }
    fn at(&self, n: usize, c: usize, y: usize, x: usize) -> f64 {
        let [_, cs, h, w] = self.shape;
        self.data[((n * cs + c) * h + y) * w + x]
    }
    fn set(&mut self, n: usize, c: usize, y: usize, x: usize, v: f64) {
        let [_, cs, h, w] = self.shape;
        self.data[((n * cs + c) * h + y) * w + x] = v;
    }
}

fn conv2d(
    x: &Array,
    w: &[f32],
    c_out: usize,
    k: usize,
    stride: usize,
    bias: Option<&[f32]>,
) -> Array {
    let [b, c_in, h, wd] = x.shape;
    let pad = k / 2;
    let (ho, wo) = (
        (h + 2 * pad - k) / stride + 1,
        (wd + 2 * pad - k) / stride + 1,
    );
    let mut out = Array::zeros([b, c_out, ho, wo]);
    for n in 0..b {
        for o in 0..c_out {
            for oy in 0..ho {
                for ox in 0..wo {
                    let mut s = bias.map_or(0.0, |bs| f64::from(bs[o]));
                    for c in 0..c_in {
                        for ky in 0..k {
                            for kx in 0..k {
                                let (iy, ix) = (
                                    (oy * stride + ky) as isize - pad as isize,
                                    (ox * stride + kx) as isize - pad as isize,
                                );
                                if iy < 0 || ix < 0 || iy >= h as isize || ix >= wd as isize {
                                    continue;
                                }
                                let wv = f64::from(w[((o * c_in + c) * k + ky) * k + kx]);
                                s += wv * x.at(n, c, iy as usize, ix as usize);
                            }
                        }
                    }
                    out.set(n, o, oy, ox, s);
                }
            }
        }
    }
    out
}

fn group_norm(x: &Array, groups: usize, gamma: &[f32], beta: &[f32]) -> Array {
    let [b, c, h, w] = x.shape;
    let per = c / groups;
    let mut out = x.clone();
    for n in 0..b {
        for g in 0..groups {
            let vals: Vec<f64> = (g * per..(g + 1) * per)
                .flat_map(|ch| (0..h).flat_map(move |y| (0..w).map(move |xx| (ch, y, xx))))
                .map(|(ch, y, xx)| x.at(n, ch, y, xx))
                .collect();
            let mean = vals.iter().sum::<f64>() / vals.len() as f64;
            let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / vals.len() as f64;
            for ch in g * per..(g + 1) * per {
                for y in 0..h {
                    for xx in 0..w {
                        let v = (x.at(n, ch, y, xx) - mean) / (var + 1e-5).sqrt();
                        out.set(n, ch, y, xx, v * f64::from(gamma[ch]) + f64::from(beta[ch]));
                    }
                }
            }
        }
    }
    out
}

fn relu(mut x: Array) -> Array {
    x.data.iter_mut().for_each(|v| *v = v.max(0.0));
    x
}

fn add(mut a: Array, b: &Array) -> Array {
    a.data.iter_mut().zip(&b.data).for_each(|(x, y)| *x += y);
    a
}

/// 3×3 max-pool, stride 2, padding 1 (padded cells never win, as PyTorch's −∞ padding).
fn max_pool(x: &Array) -> Array {
    let [b, c, h, w] = x.shape;
    let (ho, wo) = ((h + 2 - 3) / 2 + 1, (w + 2 - 3) / 2 + 1);
    let mut out = Array::zeros([b, c, ho, wo]);
    for n in 0..b {
        for ch in 0..c {
            for oy in 0..ho {
                for ox in 0..wo {
                    let mut m = f64::NEG_INFINITY;
                    for ky in 0..3 {
                        for kx in 0..3 {
                            let (iy, ix) = ((oy * 2 + ky) as isize - 1, (ox * 2 + kx) as isize - 1);
                            if iy >= 0 && ix >= 0 && iy < h as isize && ix < w as isize {
                                m = m.max(x.at(n, ch, iy as usize, ix as usize));
                            }
                        }
                    }
                    out.set(n, ch, oy, ox, m);
                }
            }
        }
    }
    out
}

/// Fills every parameter of `module` with seeded values in [−0.5, 0.5] (GroupNorm scales
/// around 1), and returns them by name.
fn randomise<M: Module>(module: M, seed: u64) -> (M, BTreeMap<String, Vec<f32>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut values = BTreeMap::new();
    let module = load_params_from(
        module,
        |slot: &ParamSlot<'_>| -> Result<Vec<f32>, NnError> {
            let n: usize = slot.shape.iter().product();
            let name = slot.name();
            let offset = if name.ends_with("gamma") { 1.0 } else { 0.0 };
            let v: Vec<f32> = (0..n)
                .map(|_| offset + rng.random_range(-0.5..0.5))
                .collect();
            values.insert(name, v.clone());
            Ok(v)
        },
    )
    .expect("load");
    (module, values)
}

fn input(shape: [usize; 4], seed: u64) -> (Tensor<4>, Array) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let data: Vec<f32> = (0..shape.iter().product::<usize>())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let tensor = Tensor::<4>::from_data(TensorData::new(data.clone(), shape), &Device::flex());
    let array = Array {
        shape,
        data: data.into_iter().map(f64::from).collect(),
    };
    (tensor, array)
}

fn assert_close(got: Tensor<4>, want: &Array, what: &str) {
    assert_eq!(got.dims(), want.shape, "{what}: shape");
    let got = got.into_data().try_to_vec::<f32>().expect("values");
    let worst = got
        .iter()
        .zip(&want.data)
        .map(|(g, w)| (f64::from(*g) - w).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-4, "{what}: largest difference {worst}");
}

/// The reference of one basic block with parameters under `prefix`.
fn reference_block(
    x: &Array,
    p: &BTreeMap<String, Vec<f32>>,
    prefix: &str,
    c_out: usize,
    stride: usize,
) -> Array {
    let get = |name: &str| p[&format!("{prefix}{name}")].as_slice();
    let groups = (c_out / 16).max(1);
    let shortcut = if p.contains_key(&format!("{prefix}downsample.0.weight")) {
        let s = conv2d(x, get("downsample.0.weight"), c_out, 1, stride, None);
        group_norm(
            &s,
            groups,
            get("downsample.1.gamma"),
            get("downsample.1.beta"),
        )
    } else {
        x.clone()
    };
    let y = conv2d(x, get("conv1.weight"), c_out, 3, stride, None);
    let y = relu(group_norm(&y, groups, get("gn1.gamma"), get("gn1.beta")));
    let y = conv2d(&y, get("conv2.weight"), c_out, 3, 1, None);
    let y = group_norm(&y, groups, get("gn2.gamma"), get("gn2.beta"));
    relu(add(y, &shortcut))
}

#[test]
fn basic_block_with_projection_matches_the_definition() {
    let device = Device::flex();
    let (block, p) = randomise(BasicBlock::new(16, 32, 2, &device), 1);
    let (x, xa) = input([2, 16, 9, 7], 2);
    assert_close(
        block.forward(x),
        &reference_block(&xa, &p, "", 32, 2),
        "projection block",
    );
    let (identity, p) = randomise(BasicBlock::new(32, 32, 1, &device), 3);
    assert!(identity.downsample.is_none());
    let (x, xa) = input([1, 32, 5, 6], 4);
    assert_close(
        identity.forward(x),
        &reference_block(&xa, &p, "", 32, 1),
        "identity block",
    );
}

#[test]
fn encoder_matches_the_resnet_definition_and_predicts_its_output_size() {
    let device = Device::flex();
    let widths = [16, 32, 32, 48];
    let config = ResNetEncoderConfig::new()
        .with_widths(widths.to_vec())
        .with_blocks_per_stage(2);
    let (encoder, p) = randomise(config.init(&device).expect("init"), 5);
    let (x, xa) = input([2, 3, 20, 17], 6);
    let got = encoder.forward(x).expect("forward");

    let stem = conv2d(&xa, &p["stem.weight"], 16, 7, 2, None);
    let mut y = max_pool(&relu(group_norm(
        &stem,
        1,
        &p["stem_gn.gamma"],
        &p["stem_gn.beta"],
    )));
    for (s, &w) in widths.iter().enumerate() {
        for b in 0..2 {
            let stride = if s > 0 && b == 0 { 2 } else { 1 };
            y = reference_block(&y, &p, &format!("stages.{s}.{b}."), w, stride);
        }
    }
    assert_eq!(encoder.out_channels(), 48);
    assert_eq!(y.shape, [2, 48, encoder.out_size(20), encoder.out_size(17)]);
    assert_close(got, &y, "encoder");

    let wrong = Tensor::<4>::zeros([1, 4, 8, 8], &device);
    let err = encoder.forward(wrong).expect_err("channels");
    assert!(err.to_string().contains("images"), "{err}");
    let err = ResNetEncoderConfig::new()
        .with_widths(vec![24])
        .init(&device)
        .expect_err("groups");
    assert!(err.to_string().contains("multiple of 16"), "{err}");
}

#[test]
fn spatial_softmax_returns_each_maps_expected_position() {
    let device = Device::flex();
    let (pool, p) = randomise(
        SpatialSoftmaxConfig::new(8)
            .with_keypoints(5)
            .init(&device)
            .expect("init"),
        7,
    );
    let (x, xa) = input([2, 8, 3, 4], 8);
    let got = pool.forward(x).expect("forward");
    assert_eq!(got.dims(), [2, 10]);
    let got = got.into_data().try_to_vec::<f32>().expect("values");
    let maps = conv2d(&xa, &p["conv.weight"], 5, 1, 1, Some(&p["conv.bias"]));
    let lin = |n: usize, i: usize| -1.0 + 2.0 * i as f64 / (n - 1) as f64;
    for n in 0..2 {
        for k in 0..5 {
            let cells: Vec<(f64, f64, f64)> = (0..3)
                .flat_map(|y| (0..4).map(move |x| (y, x)))
                .map(|(y, x)| (maps.at(n, k, y, x), lin(4, x), lin(3, y)))
                .collect();
            let top = cells.iter().map(|c| c.0).fold(f64::NEG_INFINITY, f64::max);
            let z: f64 = cells.iter().map(|c| (c.0 - top).exp()).sum();
            let ex: f64 = cells.iter().map(|c| (c.0 - top).exp() * c.1).sum::<f64>() / z;
            let ey: f64 = cells.iter().map(|c| (c.0 - top).exp() * c.2).sum::<f64>() / z;
            for (got, want, axis) in [
                (got[n * 10 + 2 * k], ex, "x"),
                (got[n * 10 + 2 * k + 1], ey, "y"),
            ] {
                assert!(
                    (f64::from(got) - want).abs() < 1e-5,
                    "sample {n} keypoint {k} {axis}: {got} vs {want}"
                );
            }
        }
    }
}

/// `x W^T + b` then LayerNorm (ε = 1e-5) over each row of `x` `[n, c_in]`.
fn linear_norm(x: &[Vec<f64>], w: &[f32], b: &[f32], gamma: &[f32], beta: &[f32]) -> Vec<Vec<f64>> {
    let c_out = b.len();
    x.iter()
        .map(|row| {
            let y: Vec<f64> = (0..c_out)
                .map(|o| {
                    f64::from(b[o])
                        + row
                            .iter()
                            .enumerate()
                            .map(|(i, v)| v * f64::from(w[o * row.len() + i]))
                            .sum::<f64>()
                })
                .collect();
            let mean = y.iter().sum::<f64>() / c_out as f64;
            let var = y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / c_out as f64;
            y.iter()
                .enumerate()
                .map(|(o, v)| {
                    (v - mean) / (var + 1e-5).sqrt() * f64::from(gamma[o]) + f64::from(beta[o])
                })
                .collect()
        })
        .collect()
}

#[test]
fn point_encoder_matches_the_definition_and_ignores_the_points_order() {
    let device = Device::flex();
    let config = PointEncoderConfig::new()
        .with_widths(vec![8, 12])
        .with_out_channels(5);
    let (encoder, p) = randomise(config.init(&device).expect("init"), 9);
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let (b, n) = (2, 7);
    let pts: Vec<f32> = (0..b * n * 3)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let got = encoder
        .forward(Tensor::<3>::from_data(
            TensorData::new(pts.clone(), [b, n, 3]),
            &device,
        ))
        .expect("forward");
    assert_eq!(got.dims(), [b, 5]);
    let got = got.into_data().try_to_vec::<f32>().expect("values");
    for s in 0..b {
        let mut x: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..3)
                    .map(|c| f64::from(pts[(s * n + i) * 3 + c]))
                    .collect()
            })
            .collect();
        for l in 0..2 {
            let get = |k: &str| p[&format!("layers.{l}.{k}")].as_slice();
            x = linear_norm(
                &x,
                get("linear.weight"),
                get("linear.bias"),
                get("norm.gamma"),
                get("norm.beta"),
            )
            .into_iter()
            .map(|r| r.into_iter().map(|v| v.max(0.0)).collect())
            .collect();
        }
        let pooled: Vec<f64> = (0..12)
            .map(|c| x.iter().map(|r| r[c]).fold(f64::NEG_INFINITY, f64::max))
            .collect();
        let want = linear_norm(
            &[pooled],
            &p["project.weight"],
            &p["project.bias"],
            &p["project_norm.gamma"],
            &p["project_norm.beta"],
        );
        for (o, w) in want[0].iter().enumerate() {
            let g = f64::from(got[s * 5 + o]);
            assert!((g - w).abs() < 1e-4, "sample {s} feature {o}: {g} vs {w}");
        }
    }
    // Reversed point order, same features.
    let reversed: Vec<f32> = (0..b)
        .flat_map(|s| {
            (0..n)
                .rev()
                .flat_map(move |i| (0..3).map(move |c| (s, i, c)))
        })
        .map(|(s, i, c)| pts[(s * n + i) * 3 + c])
        .collect();
    let again = encoder
        .forward(Tensor::<3>::from_data(
            TensorData::new(reversed, [b, n, 3]),
            &device,
        ))
        .expect("forward")
        .into_data()
        .try_to_vec::<f32>()
        .expect("values");
    for (a, g) in again.iter().zip(&got) {
        assert!((a - g).abs() < 1e-5);
    }
}
