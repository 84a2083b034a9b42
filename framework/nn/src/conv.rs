//! 1-D convolution as one matrix product over the whole batch.
//!
//! burn-flex convolves each sample separately (im2col + GEMM per sample and output tile). With
//! the short horizons of an action chunk (T = 2…16) those GEMMs have 2–16 columns and most of
//! the time goes to packing and dispatch. Unfolding the padded input into `[B·T_out, C_in·k]`
//! and multiplying once by the `[C_in·k, C_out]` weight gives the same values with a GEMM of
//! B·T_out rows, built from differentiable burn ops (training uses it too).

use burn::nn::PaddingConfig1d;
use burn::nn::conv::Conv1d;
use burn::tensor::Tensor;
use burn::tensor::ops::PadMode;

/// `conv.forward(x)` for `x` `[B, C_in, T]` computed as unfold + one matmul. Falls back to
/// `conv.forward` for grouped or dilated convolutions and for padding other than explicit or
/// valid.
pub fn conv1d_gemm(conv: &Conv1d, x: Tensor<3>) -> Tensor<3> {
    let (left, right) = match conv.padding {
        PaddingConfig1d::Explicit(l, r) => (l, r),
        PaddingConfig1d::Valid => (0, 0),
        _ => return conv.forward(x),
    };
    if conv.groups != 1 || conv.dilation != 1 {
        return conv.forward(x);
    }
    let [b, c_in, _] = x.dims();
    let k = conv.kernel_size;
    let weight = conv.weight.val();
    let [c_out, _, _] = weight.dims();
    let x = if left + right > 0 {
        x.pad([(left, right)], PadMode::Constant(0.0))
    } else {
        x
    };
    // [B, C_in, T_out, k] → [B, T_out, C_in, k] → [B·T_out, C_in·k].
    let windows: Tensor<4> = x.unfold(2, k, conv.stride);
    let [_, _, t_out, _] = windows.dims();
    let cols = windows.swap_dims(1, 2).reshape([b * t_out, c_in * k]);
    // The weight [C_out, C_in, k] flattens in the same (channel, tap) order.
    let w = weight.reshape([c_out, c_in * k]).transpose();
    let mut y = cols.matmul(w);
    if let Some(bias) = &conv.bias {
        y = y + bias.val().unsqueeze_dim(0);
    }
    y.reshape([b, t_out, c_out]).swap_dims(1, 2)
}

#[cfg(test)]
mod tests {
    use burn::nn::PaddingConfig1d;
    use burn::nn::conv::Conv1dConfig;
    use burn::tensor::{Device, Distribution, Tensor};

    use super::conv1d_gemm;

    /// Against burn's own convolution, itself checked against PyTorch by the U-Net fixture.
    #[test]
    fn matches_burns_conv1d_for_the_unets_shapes() {
        let device = Device::flex();
        // (C_in, C_out, k, stride, padding, T): block convs, the 1×1 residual and final convs,
        // the strided downsample.
        let cases = [
            (4, 16, 5, 1, (2, 2), 8),
            (16, 16, 5, 1, (2, 2), 2),
            (16, 8, 1, 1, (0, 0), 4),
            (16, 16, 3, 2, (1, 1), 8),
            (3, 5, 3, 1, (1, 1), 1),
        ];
        for (c_in, c_out, k, stride, (l, r), t) in cases {
            let conv = Conv1dConfig::new(c_in, c_out, k)
                .with_stride(stride)
                .with_padding(PaddingConfig1d::Explicit(l, r))
                .init(&device);
            let x = Tensor::<3>::random([3, c_in, t], Distribution::Normal(0.0, 1.0), &device);
            let want = conv.forward(x.clone());
            let got = conv1d_gemm(&conv, x);
            assert_eq!(
                got.dims(),
                want.dims(),
                "case {c_in}→{c_out} k{k} s{stride}"
            );
            got.to_data()
                .assert_approx_eq::<f32>(&want.to_data(), burn::tensor::Tolerance::absolute(1e-5));
        }
    }
}
