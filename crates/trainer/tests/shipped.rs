//! The shipped model in `checkpoints/`: it loads, its weights are the ones its manifest
//! names, and it drives the NN policy to the end of detection episodes.

use gridnav_env::Scenario;
use gridnav_policies::ValueMapConfig;
use gridnav_policies::lockstep::run_lockstep;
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
