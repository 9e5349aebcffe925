//! Parity with PyTorch's `segmentation_models_pytorch.Unet(resnet34)`: against the
//! repository's fixture (`tests/fixtures/smp-seeded/`, PyTorch's outputs, loss and gradients
//! for seeded weights) and, where `GRIDNAV_SMP_REFERENCE` names one, an extra reference
//! folder of the same layout (see `common`).

use burn::prelude::*;
use burn::tensor::TensorData;
use gridnav_unet::SeqLayer;
use gridnav_unet::weights::{load_smp, load_smp_counted, read_f32_tensors, smp_bytes};
use gridnav_unet::{Unet, UnetConfig, masked_rmse};
use std::collections::BTreeMap;

mod common;
use common::{Reference, fixture, references};

type Tensors = BTreeMap<String, (Vec<usize>, Vec<f32>)>;

fn io(r: &Reference) -> Tensors {
    read_f32_tensors(&r.io).unwrap()
}

fn tensor4(t: &Tensors, name: &str, device: &Device) -> Tensor<4> {
    let (shape, values) = &t[name];
    Tensor::from_data(TensorData::new(values.clone(), shape.clone()), device)
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

fn loaded(r: &Reference, device: &Device) -> Unet {
    load_smp(UnetConfig::new().init(device), &r.weights).unwrap()
}

fn max_abs(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn parameter_count_and_keys_equal_smp() {
    let device = Device::flex();
    let model = UnetConfig::new().init(&device);
    assert_eq!(model.parameter_count(), 24_445_777);
    let bytes = smp_bytes(&model, &BTreeMap::new(), BTreeMap::new()).unwrap();
    let file = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let got: BTreeMap<String, String> = file
        .tensors()
        .into_iter()
        .map(|(k, v)| (k, format!("{:?}", v.shape()).replace(' ', "")))
        .collect();
    for r in references() {
        let keys = std::fs::read_to_string(&r.keys).unwrap();
        let want: BTreeMap<String, String> = keys
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| {
                let f: Vec<&str> = l.split('\t').collect();
                (f[0].to_owned(), f[2].replace(' ', ""))
            })
            .collect();
        assert_eq!(want.len(), 278, "{}", r.name);
        assert_eq!(got, want, "{}", r.name);
    }
}

/// The largest differences of the eval-mode logits and output on `device` from PyTorch's.
fn eval_errors(r: &Reference, device: &Device) -> (f32, f32) {
    let model = loaded(r, device);
    let io = io(r);
    let x = tensor4(&io, "input", device);
    let logits = values(model.forward_logits(x.clone()));
    let output = values(model.forward(x));
    (
        max_abs(&logits, &io["logits"].1),
        max_abs(&output, &io["output"].1),
    )
}

#[test]
fn eval_logits_and_output_match_pytorch() {
    for r in references() {
        let (el, eo) = eval_errors(&r, &Device::flex());
        assert!(el <= 1e-4, "{}: logits differ by {el}", r.name);
        assert!(eo <= 1e-4, "{}: output differs by {eo}", r.name);
    }
}

/// Folding the BatchNorms into the convolutions leaves the eval-mode network the same
/// function (and still PyTorch's), and a folded model cannot be written as smp weights.
#[test]
fn folded_batch_norm_is_the_same_eval_network() {
    let device = Device::flex();
    for r in references() {
        let model = loaded(&r, &device);
        let io = io(&r);
        let x = tensor4(&io, "input", &device);
        let plain = values(model.forward_logits(x.clone()));
        let folded = model.fold_batch_norm();
        assert!(folded.is_folded());
        let fast = values(folded.forward_logits(x.clone()));
        // The second pass takes the transformed filters the first one cached: the same values.
        let cache = folded.filter_cache().expect("a folded model caches its filters");
        assert!(!cache.is_empty(), "{}: nothing cached", r.name);
        let cached = (cache.len(), cache.floats());
        assert_eq!(
            values(folded.forward_logits(x)),
            fast,
            "{}: the cached pass differs",
            r.name
        );
        assert_eq!(
            (cache.len(), cache.floats()),
            cached,
            "{}: the cache grew",
            r.name
        );
        // float32 rounding of the folded weights, through 36 layers (measured 6.8e-5).
        let diff = max_abs(&plain, &fast);
        assert!(diff <= 1e-4, "{}: folded logits differ by {diff}", r.name);
        let torch = max_abs(&fast, &io["logits"].1);
        assert!(
            torch <= 1e-4,
            "{}: folded logits differ from PyTorch's by {torch}",
            r.name
        );
        let err = smp_bytes(&folded, &BTreeMap::new(), BTreeMap::new()).unwrap_err();
        assert!(err.to_string().contains("folded"), "{err}");
    }
}

/// A train-mode forward and backward on the reference weights and batch on the plain
/// device `on`; returns the loss and the relative L2 error of each of the seven reference
/// gradients.
fn train_step_errors_on(r: &Reference, on: &Device) -> (f32, f32, Vec<(&'static str, f32)>) {
    let device = on.clone().autodiff();
    let model = loaded(r, &device);
    let io = io(r);
    let x = tensor4(&io, "input", &device);
    let target = tensor4(&io, "target", &device);
    let mask = tensor4(&io, "mask", &device);
    let loss = masked_rmse(model.forward(x), target, mask);
    let got = values(loss.clone())[0];
    let want = io["train_loss"].1[0];
    let grads = loss.backward();
    let conv_of = |l: &SeqLayer| match l {
        SeqLayer::Conv(c) => c.clone(),
        SeqLayer::Norm(_) => panic!("a convolution expected"),
    };
    let e = &model.encoder;
    let d = &model.decoder.blocks;
    let head = conv_of(&model.segmentation_head[0]);
    let ours: Vec<(&str, Vec<f32>)> = vec![
        (
            "segmentation_head.0.bias",
            values(head.bias.clone().unwrap().val().grad(&grads).unwrap()),
        ),
        (
            "segmentation_head.0.weight",
            values(head.weight.val().grad(&grads).unwrap()),
        ),
        (
            "decoder.blocks.4.conv2.0.weight",
            values(conv_of(&d[4].conv2[0]).weight.val().grad(&grads).unwrap()),
        ),
        (
            "decoder.blocks.3.conv1.0.weight",
            values(conv_of(&d[3].conv1[0]).weight.val().grad(&grads).unwrap()),
        ),
        (
            "encoder.layer4.2.bn2.weight",
            values(
                e.layer4[2]
                    .bn2
                    .as_ref()
                    .unwrap()
                    .gamma
                    .val()
                    .grad(&grads)
                    .unwrap(),
            ),
        ),
        (
            "encoder.layer1.0.conv1.weight",
            values(e.layer1[0].conv1.weight.val().grad(&grads).unwrap()),
        ),
        (
            "encoder.conv1.weight",
            values(e.conv1.weight.val().grad(&grads).unwrap()),
        ),
    ];
    let errors = ours
        .into_iter()
        .map(|(name, g)| {
            let reference = &io[&format!("grad.{name}")].1;
            let norm = reference.iter().map(|v| v * v).sum::<f32>().sqrt();
            let err = g
                .iter()
                .zip(reference)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f32>()
                .sqrt();
            (name, err / norm)
        })
        .collect();
    (got, want, errors)
}

/// [`train_step_errors_on`] flex.
fn train_step_errors(r: &Reference) -> (f32, f32, Vec<(&'static str, f32)>) {
    train_step_errors_on(r, &Device::flex())
}

/// The train-mode loss (batch statistics) and the head's gradients match PyTorch to 1e-4
/// and 1e-3.
#[test]
fn train_loss_and_head_gradients_match_pytorch() {
    for r in references() {
        let (got, want, errors) = train_step_errors(&r);
        assert!(
            ((got - want) / want).abs() <= 1e-4,
            "{}: train loss {got} vs {want}",
            r.name
        );
        for (name, err) in &errors[..2] {
            assert!(*err <= 1e-3, "{}: {name}: relative error {err}", r.name);
        }
    }
}

/// The five deeper reference gradients match PyTorch within 3%, not 1e-3: at the reference
/// point the loss has ReLU and max-pool kinks closer than float32 rounding, so PyTorch's own
/// float32 gradients are 0.29-0.50% away from the exact (float64, finite-difference checked)
/// ones; see `gradients_f64.rs`. Measured on the fixture (float32, flex with SIMD, 2
/// threads): decoder.blocks.4.conv2 0.29%, decoder.blocks.3.conv1 0.39%,
/// encoder.layer4.2.bn2 0.50%, encoder.layer1.0.conv1 0.41%, encoder.conv1 0.42%, the same
/// to three digits as PyTorch's float32 against PyTorch's float64 (`scripts/grad_check_torch.py`):
/// these gradients are PyTorch's exact ones. A wrong layer is off by order 1.
#[test]
fn deep_gradients_match_pytorch_to_float32_kink_noise() {
    for r in references() {
        let (_, _, errors) = train_step_errors(&r);
        eprintln!("{}: relative gradient errors {errors:?}", r.name);
        for (name, err) in &errors[2..] {
            assert!(
                *err <= 3e-2,
                "{}: {name}: relative error {err} (all: {errors:?})",
                r.name
            );
        }
    }
}

#[test]
fn wrong_inputs_and_files_are_clear_errors() {
    let device = Device::flex();
    let model = UnetConfig::new().init(&device);
    let bad = Tensor::<4>::zeros([1, 5, 64, 64], &device);
    assert!(
        model
            .try_forward(bad)
            .unwrap_err()
            .to_string()
            .contains("[B, 6, H, W]")
    );
    let odd = Tensor::<4>::zeros([1, 6, 48, 64], &device);
    assert!(model.try_forward(odd).is_err());
    let ok = model
        .try_forward(Tensor::<4>::zeros([2, 6, 32, 64], &device))
        .unwrap();
    assert_eq!(ok.dims(), [2, 1, 32, 64]);
    let out = values(ok);
    assert!(out.iter().all(|v| (0.0..=1.0).contains(v)));

    let dir = std::env::temp_dir().join(format!("gridnav-unet-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Truncated file.
    let r = fixture();
    let full = std::fs::read(&r.weights).unwrap();
    let truncated = dir.join("truncated.safetensors");
    std::fs::write(&truncated, &full[..full.len() / 2]).unwrap();
    let e = load_smp(UnetConfig::new().init(&device), &truncated)
        .unwrap_err()
        .to_string();
    assert!(e.contains("truncated"), "{e}");
    // Another architecture: the io file's tensors are not the model's.
    let e = load_smp(UnetConfig::new().init(&device), &r.io)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a tensor of this model"), "{e}");
    // A missing tensor and a wrong shape are named.
    let mut w = read_f32_tensors(&r.weights).unwrap();
    w.remove("decoder.blocks.2.conv2.1.running_var");
    let missing = dir.join("missing.safetensors");
    std::fs::write(&missing, gridnav_unet::weights::f32_tensors_bytes(&w).unwrap()).unwrap();
    let e = load_smp(UnetConfig::new().init(&device), &missing)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("decoder.blocks.2.conv2.1.running_var") && e.contains("missing"),
        "{e}"
    );
    let mut w = read_f32_tensors(&r.weights).unwrap();
    w.get_mut("encoder.conv1.weight").unwrap().0 = vec![64, 3, 7, 14];
    let shaped = dir.join("shape.safetensors");
    std::fs::write(&shaped, gridnav_unet::weights::f32_tensors_bytes(&w).unwrap()).unwrap();
    let e = load_smp(UnetConfig::new().init(&device), &shaped)
        .unwrap_err()
        .to_string();
    assert!(e.contains("encoder.conv1.weight") && e.contains("shape"), "{e}");
    assert!(load_smp(UnetConfig::new().init(&device), &dir.join("nowhere.safetensors")).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn weights_round_trip_through_smp_files() {
    let device = Device::flex();
    let r = fixture();
    let (model, counts) = load_smp_counted(UnetConfig::new().init(&device), &r.weights).unwrap();
    assert_eq!(counts.len(), 46, "one counter per BatchNorm");
    assert!(
        counts.values().all(|&c| c == 10),
        "the reference counted 10 batches: {counts:?}"
    );
    let bytes = smp_bytes(&model, &counts, BTreeMap::new()).unwrap();
    let dir = std::env::temp_dir().join(format!("gridnav-unet-rt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("again.safetensors");
    std::fs::write(&path, &bytes).unwrap();
    let again = load_smp(UnetConfig::new().init(&device), &path).unwrap();
    let io = io(&r);
    let x = tensor4(&io, "input", &device);
    assert_eq!(values(model.forward(x.clone())), values(again.forward(x)));
    // Every tensor of the reference file comes back bit for bit.
    let original = read_f32_tensors(&r.weights).unwrap();
    let written = read_f32_tensors(&path).unwrap();
    assert_eq!(original, written);
    let (_, counted_again) = load_smp_counted(UnetConfig::new().init(&device), &path).unwrap();
    assert_eq!(counted_again, counts, "and so does every num_batches_tracked");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The same checks on a GPU backend, in a build with `--features wgpu` or `cuda`
/// (`scripts/gpu_check.sh` runs them on Mesa's software Vulkan driver, lavapipe): burn's own
/// kernels there, this crate's convolutions on flex, PyTorch's reference for both. The
/// backend is `GRIDNAV_TEST_BACKEND` (wgpu or cuda; default: wgpu where compiled in).
#[cfg(any(feature = "wgpu", feature = "cuda"))]
mod gpu {
    use super::*;
    use burn::optim::{AdamConfig, GradientsParams};
    use gridnav_unet::BackendKind;

    fn gpu() -> Device {
        let name = std::env::var("GRIDNAV_TEST_BACKEND")
            .unwrap_or_else(|_| if cfg!(feature = "wgpu") { "wgpu" } else { "cuda" }.into());
        let backend = BackendKind::parse(&name).unwrap();
        assert!(
            !backend.is_cpu(),
            "GRIDNAV_TEST_BACKEND names a CPU backend: {name}"
        );
        backend.device().unwrap()
    }

    /// burn's GPU convolutions sum in another order than PyTorch's and this crate's CPU
    /// kernels: measured on lavapipe, the logits differ from PyTorch's by up to 1.2e-4 (flex:
    /// under 1e-4), float32 rounding through 36 layers; a wrong layer is off by order 1.
    #[test]
    fn gpu_eval_logits_and_output_match_pytorch() {
        let (el, eo) = eval_errors(&fixture(), &gpu());
        assert!(el <= 5e-4, "logits differ by {el}");
        assert!(eo <= 5e-4, "output differs by {eo}");
    }

    /// The masked RMSE of the eval-mode output (validation's loss), every tensor handed on
    /// by value as validation does, equals the one PyTorch's reference output gives: burn's
    /// GPU fusion, taking the one-channel head's output in place, once made this loss wrong
    /// at random (see `Unet::forward_logits`). Three runs, as a wrong one varied between runs.
    #[test]
    fn gpu_eval_loss_matches_the_reference_output() {
        let io = io(&fixture());
        let flex = |name: &str| tensor4(&io, name, &Device::flex());
        let want = values(masked_rmse(flex("output"), flex("target"), flex("mask")))[0];
        let device = gpu();
        for folded in [false, true] {
            let model = if folded {
                loaded(&fixture(), &device).fold_batch_norm()
            } else {
                loaded(&fixture(), &device)
            };
            for run in 0..3 {
                let batch = |name: &str| tensor4(&io, name, &device);
                let loss = masked_rmse(model.forward(batch("input")), batch("target"), batch("mask"));
                let got = values(loss)[0];
                assert!(
                    ((got - want) / want).abs() <= 1e-4,
                    "folded {folded}, run {run}: loss {got}, the reference output's {want}"
                );
            }
        }
    }

    #[test]
    fn gpu_folded_eval_network_matches_flex() {
        let io = io(&fixture());
        let run = |device: &Device| {
            let model = loaded(&fixture(), device).fold_batch_norm();
            values(model.forward_logits(tensor4(&io, "input", device)))
        };
        let diff = max_abs(&run(&gpu()), &run(&Device::flex()));
        assert!(diff <= 5e-4, "folded logits differ from flex's by {diff}");
    }

    #[test]
    fn gpu_train_loss_and_gradients_match_pytorch() {
        let (got, want, errors) = train_step_errors_on(&fixture(), &gpu());
        assert!(((got - want) / want).abs() <= 1e-4, "train loss {got} vs {want}");
        for (name, err) in &errors[..2] {
            assert!(*err <= 1e-3, "{name}: relative error {err}");
        }
        for (name, err) in &errors[2..] {
            assert!(*err <= 3e-2, "{name}: relative error {err} (all: {errors:?})");
        }
    }

    /// One whole training step (train-mode forward, masked RMSE, backward, burn's Adam at the
    /// trainer's stage-2 rate) from the reference weights gives the same network on the GPU as
    /// on flex: the reference batch's loss after the step agrees to float32 tolerance, and the
    /// step moved it by far more than that.
    #[test]
    fn gpu_training_step_matches_flex() {
        let io = io(&fixture());
        let step = |plain: &Device| {
            let device = plain.clone().autodiff();
            let model = loaded(&fixture(), &device);
            let batch = |name: &str| tensor4(&io, name, &device);
            let loss = |m: &Unet| masked_rmse(m.forward(batch("input")), batch("target"), batch("mask"));
            let before = loss(&model);
            let before_value = values(before.clone())[0];
            let grads = GradientsParams::from_grads(before.backward(), &model);
            let mut optim = AdamConfig::new().init();
            let model = optim.step(3e-4, model, grads);
            let after = values(loss(&model).detach())[0];
            (before_value, after)
        };
        let (gpu_before, gpu_after) = step(&gpu());
        let (flex_before, flex_after) = step(&Device::flex());
        assert!(
            ((gpu_before - flex_before) / flex_before).abs() <= 1e-4,
            "{gpu_before} vs {flex_before}"
        );
        let moved = (flex_after - flex_before).abs();
        let differ = (gpu_after - flex_after).abs();
        assert!(
            moved > 1e-3 * flex_before,
            "the step barely moved the loss: {flex_before} -> {flex_after}"
        );
        assert!(
            differ <= 1e-3 * flex_after,
            "after one step: gpu {gpu_after}, flex {flex_after}"
        );
        assert!(
            differ * 20.0 <= moved,
            "gpu and flex differ by {differ}, the step moved {moved}"
        );
    }
}

/// The same model with the same metadata gives the same file, byte for byte, however the
/// metadata's map happens to be ordered, and the file reads back with its metadata.
#[test]
fn an_export_is_the_same_bytes_every_time() {
    let device = Device::flex();
    let model = UnetConfig::new().init(&device);
    let meta = || {
        BTreeMap::from(["model", "source", "a", "z", "m"].map(|k| (k.to_string(), format!("value of {k}"))))
    };
    let first = smp_bytes(&model, &BTreeMap::new(), meta()).unwrap();
    for _ in 0..4 {
        assert!(smp_bytes(&model, &BTreeMap::new(), meta()).unwrap() == first);
    }
    let header = u64::from_le_bytes(first[..8].try_into().unwrap());
    assert_eq!(header % 8, 0, "the header is padded to 8 bytes");
    let (_, file) = safetensors::SafeTensors::read_metadata(&first).unwrap();
    let read: BTreeMap<String, String> = file.metadata().clone().unwrap().into_iter().collect();
    assert_eq!(read, meta());
}
