//! Native checkpoints: a bit-exact round trip, and clear errors for damaged folders.

use burn::prelude::*;
use burn::tensor::TensorData;
use gridnav_unet::UnetConfig;
use gridnav_unet::checkpoint::{self, MANIFEST_FILE, Provenance, WEIGHTS_FILE};
use gridnav_unet::weights::state_dict;

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("gridnav-ckpt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The input description gridnav's trainer records (no scaling), which the model only carries.
fn raw_scaling() -> serde_json::Value {
    serde_json::json!({"path": 1.0, "targets": 1.0})
}

#[test]
fn save_then_load_gives_the_same_model() {
    let device = Device::flex();
    let config = UnetConfig::new();
    let model = config.init(&device);
    let dir = scratch("roundtrip");
    let scaling = serde_json::json!({"path": 0.1, "targets": 0.5});
    let provenance = Provenance {
        source: "init".into(),
        steps: 7,
        details: serde_json::json!({"seed": 1}),
        batches_tracked: [("encoder.bn1.num_batches_tracked".to_string(), 3)].into(),
    };
    let written = checkpoint::save(&model, &config, &scaling, provenance, &dir).unwrap();
    let (again, manifest) = checkpoint::load(&dir, &device).unwrap();
    assert_eq!(manifest, written);
    assert_eq!(manifest.input, scaling);
    assert_eq!(manifest.provenance.steps, 7);
    assert_eq!(state_dict(&model).unwrap(), state_dict(&again).unwrap());
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "only the two files, no temporaries: {names:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A residual model starts as its input map (the head set to 0: the output is that channel,
/// exactly), stays within `[0, 1]` whatever its correction, keeps its residual channel
/// through a checkpoint, and a manifest naming a channel the model lacks is refused.
#[test]
fn a_residual_model_starts_as_its_input_map_and_keeps_it_through_a_checkpoint() {
    let device = Device::flex();
    let model = UnetConfig::new().with_in_channels(3).init(&device);
    assert!(model.clone().into_residual(3).is_none(), "no fourth channel");
    let model = model.into_residual(2).unwrap();
    assert_eq!(model.residual(), Some(2));
    let (h, w) = (32, 32);
    let values: Vec<f32> = (0..3 * h * w).map(|i| ((i * 37) % 101) as f32 / 100.0).collect();
    let x = Tensor::<4>::from_data(TensorData::new(values.clone(), [1, 3, h, w]), &device);
    let out = model.forward(x.clone()).into_data().try_to_vec::<f32>().unwrap();
    let worst = out
        .iter()
        .zip(&values[2 * h * w..])
        .map(|(o, v)| (o - v).abs())
        .fold(0.0f32, f32::max);
    assert_eq!(worst, 0.0, "the output is the map itself");
    // Any correction leaves the prediction in [0, 1].
    let pushed = x.clone().mul_scalar(3.0).sub_scalar(1.0);
    let out2 = model.forward(pushed).into_data().try_to_vec::<f32>().unwrap();
    assert!(out2.iter().all(|v| (0.0..=1.0).contains(v)));
    let dir = scratch("residual");
    let config = UnetConfig::new().with_in_channels(3).with_residual(Some(2));
    checkpoint::save(&model, &config, &raw_scaling(), Provenance::default(), &dir).unwrap();
    let (again, manifest) = checkpoint::load(&dir, &device).unwrap();
    assert_eq!(manifest.architecture.residual, Some(2));
    assert_eq!(again.forward(x).into_data().try_to_vec::<f32>().unwrap(), out);
    let text = std::fs::read_to_string(dir.join(MANIFEST_FILE)).unwrap();
    let bad = text.replace("\"residual\": 2", "\"residual\": 3");
    let e = checkpoint::parse_manifest(&bad, "m").unwrap_err().to_string();
    assert!(e.contains("residual = 3"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A residual model's correction scaled by `s` is `s` times the correction (before the
/// clamp): 0 gives the map itself, 1 the model as it was, 0.5 the midpoint; a model that is
/// not residual has no correction to scale.
#[test]
fn a_scaled_correction_blends_the_model_with_its_input_map() {
    let device = Device::flex();
    let fresh = UnetConfig::new().with_in_channels(3).init(&device);
    assert!(fresh.clone().scale_correction(0.5).is_none(), "not residual");
    // A residual model with a nonzero correction: the fresh head saved as a residual model.
    let dir = scratch("scaled");
    let config = UnetConfig::new().with_in_channels(3).with_residual(Some(2));
    checkpoint::save(&fresh, &config, &raw_scaling(), Provenance::default(), &dir).unwrap();
    let (model, _) = checkpoint::load(&dir, &device).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let (h, w) = (32, 32);
    let values: Vec<f32> = (0..3 * h * w).map(|i| ((i * 37) % 101) as f32 / 100.0).collect();
    let x = Tensor::<4>::from_data(TensorData::new(values.clone(), [1, 3, h, w]), &device);
    let sum = |m: &gridnav_unet::Unet| {
        m.forward_train(x.clone())
            .into_data()
            .try_to_vec::<f32>()
            .unwrap()
    };
    let full = sum(&model);
    let map = &values[2 * h * w..];
    assert!(
        full.iter().zip(map).any(|(f, m)| (f - m).abs() > 1e-3),
        "a correction to scale"
    );
    assert_eq!(sum(&model.clone().scale_correction(1.0).unwrap()), full);
    let zero = sum(&model.clone().scale_correction(0.0).unwrap());
    assert!(
        zero.iter().zip(map).all(|(z, m)| (z - m).abs() < 1e-6),
        "scale 0: the map"
    );
    let half = sum(&model.scale_correction(0.5).unwrap());
    for ((h, f), m) in half.iter().zip(&full).zip(map) {
        assert!(
            (h - (m + 0.5 * (f - m))).abs() < 1e-5,
            "{h} against {}",
            m + 0.5 * (f - m)
        );
    }
}

#[test]
fn damaged_checkpoints_are_clear_errors() {
    let device = Device::flex();
    let config = UnetConfig::new();
    let dir = scratch("damaged");
    checkpoint::save(
        &config.init(&device),
        &config,
        &raw_scaling(),
        Provenance::default(),
        &dir,
    )
    .unwrap();
    // A flipped byte in the weights fails the hash check.
    let w = dir.join(WEIGHTS_FILE);
    let mut bytes = std::fs::read(&w).unwrap();
    let k = bytes.len() / 2;
    bytes[k] ^= 0xff;
    std::fs::write(&w, &bytes).unwrap();
    let e = checkpoint::load(&dir, &device).unwrap_err().to_string();
    assert!(e.contains("SHA-256"), "{e}");
    // A malformed manifest.
    std::fs::write(dir.join(MANIFEST_FILE), "{\"format\": 3}").unwrap();
    let e = checkpoint::load(&dir, &device).unwrap_err().to_string();
    assert!(e.contains("manifest"), "{e}");
    // A missing folder.
    let e = checkpoint::load(&dir.join("nope"), &device)
        .unwrap_err()
        .to_string();
    assert!(e.contains(MANIFEST_FILE), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The `ndarray` backend (`--backend ndarray`, burn's own kernels) computes what flex (this
/// crate's convolutions) computes: the same weights give the same eval-mode output.
#[cfg(feature = "ndarray")]
#[test]
fn the_ndarray_backend_computes_what_flex_computes() {
    use gridnav_unet::burn::tensor::TensorData;
    let flex = Device::flex();
    let ndarray = gridnav_unet::BackendKind::Ndarray.device().unwrap();
    let model = UnetConfig::new().init(&flex);
    let (b, h, w) = (2, 64, 64);
    let values: Vec<f32> = (0..b * 6 * h * w)
        .map(|i| ((i * 7919) % 5) as f32 * 0.25)
        .collect();
    let input =
        |device: &Device| Tensor::<4>::from_data(TensorData::new(values.clone(), [b, 6, h, w]), device);
    let on_flex = model
        .forward(input(&flex))
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    let on_ndarray = model
        .to_device(&ndarray)
        .forward(input(&ndarray))
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    assert_eq!(on_flex.len(), b * h * w);
    let worst = on_flex
        .iter()
        .zip(&on_ndarray)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-4, "flex and ndarray differ by up to {worst}");
}

/// A manifest asking for an absurd architecture is refused before anything is built (it
/// would otherwise allocate gigabytes of weights).
#[test]
fn a_manifest_with_an_absurd_architecture_is_refused() {
    let good = serde_json::json!({
        "format": checkpoint::FORMAT,
        "architecture": {"in_channels": 6, "classes": 1},
        "input_scaling": {"path": 1.0, "targets": 1.0},
        "provenance": {"source": "test", "steps": 0},
        "weights_sha256": "00",
    });
    assert!(checkpoint::parse_manifest(&good.to_string(), "good").is_ok());
    for (field, value) in [("in_channels", 1_000_000_000u64), ("classes", 0)] {
        let mut bad = good.clone();
        bad["architecture"][field] = value.into();
        let err = checkpoint::parse_manifest(&bad.to_string(), "bad.json").unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains(&format!("architecture.{field}")) && text.contains("bad.json"),
            "{text}"
        );
    }
}

/// An `f16` checkpoint is about half the file, records its precision, and loads into an
/// `f32` model whose convolution weights are the originals rounded to `f16` and whose
/// BatchNorm tensors are the originals exactly.
#[test]
fn f16_checkpoints_halve_the_file_and_round_only_the_convolutions() {
    use gridnav_unet::checkpoint::Precision;
    let device = Device::flex();
    let config = UnetConfig::new();
    let model = config.init(&device);
    let (full, half) = (scratch("f32"), scratch("f16"));
    checkpoint::save(&model, &config, &raw_scaling(), Provenance::default(), &full).unwrap();
    let written = checkpoint::save_as(
        &model,
        &config,
        &raw_scaling(),
        Provenance::default(),
        Precision::F16,
        &half,
    )
    .unwrap();
    assert_eq!(written.precision, Precision::F16);
    let size = |d: &std::path::Path| std::fs::metadata(d.join(WEIGHTS_FILE)).unwrap().len() as f64;
    let ratio = size(&half) / size(&full);
    assert!(
        (0.45..0.55).contains(&ratio),
        "f16 file is {ratio:.3} of the f32 one"
    );
    let (again, manifest) = checkpoint::load(&half, &device).unwrap();
    assert_eq!(manifest.precision, Precision::F16);
    let floats = |b: &[u8]| -> Vec<f32> {
        b.chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    let (before, after) = (state_dict(&model).unwrap(), state_dict(&again).unwrap());
    assert_eq!(before.len(), after.len());
    let mut rounded = 0;
    for ((name, shape, bytes), (name2, shape2, bytes2)) in before.iter().zip(&after) {
        assert_eq!((name, shape), (name2, shape2));
        let (a, b) = (floats(bytes), floats(bytes2));
        if shape.len() == 4 {
            // A convolution's weights: each the nearest f16.
            for (x, y) in a.iter().zip(&b) {
                assert_eq!(*y, burn::tensor::f16::from_f32(*x).to_f32(), "{name}");
            }
            rounded += usize::from(a != b);
        } else if name.contains("running_") {
            assert_eq!(a, b, "{name}: BatchNorm statistics stay f32");
        }
    }
    let convolutions = before.iter().filter(|(_, shape, _)| shape.len() == 4).count();
    assert_eq!(
        rounded, convolutions,
        "every convolution's weights were rounded to f16"
    );
    std::fs::remove_dir_all(&full).unwrap();
    std::fs::remove_dir_all(&half).unwrap();
}
