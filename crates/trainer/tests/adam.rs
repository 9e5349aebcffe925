//! The fused Adam computes burn's Adam update.

use gridnav_trainer::FusedAdam;
use gridnav_unet::burn;
use gridnav_unet::burn::module::Module;
use gridnav_unet::burn::nn::{Linear, LinearConfig};
use gridnav_unet::burn::optim::{AdamConfig, GradientsParams};
use gridnav_unet::burn::prelude::*;
use gridnav_unet::burn::tensor::TensorData;

#[derive(Module, Debug)]
struct Net {
    a: Linear,
    b: Linear,
}

fn loss(net: &Net, x: Tensor<2>) -> Tensor<1> {
    net.b.forward(net.a.forward(x).tanh()).powf_scalar(2.0).mean()
}

fn weights(net: &Net) -> Vec<f32> {
    let mut all = net.a.weight.val().into_data().try_into_vec::<f32>().unwrap();
    all.extend(net.b.weight.val().into_data().try_into_vec::<f32>().unwrap());
    all.extend(
        net.b
            .bias
            .as_ref()
            .unwrap()
            .val()
            .into_data()
            .try_into_vec::<f32>()
            .unwrap(),
    );
    all
}

/// Ten steps of each optimizer from the same start, on the same batches, at a learning rate
/// that moves the weights: the parameters agree to float32 rounding.
#[test]
fn fused_adam_follows_burns_adam() {
    let device = Device::flex().autodiff();
    let start = Net {
        a: LinearConfig::new(40, 300).init(&device),
        b: LinearConfig::new(300, 7).init(&device),
    };
    let x: Vec<f32> = (0..16 * 40)
        .map(|i| ((i * 7919) % 101) as f32 / 50.0 - 1.0)
        .collect();
    let x = Tensor::<2>::from_data(TensorData::new(x, [16, 40]), &device);
    let mut ours = start.clone();
    let mut theirs = start.clone();
    let mut fused = FusedAdam::default().init();
    let mut burn = AdamConfig::new().init();
    for step in 0..10 {
        let lr = 1e-2 * (1.0 + step as f64 / 10.0);
        let g = GradientsParams::from_grads(loss(&ours, x.clone()).backward(), &ours);
        ours = fused.step(lr, ours, g);
        let g = GradientsParams::from_grads(loss(&theirs, x.clone()).backward(), &theirs);
        theirs = burn.step(lr, theirs, g);
    }
    let (a, b, s) = (weights(&ours), weights(&theirs), weights(&start));
    let moved = a
        .iter()
        .zip(&s)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    let diff = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    assert!(moved > 0.05, "the weights barely moved ({moved})");
    assert!(
        diff <= 1e-5,
        "fused and burn's Adam differ by {diff} after 10 steps"
    );
}
