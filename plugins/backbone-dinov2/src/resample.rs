//! Separable 1-D resampling weights, shared by the position-table interpolation (on the device,
//! as two small matrix products) and the input image resize (on the host).
//!
//! Every method maps output sample `i` to the input coordinate `(i + 0.5) · in / out − 0.5`
//! (half-pixel centres, PyTorch `align_corners=False`, ONNX `half_pixel`).

/// A 1-D resampling kernel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Cubic convolution with coefficient `a` on the 4 nearest inputs, indices clamped at the
    /// borders: PyTorch `upsample_bicubic2d` (`a = -0.75`) and ONNX `Resize(cubic,
    /// exclude_outside=0)`. No antialiasing when downscaling.
    Cubic {
        /// The kernel's `a` (PyTorch and ONNX default −0.75).
        a: f64,
    },
    /// Antialiased cubic with `a = -0.5`: the kernel is stretched by the downscaling factor and
    /// weights are renormalised at the borders (PyTorch `antialias=True`, PIL `BICUBIC`).
    CubicAntialias,
    /// Antialiased linear (triangle) kernel, stretched when downscaling (PIL `BILINEAR`).
    LinearAntialias,
}

/// The inputs and weights of one output sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Taps {
    /// Index of the first input sample.
    pub start: usize,
    /// Weights of inputs `start..start + weights.len()`.
    pub weights: Vec<f64>,
}

fn cubic(x: f64, a: f64) -> f64 {
    let x = x.abs();
    if x <= 1.0 {
        ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0
    } else if x < 2.0 {
        ((a * x - 5.0 * a) * x + 8.0 * a) * x - 4.0 * a
    } else {
        0.0
    }
}

/// Weights for resizing `input` samples to `output` samples with `method`.
pub fn taps(input: usize, output: usize, method: Method) -> Vec<Taps> {
    assert!(input > 0 && output > 0, "resample sizes must be > 0");
    let scale = input as f64 / output as f64;
    match method {
        Method::Cubic { a } => (0..output)
            .map(|i| {
                let x = (i as f64 + 0.5) * scale - 0.5;
                let x0 = x.floor();
                let t = x - x0;
                let coeffs = [
                    cubic(t + 1.0, a),
                    cubic(t, a),
                    cubic(1.0 - t, a),
                    cubic(2.0 - t, a),
                ];
                // Clamp the 4 taps x0-1..=x0+2 into the input and accumulate duplicates.
                let last = input as i64 - 1;
                let idx: Vec<usize> = (0..4)
                    .map(|k| (x0 as i64 - 1 + k).clamp(0, last) as usize)
                    .collect();
                let start = idx[0];
                let end = idx[3];
                let mut weights = vec![0.0; end - start + 1];
                for (k, &j) in idx.iter().enumerate() {
                    weights[j - start] += coeffs[k];
                }
                Taps { start, weights }
            })
            .collect(),
        Method::CubicAntialias | Method::LinearAntialias => {
            let (support, kernel): (f64, fn(f64) -> f64) = match method {
                Method::CubicAntialias => (2.0, |x| cubic(x, -0.5)),
                _ => (1.0, |x: f64| (1.0 - x.abs()).max(0.0)),
            };
            let stretch = scale.max(1.0);
            let support = support * stretch;
            (0..output)
                .map(|i| {
                    let center = scale * (i as f64 + 0.5);
                    // As PyTorch's `_compute_indices_min_size_weights_aa` and PIL's
                    // `precompute_coeffs`: truncation of a non-negative value, then clamping.
                    let xmin = ((center - support + 0.5).max(0.0) as usize).min(input - 1);
                    let xmax = ((center + support + 0.5).max(0.0) as usize).min(input);
                    let mut weights: Vec<f64> = (xmin..xmax.max(xmin + 1))
                        .map(|j| kernel((j as f64 - center + 0.5) / stretch))
                        .collect();
                    let total: f64 = weights.iter().sum();
                    if total != 0.0 {
                        weights.iter_mut().for_each(|w| *w /= total);
                    }
                    Taps {
                        start: xmin,
                        weights,
                    }
                })
                .collect()
        }
    }
}

/// The dense `output × input` matrix of [`taps`], row-major, as `f32`.
pub fn matrix(input: usize, output: usize, method: Method) -> Vec<f32> {
    let mut m = vec![0.0f32; output * input];
    for (i, t) in taps(input, output, method).into_iter().enumerate() {
        for (k, w) in t.weights.into_iter().enumerate() {
            m[i * input + t.start + k] += w as f32;
        }
    }
    m
}

/// Resizes an interleaved `h × w × c` image to `out_h × out_w` (separable, rows then columns),
/// in `f32`, in parallel over rows on the current rayon pool.
pub fn resize_image(
    data: &[f32],
    (w, h, c): (usize, usize, usize),
    (out_w, out_h): (usize, usize),
    method: Method,
) -> Vec<f32> {
    use rayon::prelude::*;
    let tx = taps(w, out_w, method);
    let ty = taps(h, out_h, method);
    // Horizontal pass: h × out_w × c.
    let mut tmp = vec![0.0f32; h * out_w * c];
    tmp.par_chunks_mut(out_w * c)
        .zip(data.par_chunks(w * c))
        .for_each(|(dst, row)| {
            for (out, t) in dst.chunks_exact_mut(c).zip(&tx) {
                for (k, &wt) in t.weights.iter().enumerate() {
                    let src = &row[(t.start + k) * c..(t.start + k + 1) * c];
                    for (o, s) in out.iter_mut().zip(src) {
                        *o += wt as f32 * s;
                    }
                }
            }
        });
    // Vertical pass: out_h × out_w × c.
    let stride = out_w * c;
    let mut out = vec![0.0f32; out_h * stride];
    out.par_chunks_mut(stride).zip(&ty).for_each(|(dst, t)| {
        for (k, &wt) in t.weights.iter().enumerate() {
            let src = &tmp[(t.start + k) * stride..(t.start + k + 1) * stride];
            for (o, s) in dst.iter_mut().zip(src) {
                *o += wt as f32 * s;
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_size_is_the_identity_for_every_method() {
        for method in [
            Method::Cubic { a: -0.75 },
            Method::CubicAntialias,
            Method::LinearAntialias,
        ] {
            let m = matrix(5, 5, method);
            for i in 0..5 {
                for j in 0..5 {
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((m[i * 5 + j] - want).abs() < 1e-12, "{method:?} {i} {j}");
                }
            }
        }
    }

    #[test]
    fn rows_sum_to_one() {
        for (i, o) in [(37, 16), (37, 12), (37, 18), (4, 9), (3, 1), (1, 3)] {
            for method in [
                Method::Cubic { a: -0.75 },
                Method::CubicAntialias,
                Method::LinearAntialias,
            ] {
                let m = matrix(i, o, method);
                for r in 0..o {
                    let s: f32 = m[r * i..(r + 1) * i].iter().sum();
                    assert!((s - 1.0).abs() < 1e-5, "{method:?} {i}->{o} row {r}: {s}");
                }
            }
        }
    }

    #[test]
    fn image_resize_equals_the_dense_matrices() {
        let (w, h, c, ow, oh) = (23, 17, 3, 9, 12);
        let data: Vec<f32> = (0..w * h * c)
            .map(|i| ((i * 37 % 101) as f32).sin())
            .collect();
        let got = resize_image(&data, (w, h, c), (ow, oh), Method::CubicAntialias);
        let (mx, my) = (
            matrix(w, ow, Method::CubicAntialias),
            matrix(h, oh, Method::CubicAntialias),
        );
        for oy in 0..oh {
            for ox in 0..ow {
                for ch in 0..c {
                    let mut want = 0.0f64;
                    for y in 0..h {
                        for x in 0..w {
                            want += f64::from(my[oy * h + y] * mx[ox * w + x])
                                * f64::from(data[(y * w + x) * c + ch]);
                        }
                    }
                    let v = got[(oy * ow + ox) * c + ch];
                    assert!((f64::from(v) - want).abs() < 1e-5, "{ox},{oy},{ch}");
                }
            }
        }
        let flat = resize_image(
            &vec![7.0; w * h * c],
            (w, h, c),
            (ow, oh),
            Method::LinearAntialias,
        );
        assert!(flat.iter().all(|v| (v - 7.0).abs() < 1e-5));
    }

    #[test]
    fn cubic_matches_a_hand_computed_2x_upsample() {
        // 2 → 4: output 1 maps to x = 0.25: taps at -1,0,1,2 clamped to 0,0,1,1.
        let t = &taps(2, 4, Method::Cubic { a: -0.75 })[1];
        let c = [
            cubic(1.25, -0.75),
            cubic(0.25, -0.75),
            cubic(0.75, -0.75),
            cubic(1.75, -0.75),
        ];
        assert_eq!(t.start, 0);
        assert!((t.weights[0] - (c[0] + c[1])).abs() < 1e-12);
        assert!((t.weights[1] - (c[2] + c[3])).abs() < 1e-12);
    }
}
