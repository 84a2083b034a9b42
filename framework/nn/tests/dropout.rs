//! `skil_nn::dropout` under `Device::seed`. Its own test binary: the device generator is
//! process-wide, and a test drawing random tensors on another thread between the seed and the
//! mask (as the unit tests of this crate do) would make the two draws differ.

use burn::nn::DropoutConfig;
use burn::tensor::{Device, Tensor};
use skil_nn::dropout;

#[test]
fn inactive_without_autodiff_and_reproducible_with_a_seeded_device() {
    let layer = DropoutConfig::new(0.5).init();
    let x = Tensor::<2>::ones([8, 16], &Device::flex());
    let y = dropout(&layer, x.clone());
    assert_eq!(y.to_data(), x.to_data(), "inference must not drop");

    let device = Device::flex().autodiff();
    let draw = || {
        device.seed(3);
        dropout(&layer, Tensor::<2>::ones([8, 16], &device))
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32")
    };
    let (a, b) = (draw(), draw());
    assert_eq!(a, b, "the same device seed gives the same mask");
    assert!(a.contains(&0.0) && a.contains(&2.0));
}
