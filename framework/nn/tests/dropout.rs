//! `skil_nn::dropout` takes its masks from the caller's [`DropoutStream`], never from the
//! device's process-wide generator.

use burn::nn::DropoutConfig;
use burn::tensor::{Device, Distribution, Tensor};
use skil_nn::{DropoutStream, dropout};

fn values(t: Tensor<2>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().expect("f32")
}

#[test]
fn inactive_without_autodiff_or_without_a_stream() {
    let layer = DropoutConfig::new(0.5).init();
    let x = Tensor::<2>::ones([8, 16], &Device::flex());
    let y = dropout(&layer, x.clone(), Some(&mut DropoutStream::new(3)));
    assert_eq!(y.to_data(), x.to_data(), "inference must not drop");
    let device = Device::flex().autodiff();
    let x = Tensor::<2>::ones([8, 16], &device);
    assert_eq!(values(dropout(&layer, x.clone(), None)), values(x));
}

#[test]
fn the_masks_follow_the_stream_whatever_else_draws_from_the_device() {
    let layer = DropoutConfig::new(0.5).init();
    let device = Device::flex().autodiff();
    let draw = |disturb: bool| {
        let mut stream = DropoutStream::new(3);
        let first = values(dropout(
            &layer,
            Tensor::<2>::ones([8, 16], &device),
            Some(&mut stream),
        ));
        if disturb {
            // Other code using the device's generator between two masks of one pass.
            device.seed(99);
            let _ = Tensor::<1>::random([64], Distribution::Default, &device).into_data();
        }
        let second = values(dropout(
            &layer,
            Tensor::<2>::ones([8, 16], &device),
            Some(&mut stream),
        ));
        (first, second)
    };
    let (a1, a2) = draw(false);
    let (b1, b2) = draw(true);
    assert_eq!(
        (&a1, &a2),
        (&b1, &b2),
        "the device generator changed a mask"
    );
    assert!(a1.contains(&0.0) && a1.contains(&2.0));
    assert_ne!(a1, a2, "consecutive masks of one stream are different");
    let mut other = DropoutStream::new(4);
    let c = values(dropout(
        &layer,
        Tensor::<2>::ones([8, 16], &device),
        Some(&mut other),
    ));
    assert_ne!(a1, c, "another seed gives another mask");
}
