//! Shared test helpers: random Hugging Face style weights and a plain-Rust naive DINOv2.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::Path;

use skil_backbone_dinov2::{DinoV2Config, FfnKind, PosInterpolation};
use skil_core::rng::SplitMix64;

/// A tensor in Hugging Face layout.
#[derive(Debug, Clone)]
pub struct T {
    pub shape: Vec<usize>,
    pub v: Vec<f32>,
}

/// Weights by Hugging Face name.
pub type Weights = BTreeMap<String, T>;

/// A small deterministic generator of test data.
pub struct Rng(pub SplitMix64);

impl Rng {
    /// The stream of `seed`.
    pub fn new(seed: u64) -> Self {
        Self(SplitMix64::new(seed))
    }
    /// Uniform in [-s, s].
    pub fn vec(&mut self, n: usize, s: f64) -> Vec<f32> {
        (0..n)
            .map(|_| ((self.0.unit() * 2.0 - 1.0) * s) as f32)
            .collect()
    }
}

/// Random weights for `c`, every tensor (layer scales and LayerNorms included) random, so each
/// parameter's role is exercised.
pub fn random_weights(c: &DinoV2Config, seed: u64) -> Weights {
    let mut rng = Rng::new(seed);
    let mut w = Weights::new();
    let d = c.hidden_size;
    let mut put = |name: &str, shape: Vec<usize>, scale: f64, offset: f32, rng: &mut Rng| {
        let n = shape.iter().product();
        let v = rng.vec(n, scale).into_iter().map(|x| x + offset).collect();
        w.insert(name.to_string(), T { shape, v });
    };
    let p = c.patch_size;
    put("embeddings.cls_token", vec![1, 1, d], 1.0, 0.0, &mut rng);
    put("embeddings.mask_token", vec![1, d], 1.0, 0.0, &mut rng);
    if c.num_register_tokens > 0 {
        put(
            "embeddings.register_tokens",
            vec![1, c.num_register_tokens, d],
            1.0,
            0.0,
            &mut rng,
        );
    }
    put(
        "embeddings.position_embeddings",
        vec![1, 1 + c.pos_grid * c.pos_grid, d],
        1.0,
        0.0,
        &mut rng,
    );
    put(
        "embeddings.patch_embeddings.projection.weight",
        vec![d, c.num_channels, p, p],
        0.3,
        0.0,
        &mut rng,
    );
    put(
        "embeddings.patch_embeddings.projection.bias",
        vec![d],
        0.3,
        0.0,
        &mut rng,
    );
    for l in 0..c.num_layers {
        let pre = format!("encoder.layer.{l}");
        let mut lin = |name: &str, din: usize, dout: usize, rng: &mut Rng| {
            put(
                &format!("{pre}.{name}.weight"),
                vec![dout, din],
                1.0 / (din as f64).sqrt(),
                0.0,
                rng,
            );
            put(&format!("{pre}.{name}.bias"), vec![dout], 0.2, 0.0, rng);
        };
        for name in [
            "attention.attention.query",
            "attention.attention.key",
            "attention.attention.value",
            "attention.output.dense",
        ] {
            lin(name, d, d, &mut rng);
        }
        match c.ffn {
            FfnKind::Mlp => {
                lin("mlp.fc1", d, c.ffn_hidden, &mut rng);
                lin("mlp.fc2", c.ffn_hidden, d, &mut rng);
            }
            FfnKind::SwiGlu => {
                lin("mlp.weights_in", d, 2 * c.ffn_hidden, &mut rng);
                lin("mlp.weights_out", c.ffn_hidden, d, &mut rng);
            }
        }
        for n in ["norm1", "norm2"] {
            put(&format!("{pre}.{n}.weight"), vec![d], 0.5, 1.0, &mut rng);
            put(&format!("{pre}.{n}.bias"), vec![d], 0.3, 0.0, &mut rng);
        }
        for n in ["layer_scale1", "layer_scale2"] {
            put(&format!("{pre}.{n}.lambda1"), vec![d], 0.5, 0.5, &mut rng);
        }
    }
    put("layernorm.weight", vec![d], 0.5, 1.0, &mut rng);
    put("layernorm.bias", vec![d], 0.3, 0.0, &mut rng);
    w
}

/// Writes `w` as safetensors (F32) to `path`, names prefixed with `prefix`.
pub fn write_safetensors(w: &Weights, path: &Path, prefix: &str) {
    let bufs: Vec<(String, Vec<usize>, Vec<u8>)> = w
        .iter()
        .map(|(k, t)| {
            (
                format!("{prefix}{k}"),
                t.shape.clone(),
                t.v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            )
        })
        .collect();
    let views: Vec<_> = bufs
        .iter()
        .map(|(k, s, b)| {
            (
                k.clone(),
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, s.clone(), b)
                    .unwrap(),
            )
        })
        .collect();
    safetensors::serialize_to_file(views, None, path).unwrap();
}

fn cubic(x: f64, a: f64) -> f64 {
    let x = x.abs();
    if x <= 1.0 {
        (a + 2.0) * x.powi(3) - (a + 3.0) * x.powi(2) + 1.0
    } else if x < 2.0 {
        a * x.powi(3) - 5.0 * a * x.powi(2) + 8.0 * a * x - 4.0 * a
    } else {
        0.0
    }
}

/// Naive 2-D bicubic resize of a `[c][h][w]` table as PyTorch's `upsample_bicubic2d`
/// (align_corners=False, output size given): 4×4 taps per output, indices clamped.
pub fn naive_bicubic(x: &[f64], c: usize, h: usize, w: usize, oh: usize, ow: usize) -> Vec<f64> {
    let a = -0.75;
    let mut out = vec![0.0; c * oh * ow];
    for ch in 0..c {
        for oy in 0..oh {
            for ox in 0..ow {
                let sy = (oy as f64 + 0.5) * h as f64 / oh as f64 - 0.5;
                let sx = (ox as f64 + 0.5) * w as f64 / ow as f64 - 0.5;
                let (fy, fx) = (sy.floor(), sx.floor());
                let (ty, tx) = (sy - fy, sx - fx);
                let wy = [
                    cubic(ty + 1.0, a),
                    cubic(ty, a),
                    cubic(1.0 - ty, a),
                    cubic(2.0 - ty, a),
                ];
                let wx = [
                    cubic(tx + 1.0, a),
                    cubic(tx, a),
                    cubic(1.0 - tx, a),
                    cubic(2.0 - tx, a),
                ];
                let mut acc = 0.0;
                for (i, wyi) in wy.iter().enumerate() {
                    let yy = (fy as i64 - 1 + i as i64).clamp(0, h as i64 - 1) as usize;
                    for (j, wxj) in wx.iter().enumerate() {
                        let xx = (fx as i64 - 1 + j as i64).clamp(0, w as i64 - 1) as usize;
                        acc += wyi * wxj * x[(ch * h + yy) * w + xx];
                    }
                }
                out[(ch * oh + oy) * ow + ox] = acc;
            }
        }
    }
    out
}

/// Naive antialiased bicubic (a = -0.5) resize as PIL / PyTorch `antialias=True`: for each
/// output, every input within the stretched support, weights renormalised.
pub fn naive_bicubic_aa(x: &[f64], c: usize, h: usize, w: usize, oh: usize, ow: usize) -> Vec<f64> {
    let weights = |n: usize, o: usize| -> Vec<Vec<f64>> {
        let scale = n as f64 / o as f64;
        let st = scale.max(1.0);
        (0..o)
            .map(|i| {
                let center = (i as f64 + 0.5) * scale;
                let row: Vec<f64> = (0..n)
                    .map(|j| {
                        let lo = ((center - 2.0 * st + 0.5).max(0.0)) as usize;
                        let hi = ((center + 2.0 * st + 0.5) as usize).min(n);
                        if j >= lo && j < hi {
                            cubic((j as f64 + 0.5 - center) / st, -0.5)
                        } else {
                            0.0
                        }
                    })
                    .collect();
                let s: f64 = row.iter().sum();
                row.into_iter().map(|v| v / s).collect()
            })
            .collect()
    };
    let (wy, wx) = (weights(h, oh), weights(w, ow));
    let mut out = vec![0.0; c * oh * ow];
    for ch in 0..c {
        for oy in 0..oh {
            for ox in 0..ow {
                let mut acc = 0.0;
                for yy in 0..h {
                    for xx in 0..w {
                        acc += wy[oy][yy] * wx[ox][xx] * x[(ch * h + yy) * w + xx];
                    }
                }
                out[(ch * oh + oy) * ow + ox] = acc;
            }
        }
    }
    out
}

fn get(w: &Weights, name: &str) -> Vec<f64> {
    w[name].v.iter().map(|&x| f64::from(x)).collect()
}

/// `x[t][in] · W[out][in]ᵀ + b`.
fn linear(x: &[Vec<f64>], w: &Weights, name: &str) -> Vec<Vec<f64>> {
    let wt = get(w, &format!("{name}.weight"));
    let b = get(w, &format!("{name}.bias"));
    let dout = b.len();
    let din = wt.len() / dout;
    x.iter()
        .map(|row| {
            (0..dout)
                .map(|o| b[o] + (0..din).map(|i| wt[o * din + i] * row[i]).sum::<f64>())
                .collect()
        })
        .collect()
}

fn layer_norm(x: &[Vec<f64>], w: &Weights, name: &str, eps: f64) -> Vec<Vec<f64>> {
    let g = get(w, &format!("{name}.weight"));
    let b = get(w, &format!("{name}.bias"));
    x.iter()
        .map(|row| {
            let n = row.len() as f64;
            let mean = row.iter().sum::<f64>() / n;
            let var = row.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
            row.iter()
                .enumerate()
                .map(|(i, v)| (v - mean) / (var + eps).sqrt() * g[i] + b[i])
                .collect()
        })
        .collect()
}

/// erf by Simpson's rule on its integral (2000 intervals, error far below 1e-9 for |x| ≤ 6):
/// slow, but independent of any library approximation.
fn erf(x: f64) -> f64 {
    if x.abs() > 6.0 {
        return x.signum();
    }
    let n = 2000;
    let h = x / n as f64;
    let f = |t: f64| (-t * t).exp();
    let mut s = f(0.0) + f(x);
    for i in 1..n {
        s += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0 * 2.0 / std::f64::consts::PI.sqrt()
}

/// A plain-Rust, f64, loop-based DINOv2 forward of `pixels` `[c][h][w]`: all tokens after the
/// final LayerNorm, `[1 + R + N][D]`.
pub fn naive_forward(
    c: &DinoV2Config,
    w: &Weights,
    pixels: &[f64],
    h: usize,
    wd: usize,
) -> Vec<Vec<f64>> {
    let d = c.hidden_size;
    let p = c.patch_size;
    let (gh, gw) = (h / p, wd / p);
    let ch = c.num_channels;
    // Patch embedding.
    let pw = get(w, "embeddings.patch_embeddings.projection.weight");
    let pb = get(w, "embeddings.patch_embeddings.projection.bias");
    let mut tokens = vec![get(w, "embeddings.cls_token")];
    for gy in 0..gh {
        for gx in 0..gw {
            let mut t = pb.clone();
            for (o, to) in t.iter_mut().enumerate() {
                for ci in 0..ch {
                    for ky in 0..p {
                        for kx in 0..p {
                            *to += pw[((o * ch + ci) * p + ky) * p + kx]
                                * pixels[(ci * h + gy * p + ky) * wd + gx * p + kx];
                        }
                    }
                }
            }
            tokens.push(t);
        }
    }
    // Position embeddings.
    let pos = get(w, "embeddings.position_embeddings");
    let g = c.pos_grid;
    let mut table = vec![0.0; d * g * g]; // [d][g][g]
    for i in 0..g * g {
        for k in 0..d {
            table[k * g * g + i] = pos[(1 + i) * d + k];
        }
    }
    let resized = if (gh, gw) == (g, g) {
        table
    } else {
        match c.pos_interpolation {
            PosInterpolation::Bicubic => naive_bicubic(&table, d, g, g, gh, gw),
            PosInterpolation::BicubicAntialias => naive_bicubic_aa(&table, d, g, g, gh, gw),
        }
    };
    for k in 0..d {
        tokens[0][k] += pos[k];
    }
    for i in 0..gh * gw {
        for k in 0..d {
            tokens[1 + i][k] += resized[k * gh * gw + i];
        }
    }
    if c.num_register_tokens > 0 {
        let reg = get(w, "embeddings.register_tokens");
        let regs: Vec<Vec<f64>> = reg.chunks(d).map(|r| r.to_vec()).collect();
        tokens.splice(1..1, regs);
    }
    let heads = c.num_heads;
    let hd = d / heads;
    let eps = c.layer_norm_eps;
    for l in 0..c.num_layers {
        let pre = format!("encoder.layer.{l}");
        let x1 = layer_norm(&tokens, w, &format!("{pre}.norm1"), eps);
        let q = linear(&x1, w, &format!("{pre}.attention.attention.query"));
        let k = linear(&x1, w, &format!("{pre}.attention.attention.key"));
        let v = linear(&x1, w, &format!("{pre}.attention.attention.value"));
        let n = tokens.len();
        let mut ctx = vec![vec![0.0; d]; n];
        for hh in 0..heads {
            for i in 0..n {
                let scores: Vec<f64> = (0..n)
                    .map(|j| {
                        (0..hd)
                            .map(|e| q[i][hh * hd + e] * k[j][hh * hd + e])
                            .sum::<f64>()
                            / (hd as f64).sqrt()
                    })
                    .collect();
                let m = scores.iter().cloned().fold(f64::MIN, f64::max);
                let ex: Vec<f64> = scores.iter().map(|s| (s - m).exp()).collect();
                let z: f64 = ex.iter().sum();
                for e in 0..hd {
                    ctx[i][hh * hd + e] = (0..n).map(|j| ex[j] / z * v[j][hh * hd + e]).sum();
                }
            }
        }
        let attn = linear(&ctx, w, &format!("{pre}.attention.output.dense"));
        let ls1 = get(w, &format!("{pre}.layer_scale1.lambda1"));
        for (t, a) in tokens.iter_mut().zip(&attn) {
            for e in 0..d {
                t[e] += a[e] * ls1[e];
            }
        }
        let x2 = layer_norm(&tokens, w, &format!("{pre}.norm2"), eps);
        let ff = match c.ffn {
            FfnKind::Mlp => {
                let hdn: Vec<Vec<f64>> = linear(&x2, w, &format!("{pre}.mlp.fc1"))
                    .into_iter()
                    .map(|r| {
                        r.into_iter()
                            .map(|u| 0.5 * u * (1.0 + erf(u / 2f64.sqrt())))
                            .collect()
                    })
                    .collect();
                linear(&hdn, w, &format!("{pre}.mlp.fc2"))
            }
            FfnKind::SwiGlu => {
                let hdn: Vec<Vec<f64>> = linear(&x2, w, &format!("{pre}.mlp.weights_in"))
                    .into_iter()
                    .map(|r| {
                        let half = r.len() / 2;
                        (0..half)
                            .map(|i| r[i] / (1.0 + (-r[i]).exp()) * r[half + i])
                            .collect()
                    })
                    .collect();
                linear(&hdn, w, &format!("{pre}.mlp.weights_out"))
            }
        };
        let ls2 = get(w, &format!("{pre}.layer_scale2.lambda1"));
        for (t, f) in tokens.iter_mut().zip(&ff) {
            for e in 0..d {
                t[e] += f[e] * ls2[e];
            }
        }
    }
    layer_norm(&tokens, w, "layernorm", eps)
}
