//! The backward pass is exact: in float64, the gradients of the train-mode masked RMSE at the
//! reference point (the seeded weights and batch of `tests/fixtures/smp-seeded/`) equal
//! central finite differences of the same forward pass (step 1e-9, relative error at most
//! 3.2e-5).
//!
//! This is its own test binary because it sets the flex device's default float type to f64,
//! a process-wide setting.
//!
//! Why this test exists beside `parity.rs`: at this point the loss is not smooth at float32's
//! scale. Directional central differences in float64 land on ReLU and max-pool kinks at a step
//! of 1e-8 (0.09% off for `encoder.layer1.0.conv1`, 0.3% for `encoder.conv1`) and agree with
//! the autodiff value at 1e-9 (at most 3.2e-5); at 1e-10 float64 rounding of the loss
//! already shows for the last decoder block, whose directional derivative is small (3e-4).
//! A float32 forward pass, PyTorch's or ours, differs from the exact one by about 1e-7
//! relative, enough to land on the other side of such kinks: PyTorch's float32 gradients are
//! 0.29% (last decoder block) to 0.42% (stem) from the exact float64 gradient computed here,
//! so no float32 implementation can match them to 1e-3 for the deep layers. PyTorch itself
//! confirms it: `scripts/grad_check_torch.py` recomputes smp's gradients in float64, and its
//! float32 ones are as far from those as from ours, to three digits.

use burn::module::{ModuleMapper, Param, ParamId};
use burn::prelude::*;
use burn::tensor::{DType, FloatDType, TensorData};
use gridnav_unet::SeqLayer;
use gridnav_unet::weights::{load_smp, read_f32_tensors};
use gridnav_unet::{Unet, UnetConfig, masked_rmse};
use std::collections::BTreeMap;

mod common;
use common::fixture;

/// Casts every float parameter to f64, keeping it a leaf that requires gradients.
struct ToF64;

impl ModuleMapper for ToF64 {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        param.map(|t| t.cast(FloatDType::F64).detach().require_grad())
    }
}

/// Adds `step * direction` to the one parameter with id `id`.
struct Perturb {
    id: ParamId,
    direction: Vec<f64>,
    step: f64,
}

impl ModuleMapper for Perturb {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        if param.id != self.id {
            return param;
        }
        let direction = self.direction.clone();
        let step = self.step;
        param.map(move |t| {
            let d = Tensor::<D>::from_data(TensorData::new(direction, t.shape()), &t.device());
            t + d * step
        })
    }
}

fn conv_weight(layer: &SeqLayer) -> Param<Tensor<4>> {
    match layer {
        SeqLayer::Conv(c) => c.weight.clone(),
        SeqLayer::Norm(_) => panic!("a convolution expected"),
    }
}

#[test]
fn float64_gradients_equal_finite_differences_at_the_reference_point() {
    let mut base = Device::flex();
    base.configure(FloatDType::F64).unwrap();
    let device = base.autodiff();
    let model: Unet = load_smp(UnetConfig::new().init(&device), &fixture().weights)
        .unwrap()
        .map(&mut ToF64);
    assert_eq!(model.encoder.conv1.weight.val().dtype(), DType::F64);
    let io: BTreeMap<_, _> = read_f32_tensors(&fixture().io).unwrap();
    let batch = |name: &str| {
        let (shape, values) = &io[name];
        Tensor::<4>::from_data(TensorData::new(values.clone(), shape.clone()), &device)
    };
    let loss_of = |m: &Unet| {
        let loss = masked_rmse(m.forward(batch("input")), batch("target"), batch("mask"));
        loss.into_data().convert::<f64>().try_into_vec::<f64>().unwrap()[0]
    };
    let loss = masked_rmse(model.forward(batch("input")), batch("target"), batch("mask"));
    let grads = loss.backward();
    let d = &model.decoder.blocks;
    let e = &model.encoder;
    let params = [
        ("decoder.blocks.4.conv2.0.weight", conv_weight(&d[4].conv2[0])),
        ("decoder.blocks.3.conv1.0.weight", conv_weight(&d[3].conv1[0])),
        ("encoder.layer1.0.conv1.weight", e.layer1[0].conv1.weight.clone()),
        ("encoder.conv1.weight", e.conv1.weight.clone()),
    ];
    let mut report = Vec::new();
    for (name, p) in params {
        let g: Vec<f64> = p
            .val()
            .grad(&grads)
            .unwrap()
            .into_data()
            .convert::<f64>()
            .try_into_vec()
            .unwrap();
        // A fixed pseudo-random direction in [-1, 1).
        let direction: Vec<f64> = (0..g.len())
            .map(|i| ((i * 2_654_435_761) % 1000) as f64 / 500.0 - 1.0)
            .collect();
        let autodiff: f64 = g.iter().zip(&direction).map(|(a, b)| a * b).sum();
        // At 1e-8 the step crosses kinks; at 1e-10 float64 rounding of the loss shows.
        let h = 1e-9;
        let at = |s: f64| {
            loss_of(&model.clone().map(&mut Perturb {
                id: p.id,
                direction: direction.clone(),
                step: s * h,
            }))
        };
        let fd = (at(1.0) - at(-1.0)) / (2.0 * h);
        let err = ((fd - autodiff) / fd).abs();
        // Measured: 1.0e-7 to 3.2e-5.
        assert!(err <= 2e-4, "{name}: finite difference {fd}, autodiff {autodiff}");

        let torch = &io[&format!("grad.{name}")].1;
        let norm = torch.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
        let dist = g
            .iter()
            .zip(torch)
            .map(|(a, b)| (a - *b as f64).powi(2))
            .sum::<f64>()
            .sqrt();
        report.push((name, dist / norm));
    }
    // PyTorch's float32 gradients against the exact ones: measured 2.9e-3, 3.9e-3, 4.1e-3,
    // 4.2e-3. Every layer is right (a wrong one is off by order 1), so these bound how close
    // any float32 implementation can come to the reference.
    for (name, err) in &report {
        assert!(
            *err <= 2e-2,
            "{name}: PyTorch's float32 gradient is {err} from the exact one"
        );
    }
    println!("PyTorch float32 vs exact float64 gradients (relative L2): {report:?}");
}
