//! The shipped model in `checkpoints/`: it loads, its weights are the ones its manifest
//! names, and it drives the NN policy to the end of detection episodes.

use gridnav_env::Scenario;
use gridnav_policies::ValueMapConfig;
use gridnav_policies::run_lockstep;
use gridnav_trainer::UnetPredictor;
use gridnav_unet::burn::prelude::Device;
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

/// The shipped manifest predates the typed `input` block: its six input channels and
/// `input_scaling` read as the paper's six layers, unscaled; a manifest whose `input` block
/// disagrees with its channel count is refused, and one with a block reads it.
#[test]
fn an_older_manifest_reads_as_the_input_spec_it_implies() {
    use gridnav_policies::{InputLayers, InputScaling, InputSpec, TeacherSpec};
    let mut manifest = checkpoint::read_manifest(&shipped()).unwrap();
    assert!(
        manifest.input.is_null(),
        "the shipped manifest has no `input` block"
    );
    assert_eq!(
        gridnav_trainer::input_spec(&manifest).unwrap(),
        InputSpec::default()
    );
    let eight = InputSpec {
        teacher: Some(TeacherSpec::Weighted(1.0)),
        ..InputSpec::new(InputLayers::Standing, InputScaling::RAW)
    };
    manifest.input = serde_json::to_value(&eight).unwrap();
    let e = gridnav_trainer::input_spec(&manifest).unwrap_err();
    assert!(e.contains("8 layers") && e.contains("6 input channels"), "{e}");
    manifest.architecture.in_channels = 8;
    assert_eq!(gridnav_trainer::input_spec(&manifest).unwrap(), eight);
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
    let (mut predictor, _) = UnetPredictor::load(&shipped(), &Device::flex()).unwrap();
    let (rows, cols) = (50, 50);
    let inputs = vec![0.0; 6 * rows * cols];
    let mut out = vec![0.5; rows * cols];
    let err = predictor.predict(&inputs, 1, rows, cols, &mut out).unwrap_err();
    assert!(err.to_string().contains("50"), "{err}");
}
