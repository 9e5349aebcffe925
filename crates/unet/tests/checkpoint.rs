//! Native checkpoints: a bit-exact round trip, and clear errors for damaged folders.

use burn::prelude::*;
use gridnav_unet::UnetConfig;
use gridnav_unet::checkpoint::{self, InputScaling, MANIFEST_FILE, Provenance, WEIGHTS_FILE};
use gridnav_unet::weights::state_dict;

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("gridnav-ckpt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn save_then_load_gives_the_same_model() {
    let device = Device::flex();
    let config = UnetConfig::new();
    let model = config.init(&device);
    let dir = scratch("roundtrip");
    let scaling = InputScaling {
        path: 0.1,
        targets: 0.5,
    };
    let provenance = Provenance {
        source: "init".into(),
        steps: 7,
        details: serde_json::json!({"seed": 1}),
        batches_tracked: [("encoder.bn1.num_batches_tracked".to_string(), 3)].into(),
    };
    let written = checkpoint::save(&model, &config, scaling, provenance, &dir).unwrap();
    let (again, manifest) = checkpoint::load(&dir, &device).unwrap();
    assert_eq!(manifest, written);
    assert_eq!(manifest.input_scaling, scaling);
    assert_eq!(manifest.provenance.steps, 7);
    assert_eq!(state_dict(&model).unwrap(), state_dict(&again).unwrap());
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "only the two files, no temporaries: {names:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn damaged_checkpoints_are_clear_errors() {
    let device = Device::flex();
    let config = UnetConfig::new();
    let dir = scratch("damaged");
    checkpoint::save(
        &config.init(&device),
        &config,
        InputScaling::default(),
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

#[cfg(feature = "ndarray")]
#[test]
fn ndarray_backend_smoke_test() {
    let device = gridnav_unet::BackendKind::Ndarray.device().unwrap();
    let model = UnetConfig::new().init(&device);
    let y = model.forward(Tensor::<4>::zeros([1, 6, 32, 32], &device));
    assert_eq!(y.dims(), [1, 1, 32, 32]);
}

/// A manifest asking for an absurd architecture is refused before anything is built (it
/// would otherwise allocate gigabytes of weights).
#[test]
fn a_manifest_with_an_absurd_architecture_is_refused() {
    let good = serde_json::json!({
        "format": gridnav_unet::checkpoint::FORMAT,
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
