//! The shipped model in `checkpoints/`: it loads, its weights are the ones its manifest
//! names, and it drives the NN policy to the end of detection episodes.

use gridnav_env::Scenario;
use gridnav_policies::ValueMapConfig;
use gridnav_policies::run_lockstep;
use gridnav_trainer::UnetPredictor;
use gridnav_unet::burn::prelude::{Device, Tensor};
use gridnav_unet::checkpoint;
use std::path::PathBuf;

/// The one checkpoint folder under `checkpoints/`.
fn shipped() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../checkpoints");
    let found: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("checkpoints/ exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join(checkpoint::MANIFEST_FILE).exists())
        .collect();
    assert_eq!(
        found.len(),
        1,
        "exactly one shipped model in checkpoints/: {found:?}"
    );
    found[0].clone()
}

#[test]
fn the_shipped_model_matches_its_manifest() {
    let dir = shipped();
    let manifest = checkpoint::read_manifest(&dir).unwrap();
    let bytes = std::fs::read(dir.join(checkpoint::WEIGHTS_FILE)).unwrap();
    assert_eq!(checkpoint::sha256_hex(&bytes), manifest.weights_sha256);
    assert!(
        gridnav_trainer::checkpoint_samples(&manifest) >= 20_000,
        "the manifest records what trained it"
    );
    checkpoint::load(&dir, &Device::flex()).expect("the shipped model loads");
}

/// The shipped model is a residual student: its manifest's `input` block names the paper's
/// six layers, the standing layer `C_T` and its teacher's `D'` and records the level gate,
/// and its architecture names the eighth channel as the map its output corrects. A
/// manifest from before the typed block (six input channels and `input_scaling` alone) reads
/// as the paper's six layers, unscaled; one whose block disagrees with its channel count is
/// refused.
#[test]
fn the_shipped_manifest_names_its_input_and_an_older_one_reads_as_it_implies() {
    use gridnav_policies::{InputLayers, InputScaling, InputSpec, TeacherSpec};
    let manifest = checkpoint::read_manifest(&shipped()).unwrap();
    let spec = gridnav_trainer::input_spec(&manifest).unwrap();
    assert_eq!(spec.layers, InputLayers::Standing);
    assert_eq!(spec.teacher, Some(TeacherSpec::Belief(0.01)));
    assert_eq!(spec.channels(), manifest.architecture.in_channels);
    assert_eq!(manifest.architecture.residual, spec.teacher_channel());
    // Its level gate is the one its training stream (labels `bayes:3`) would record.
    assert!(
        spec.level_gate && spec.level_gate_holds(TeacherSpec::Bayes(3.0)),
        "{spec:?}"
    );

    let mut older = manifest.clone();
    older.input = serde_json::Value::Null;
    older.input_scaling = serde_json::json!({"path": 1.0, "targets": 1.0});
    older.architecture.in_channels = 6;
    older.architecture.residual = None;
    assert_eq!(gridnav_trainer::input_spec(&older).unwrap(), InputSpec::default());
    let eight = InputSpec {
        teacher: Some(TeacherSpec::Weighted(1.0)),
        ..InputSpec::new(InputLayers::Standing, InputScaling::RAW)
    };
    older.input = serde_json::to_value(&eight).unwrap();
    let e = gridnav_trainer::input_spec(&older).unwrap_err();
    assert!(e.contains("8 layers") && e.contains("6 input channels"), "{e}");
    older.architecture.in_channels = 8;
    assert_eq!(gridnav_trainer::input_spec(&older).unwrap(), eight);
}

#[test]
fn the_shipped_model_finishes_detection_episodes() {
    let (mut predictor, _) = UnetPredictor::load(&shipped(), &Device::flex()).unwrap();
    // Training seeds far from every suite's.
    let seeds = [70_001, 70_002, 70_003];
    let records = run_lockstep(
        &Scenario::detection(),
        &seeds,
        &mut predictor,
        ValueMapConfig::default(),
        |_| {},
    )
    .unwrap();
    for r in &records {
        assert!(r.terminated && !r.truncated, "seed {}: {} steps", r.seed, r.steps);
        assert!(r.steps >= r.oracle_steps);
    }
}

/// A request the U-Net cannot answer (a grid side that is not a multiple of 32) is an error
/// naming the shape, not a prediction of zeros.
#[test]
fn an_impossible_request_is_an_error() {
    use gridnav_policies::Predictor;
    let (mut predictor, manifest) = UnetPredictor::load(&shipped(), &Device::flex()).unwrap();
    let channels = gridnav_trainer::input_spec(&manifest).unwrap().channels();
    let (rows, cols) = (50, 50);
    let inputs = vec![0.0; channels * rows * cols];
    let mut out = vec![0.5; rows * cols];
    let err = predictor.predict(&inputs, 1, rows, cols, &mut out).unwrap_err();
    assert!(err.to_string().contains("50"), "{err}");
}

/// The shipped residual model exports to smp's `state_dict` with its metadata naming the
/// channel its output corrects, and those weights, loaded into a residual U-Net of the same
/// shape, compute what the checkpoint computes: what `examples/torch_eval.py` relies on.
#[test]
fn the_shipped_residual_model_exports_with_its_corrected_channel() {
    use gridnav_unet::UnetConfig;
    use gridnav_unet::burn::tensor::TensorData;
    let dir = shipped();
    let device = Device::flex();
    let (model, _) = checkpoint::load(&dir, &device).unwrap();
    let channel = model.residual().expect("the shipped model is residual");
    let out = std::env::temp_dir().join(format!(
        "gridnav-shipped-export-{}.safetensors",
        std::process::id()
    ));
    gridnav_trainer::model_files::export_smp(&dir, &out).unwrap();
    let bytes = std::fs::read(&out).unwrap();
    std::fs::remove_file(&out).unwrap();
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let meta = header.metadata().as_ref().expect("the export has metadata");
    assert_eq!(meta["residual"], channel.to_string());
    let described = &meta["model"];
    assert!(
        described.contains("activation=None") && described.contains(&format!("x[:, {channel}:")),
        "{described}"
    );

    let config = UnetConfig {
        in_channels: model.in_channels(),
        residual: Some(channel),
        ..UnetConfig::new()
    };
    let mut reloaded = config.init(&device);
    gridnav_unet::weights::load_smp_into(&mut reloaded, &bytes, "the export").unwrap();
    let (c, h, w) = (model.in_channels(), 64, 64);
    let values: Vec<f32> = (0..c * h * w).map(|i| ((i * 7919) % 5) as f32 * 0.25).collect();
    let x = Tensor::<4>::from_data(TensorData::new(values, [1, c, h, w]), &device);
    let a = model.forward(x.clone()).into_data().try_to_vec::<f32>().unwrap();
    let b = reloaded.forward(x).into_data().try_to_vec::<f32>().unwrap();
    assert_eq!(a, b, "the exported weights compute what the checkpoint computes");
}
