//! Data-parallel training (`train --devices`), checked on the CPU with two flex replicas: the
//! code path of several GPUs, the same sums.

use gridnav_generator::{GeneratorConfig, LabelSource, Sample};
use gridnav_trainer::{LrSchedule, Opening, TrainConfig, metrics, train_on};
use gridnav_trainer::{TrainLoss, files, seeded_init};
use gridnav_trainer::{TrainOptimizer, forward_backward};
use gridnav_unet::burn::prelude::*;
use gridnav_unet::weights::state_dict;
use std::sync::atomic::AtomicBool;

/// Model initialisation draws from burn's process-wide device RNG: tests take turns.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn samples(n: usize) -> Vec<Sample> {
    let mut source = LabelSource::new(&GeneratorConfig::default(), 3).unwrap();
    (0..n).map(|_| source.next_sample().unwrap()).collect()
}

/// On the batch `[a, b, a, b]` each of two shards `[a, b]` has the whole batch's BatchNorm
/// statistics, so data parallelism must give exactly the one-device loss and gradient (up
/// to the order of float sums): the RMSE is one RMSE over the batch, not a mean of the
/// shards' RMSEs (which would differ wherever the shards' masks differ in size).
#[test]
fn two_replicas_compute_the_one_device_loss_and_gradient() {
    let _turn = serial();
    let device = Device::flex().autodiff();
    let model = seeded_init(&device, 5);
    let ab = samples(2);
    let batch: Vec<Sample> = ab.iter().chain(&ab).cloned().collect();
    let one = forward_backward(
        &model,
        &batch,
        64,
        64,
        std::slice::from_ref(&device),
        TrainLoss::Rmse,
    );
    let two = forward_backward(
        &model,
        &batch,
        64,
        64,
        &[device.clone(), device.clone()],
        TrainLoss::Rmse,
    );
    assert!(
        (one.loss - two.loss).abs() <= 1e-5 * one.loss,
        "loss: one device {}, two {}",
        one.loss,
        two.loss
    );
    // The gradients, scaled to the loss's.
    let head = match &model.segmentation_head[0] {
        gridnav_unet::SeqLayer::Conv(c) => c.weight.clone(),
        gridnav_unet::SeqLayer::Norm(_) => unreachable!("the head is a convolution"),
    };
    let conv_of = |l: &gridnav_unet::SeqLayer| match l {
        gridnav_unet::SeqLayer::Conv(c) => c.weight.clone(),
        gridnav_unet::SeqLayer::Norm(_) => unreachable!("a convolution"),
    };
    let last_block = conv_of(&model.decoder.blocks[4].conv2[0]);
    // Deeper layers differ by more (measured: decoder block 3 1.7e-4, the stem 3%): at random
    // weights the loss has ReLU and max-pool kinks closer than float32 rounding, which two
    // batch sizes' different summation orders fall on either side of (the parity tests meet
    // the same against PyTorch). The head's and the last block's agree to 3e-7 and 7e-6.
    for (name, param, tolerance) in [("head", head, 1e-5), ("decoder block 4", last_block, 1e-4)] {
        let g1 = one.grads.get::<4>(param.id).unwrap() * one.factor;
        let g2 = two.grads.get::<4>(param.id).unwrap() * two.factor;
        let norm = g1.clone().powi_scalar(2).sum().sqrt().into_scalar::<f32>();
        let err = (g1 - g2).powi_scalar(2).sum().sqrt().into_scalar::<f32>();
        assert!(norm > 0.0, "{name}: no gradient");
        assert!(
            err <= tolerance * norm,
            "{name}: relative gradient error {}",
            err / norm
        );
    }
    // And the update that follows agrees.
    let before = head_weight(&model);
    let mut o1 = TrainOptimizer::new(&Device::flex());
    let mut o2 = TrainOptimizer::new(&Device::flex());
    let (m1, n1) = o1.step(1e-3, model.clone(), one, Some(0.5));
    let (m2, n2) = o2.step(1e-3, model, two, Some(0.5));
    // The global norm is dominated by the deep layers' kink noise (measured 0.16% apart).
    assert!((n1 - n2).abs() <= 1e-2 * n1, "gradient norm {n1} vs {n2}");
    let (w1, w2) = (head_weight(&m1), head_weight(&m2));
    let moved = (w1.clone() - before).abs().max().into_scalar::<f32>();
    let diff = (w1 - w2).abs().max().into_scalar::<f32>();
    assert!(
        moved > 0.0 && diff <= 1e-3 * moved,
        "update differs by {diff}, moved {moved}"
    );
}

/// The segmentation head's convolution weights.
fn head_weight(model: &gridnav_unet::Unet) -> Tensor<4> {
    match &model.segmentation_head[0] {
        gridnav_unet::SeqLayer::Conv(c) => c.weight.val(),
        gridnav_unet::SeqLayer::Norm(_) => unreachable!("the head is a convolution"),
    }
}

fn config(steps: u64) -> TrainConfig {
    TrainConfig {
        steps,
        batch: 3,
        schedule: LrSchedule::Constant,
        log_every: 1,
        validate_every: 1000,
        checkpoint_every: 1000,
        validation_samples: 1,
        validation_stride: 1,
        validation_seeds: vec![9000],
        generator: GeneratorConfig {
            shuffle_buffer: 8,
            queue: 4,
            workers: 2,
            ..GeneratorConfig::default()
        },
        ..TrainConfig::default()
    }
}

/// The same config on the same two replicas trains the same model twice (uneven shards of
/// a batch of 3), and a run cannot ask for more devices than samples.
#[test]
fn a_data_parallel_run_is_reproducible() {
    let _turn = serial();
    let stop = AtomicBool::new(false);
    let devices = [Device::flex(), Device::flex()];
    let run = |name: &str| {
        let dir = std::env::temp_dir().join(format!("gridnav-parallel-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let out = train_on(&config(2), &dir, Opening::Fresh, &devices, &stop, |_| {}).unwrap();
        assert_eq!(out.state.step, 2);
        let (model, _) =
            gridnav_unet::checkpoint::load(&dir.join(files::CHECKPOINT), &Device::flex()).unwrap();
        let losses: Vec<f64> = metrics::read(&dir.join(files::METRICS))
            .unwrap()
            .iter()
            .map(|r| r.train_loss)
            .collect();
        let _ = std::fs::remove_dir_all(&dir);
        (state_dict(&model).unwrap(), losses)
    };
    let (a, la) = run("a");
    let (b, lb) = run("b");
    assert_eq!(la.len(), 2);
    assert!(la.iter().all(|l| l.is_finite() && *l > 0.0), "{la:?}");
    assert_eq!(la, lb, "the losses differ between two identical runs");
    assert_eq!(a.len(), b.len());
    let differing: Vec<&str> = a
        .iter()
        .zip(&b)
        .filter(|(x, y)| x != y)
        .map(|(x, _)| x.0.as_str())
        .collect();
    assert!(
        differing.is_empty(),
        "tensors differ between two identical runs: {differing:?}"
    );
    let dir = std::env::temp_dir().join(format!("gridnav-parallel-{}-many", std::process::id()));
    let many = vec![Device::flex(); 4];
    let err = train_on(&config(1), &dir, Opening::Fresh, &many, &stop, |_| {}).unwrap_err();
    assert!(err.to_string().contains("4 devices for a batch of 3"), "{err}");
}
