//! The command line as a user meets it: outputs that other tools parse, and bad input that
//! must end in one clear line and a non-zero exit, never a panic or a half-written file.

use serde_json::Value;
use std::path::PathBuf;
use std::process::{Command, Output};

fn xtask(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the binary runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gridnav-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Fails unless the command failed with exactly one line on stderr, starting `error:`.
fn assert_clean_failure(out: &Output, mentions: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "should fail: {stderr}");
    assert!(!stderr.contains("panicked"), "panicked: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line expected, got: {stderr}");
    assert!(lines[0].starts_with("error"), "{stderr}");
    assert!(
        stderr.contains(mentions),
        "`{stderr}` should mention `{mentions}`"
    );
}

#[test]
fn map_json_has_the_documented_shape() {
    let out = xtask(&["map", "--scenario", "detection", "--seed", "7", "--json"]);
    assert!(out.status.success());
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["rows"], 64);
    assert_eq!(v["cols"], 64);
    let cells = v["cells"].as_array().unwrap();
    let visible = v["visible"].as_array().unwrap();
    assert_eq!(cells.len(), 64);
    assert_eq!(visible.len(), 64);
    for (c, s) in cells.iter().zip(visible) {
        let (c, s) = (c.as_str().unwrap(), s.as_str().unwrap());
        assert_eq!(c.len(), 64);
        assert!(c.chars().all(|ch| "#.mf".contains(ch)));
        assert!(s.chars().all(|ch| ch == '0' || ch == '1'));
    }
    let agent = v["agent"].as_array().unwrap();
    let (r, c) = (
        agent[0].as_u64().unwrap() as usize,
        agent[1].as_u64().unwrap() as usize,
    );
    assert_eq!(
        visible[r].as_str().unwrap().as_bytes()[c],
        b'1',
        "the agent sees its own cell"
    );
    assert_ne!(cells[r].as_str().unwrap().as_bytes()[c], b'#');
    assert_eq!(v["targets"].as_array().unwrap().len(), 10);
    assert!(v["true_target"].is_array());
    let sweep: Value =
        serde_json::from_slice(&xtask(&["map", "--scenario", "sweep", "--json"]).stdout).unwrap();
    assert!(sweep["true_target"].is_null());
}

#[test]
fn map_agent_moves_the_point_of_view() {
    let v: Value = serde_json::from_slice(&xtask(&["map", "--seed", "7", "--json"]).stdout).unwrap();
    let cells: Vec<String> = v["cells"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap().to_owned())
        .collect();
    let (r, c) = (0..64)
        .flat_map(|r| (0..64).map(move |c| (r, c)))
        .filter(|&(r, c)| cells[r].as_bytes()[c] != b'#')
        .nth(100)
        .unwrap();
    let at = format!("{r},{c}");
    let moved: Value =
        serde_json::from_slice(&xtask(&["map", "--seed", "7", "--agent", &at, "--json"]).stdout).unwrap();
    assert_eq!(moved["agent"], serde_json::json!([r, c]));
    assert_eq!(moved["visible"][r].as_str().unwrap().as_bytes()[c], b'1');
}

#[test]
fn bad_input_fails_with_one_clear_line() {
    assert_clean_failure(&xtask(&["map", "--scenario", "detectoin"]), "unknown scenario");
    assert_clean_failure(
        &xtask(&["map", "--seed", "7", "--agent", "0,0"]),
        "not a FREE cell",
    );
    assert_clean_failure(
        &xtask(&["map", "--seed", "7", "--agent", "900,3"]),
        "not a FREE cell",
    );
    let dir = scratch("bad");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[caves]\nfill_probability = 2.0\n").unwrap();
    assert_clean_failure(
        &xtask(&["map", "--scenario", bad.to_str().unwrap()]),
        "caves.fill_probability",
    );
    std::fs::write(&bad, "rows = [").unwrap();
    assert_clean_failure(
        &xtask(&["render", "--scenario", bad.to_str().unwrap()]),
        "malformed",
    );
    let out = dir.join("map.jpg");
    assert_clean_failure(&xtask(&["render", "--out", out.to_str().unwrap()]), ".png");
    assert!(!out.exists());
    assert_clean_failure(&xtask(&["sweep", "--suite", "nowhere.json"]), "cannot read suite");
    assert_clean_failure(&xtask(&["run", "--policy", "oracle", "--gif", "x.gif"]), "oracle");
    assert_clean_failure(&xtask(&["sweep", "--theta-step", "0"]), "theta");
    assert_clean_failure(
        &xtask(&["eval", "--episodes", "0", "--policies", "greedy"]),
        "--episodes",
    );
    assert_clean_failure(&xtask(&["sweep", "--episodes", "0"]), "--episodes");
    assert_clean_failure(
        &xtask(&["eval", "--policies", "nn-perfect@tuned"]),
        "controller `tuned`",
    );
    assert_clean_failure(
        &xtask(&["eval", "--policies", "greedy@paper"]),
        "only nn and nn-perfect",
    );
    assert_clean_failure(
        &xtask(&["eval", "--policies", "greedy,oracle", "--reference", "weighted:1"]),
        "not among --policies",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn malformed_agent_is_a_usage_error() {
    let out = xtask(&["map", "--agent", "3;4"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("ROW,COL") && !stderr.contains("panicked"),
        "{stderr}"
    );
    let out = xtask(&["run", "--policy", "nn-perfect", "--controller", "paper/mu=3"]);
    assert_eq!(out.status.code(), Some(2), "a usage error");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("mu 3") && !stderr.contains("panicked"),
        "{stderr}"
    );
}

#[test]
fn render_and_run_write_pictures_and_json() {
    let dir = scratch("pictures");
    let png = dir.join("map.png");
    let out = xtask(&["render", "--seed", "3", "--out", png.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(&std::fs::read(&png).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    let run_png = dir.join("run.png");
    let gif = dir.join("run.gif");
    let out = xtask(&[
        "run",
        "--policy",
        "weighted",
        "--theta",
        "1",
        "--scenario",
        "sweep",
        "--seed",
        "4",
        "--out",
        run_png.to_str().unwrap(),
        "--gif",
        gif.to_str().unwrap(),
        "--gif-every",
        "25",
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let steps = v["steps"].as_u64().unwrap() as usize;
    assert_eq!(v["path"].as_array().unwrap().len(), steps + 1);
    assert_eq!(v["cleared"].as_array().unwrap().len(), 10);
    assert_eq!(v["terminated"], true);
    assert_eq!(&std::fs::read(&run_png).unwrap()[..4], b"\x89PNG");
    assert_eq!(&std::fs::read(&gif).unwrap()[..3], b"GIF");
    // Nothing temporary is left beside the outputs.
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sweep_json_summarises_every_theta() {
    let dir = scratch("sweep");
    let out = xtask(&[
        "sweep",
        "--episodes",
        "3",
        "--theta-min",
        "-1",
        "--theta-max",
        "1",
        "--theta-step",
        "1",
        "--out-dir",
        dir.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["episodes"], 3);
    let thetas = v["thetas"].as_array().unwrap();
    assert_eq!(thetas.len(), 3);
    for (t, want) in thetas.iter().zip([-1.0, 0.0, 1.0]) {
        assert_eq!(t["theta"].as_f64().unwrap(), want);
        assert!(t["mean"].as_f64().unwrap() > 0.0);
        assert!(t["oracle_ratio"].as_f64().unwrap() >= 1.0);
        for key in ["median", "std", "truncated"] {
            assert!(t.get(key).is_some(), "missing {key}");
        }
    }
    let csv = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 9);
    assert!(dir.join("sweep.png").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A file of the U-Net's PyTorch fixture: `weights.safetensors` (the seeded smp weights of
/// `gridnav_unet::seeded`, written once per test process) or `io.safetensors` (a batch).
fn reference(file: &str) -> String {
    static WEIGHTS: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    let p = if file == "weights.safetensors" {
        WEIGHTS
            .get_or_init(|| {
                // One file for every test process (98 MB, the same bytes each time), written
                // under a process-own name and renamed into place.
                let path = std::env::temp_dir().join("gridnav-cli-seeded-weights.safetensors");
                let tmp = scratch("seeded").join("weights.safetensors");
                let bytes =
                    gridnav_unet::seeded::seeded_smp_bytes(gridnav_unet::seeded::FIXTURE_SEED).unwrap();
                std::fs::write(&tmp, bytes).unwrap();
                std::fs::rename(&tmp, &path).unwrap();
                path
            })
            .clone()
    } else {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../crates/unet/tests/fixtures/smp-seeded")
            .join(file)
    };
    assert!(p.exists(), "fixture missing: {}", p.display());
    p.to_string_lossy().into_owned()
}

/// `cargo xtask import` of the fixture's smp weights into the checkpoint folder `ck`.
fn import_reference_weights(ck: &std::path::Path) {
    let out = xtask(&[
        "import",
        "--smp",
        &reference("weights.safetensors"),
        "--out",
        ck.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn import_export_and_infer_move_weights_both_ways() {
    let dir = scratch("weights");
    let ck = dir.join("ck");
    import_reference_weights(&ck);
    assert!(ck.join("model.bpk").exists() && ck.join("manifest.json").exists());
    let exported = dir.join("smp.safetensors");
    let out = xtask(&[
        "export",
        "--checkpoint",
        ck.to_str().unwrap(),
        "--out",
        exported.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // The exported state_dict has every tensor of smp's file, byte for byte: the f32 weights
    // and buffers, and each BatchNorm's int64 `num_batches_tracked` (10 in the reference).
    let original = std::fs::read(reference("weights.safetensors")).unwrap();
    let written = std::fs::read(&exported).unwrap();
    let (a, b) = (
        safetensors::SafeTensors::deserialize(&original).unwrap(),
        safetensors::SafeTensors::deserialize(&written).unwrap(),
    );
    let mut ka: Vec<_> = a.names().into_iter().map(ToOwned::to_owned).collect();
    let mut kb: Vec<_> = b.names().into_iter().map(ToOwned::to_owned).collect();
    ka.sort();
    kb.sort();
    assert_eq!(ka, kb);
    for k in &ka {
        let (ta, tb) = (a.tensor(k).unwrap(), b.tensor(k).unwrap());
        assert_eq!((ta.dtype(), ta.shape()), (tb.dtype(), tb.shape()), "{k}");
        assert_eq!(ta.data(), tb.data(), "{k} changed");
    }
    let pred = dir.join("pred.safetensors");
    let out = xtask(&[
        "infer",
        "--checkpoint",
        ck.to_str().unwrap(),
        "--input",
        &reference("io.safetensors"),
        "--out",
        pred.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let p = std::fs::read(&pred).unwrap();
    let p = safetensors::SafeTensors::deserialize(&p).unwrap();
    assert_eq!(p.tensor("output").unwrap().shape(), &[2, 1, 64, 64]);
    // Bad input: a missing tensor, another architecture, a wrong format.
    assert_clean_failure(
        &xtask(&[
            "infer",
            "--checkpoint",
            ck.to_str().unwrap(),
            "--input",
            exported.to_str().unwrap(),
            "--out",
            "x.safetensors",
        ]),
        "input",
    );
    assert_clean_failure(
        &xtask(&[
            "import",
            "--smp",
            &reference("io.safetensors"),
            "--out",
            dir.join("bad").to_str().unwrap(),
        ]),
        "not a tensor of this model",
    );
    assert_clean_failure(
        &xtask(&[
            "export",
            "--checkpoint",
            ck.to_str().unwrap(),
            "--format",
            "onnx",
            "--out",
            "m.onnx",
        ]),
        "format",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bench_unet_json_has_the_documented_shape() {
    let out = xtask(&[
        "bench",
        "unet",
        "--batches",
        "1",
        "--infer-batches",
        "1",
        "--unet-steps",
        "1",
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["backend"], "flex");
    assert!(v["threads"].as_u64().unwrap() >= 1);
    assert!(v["train"]["1"].as_f64().unwrap() > 0.0);
    assert!(v["infer"]["1"].as_f64().unwrap() > 0.0);
}

/// The threaded label stream's rate for each `--workers` count, as `train` consumes it.
#[test]
fn bench_generator_times_the_stream_per_worker_count() {
    let out = xtask(&[
        "bench",
        "generator",
        "--workers",
        "1,2",
        "--runs",
        "1",
        "--steps",
        "2000",
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = v["stream"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (row, workers) in rows.iter().zip([1, 2]) {
        assert_eq!(row["workers"], workers);
        assert!(row["samples_per_second"].as_f64().unwrap() > 0.0);
    }
    assert_clean_failure(&xtask(&["bench", "generator", "--workers", "0"]), "--workers");
}

/// A GPU backend that this build lacks, and more devices than a CPU has, end in one line
/// that says what to do.
#[test]
fn gpu_backends_and_devices_are_checked_before_any_work() {
    for backend in ["wgpu", "cuda"] {
        if cfg!(any(feature = "wgpu", feature = "cuda")) {
            break;
        }
        let out = xtask(&[
            "bench",
            "unet",
            "--backend",
            backend,
            "--batches",
            "1",
            "--infer-batches",
            "1",
        ]);
        assert_clean_failure(&out, &format!("--features {backend}"));
    }
    let dir = scratch("devices");
    let out = xtask(&[
        "train",
        "--devices",
        "0,1",
        "--steps",
        "1",
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    assert_clean_failure(&out, "--devices");
    let out = xtask(&["eval", "--backend", "metal", "--episodes", "1"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("wgpu"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn eval_json_lists_every_policy_with_per_episode_steps() {
    let dir = scratch("eval");
    let out = xtask(&[
        "eval",
        "--episodes",
        "3",
        "--policies",
        "nn-perfect,weighted:1,oracle",
        "--out-dir",
        dir.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["episodes"], 3);
    let policies = v["policies"].as_array().unwrap();
    let names: Vec<&str> = policies.iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["nn-perfect", "weighted:1", "oracle"]);
    let oracle: Vec<u64> = policies[2]["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect();
    for p in policies {
        let steps = p["steps"].as_array().unwrap();
        assert_eq!(steps.len(), 3);
        for (s, o) in steps.iter().zip(&oracle) {
            assert!(s.as_u64().unwrap() >= *o, "{} beat the oracle", p["name"]);
        }
        for key in ["mean", "median", "std", "truncated", "oracle_ratio"] {
            assert!(p.get(key).is_some(), "missing {key}");
        }
    }
    assert!(dir.join("eval.png").exists() && dir.join("episodes.csv").exists());
    assert_clean_failure(
        &xtask(&["eval", "--policies", "weighted:x"]),
        "theta must be a finite number",
    );
    assert_clean_failure(&xtask(&["eval", "--policies", "wieghted:1"]), "unknown policy");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Writes the suite `name` of `scenario` (a built-in name or a file), seeds `first..first +
/// count`, to `out` with `cargo xtask suite`.
fn write_suite(scenario: &str, name: &str, first: u64, count: usize, out: &std::path::Path) {
    let (first, count) = (first.to_string(), count.to_string());
    let made = xtask(&[
        "suite",
        "--scenario",
        scenario,
        "--name",
        name,
        "--first-seed",
        &first,
        "--count",
        &count,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(made.status.success(), "{}", String::from_utf8_lossy(&made.stderr));
}

/// Without `--episodes`, `eval` runs every seed of the suite it is given, whatever its
/// length (a 300-map suite is 300 maps, not its first 100); with it, the first N.
#[test]
fn eval_runs_the_whole_suite_unless_told_otherwise() {
    let dir = scratch("eval-whole-suite");
    std::fs::create_dir_all(&dir).unwrap();
    let suite = dir.join("suite.json");
    write_suite("detection", "five", 40, 5, &suite);
    for (episodes, want) in [(None, 5), (Some("2"), 2)] {
        let mut args = vec!["eval", "--suite", suite.to_str().unwrap(), "--policies", "greedy"];
        args.extend(["--out-dir", dir.to_str().unwrap(), "--json"]);
        if let Some(n) = episodes {
            args.extend(["--episodes", n]);
        }
        let out = xtask(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["episodes"], want, "--episodes {episodes:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn eval_runs_a_checkpoint_as_the_nn_policy() {
    let dir = scratch("eval-nn");
    let ck = dir.join("ck");
    import_reference_weights(&ck);
    // Short episodes keep an untrained model's wandering cheap.
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, "max_steps = 15\n").unwrap();
    let suite = dir.join("short.json");
    write_suite(scenario.to_str().unwrap(), "short", 2000, 2, &suite);
    let out = xtask(&[
        "eval",
        "--episodes",
        "2",
        "--suite",
        suite.to_str().unwrap(),
        "--policies",
        "nn,weighted:1,nn@paper",
        "--checkpoint",
        ck.to_str().unwrap(),
        "--out-dir",
        dir.join("out").to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    // Map for map against the teacher by default: the teacher against itself is ratio 1.
    assert_eq!(v["reference"], "weighted:1");
    assert_eq!(v["policies"][1]["paired"]["geometric_mean_ratio"], 1.0);
    assert_eq!(v["policies"][1]["paired"]["better"], 0);
    for key in [
        "geometric_mean_ratio",
        "mean_difference",
        "difference_se",
        "better",
        "worse",
    ] {
        assert!(v["policies"][0]["paired"][key].is_number(), "paired.{key}");
    }
    // The interval holds the point estimate; the tail shares are shares.
    let paired = &v["policies"][0]["paired"];
    let (lo, hi) = (
        paired["ratio_interval"][0].as_f64().unwrap(),
        paired["ratio_interval"][1].as_f64().unwrap(),
    );
    let geo = paired["geometric_mean_ratio"].as_f64().unwrap();
    assert!(lo <= geo && geo <= hi, "{lo} {geo} {hi}");
    for share in paired["tail"].as_array().unwrap() {
        assert!((0.0..=1.0).contains(&share.as_f64().unwrap()));
    }
    for (k, name) in [(0, "nn"), (2, "nn@paper")] {
        let nn = &v["policies"][k];
        assert_eq!(nn["name"], name, "the table keeps the order asked for");
        assert_eq!(nn["steps"].as_array().unwrap().len(), 2);
        assert!(
            nn["steps"]
                .as_array()
                .unwrap()
                .iter()
                .all(|s| s.as_u64().unwrap() <= 15)
        );
    }

    // The learning curve: an imported model records no training samples, so it has no place
    // on the curve; with them recorded it becomes a point, evaluated once and then cached.
    let curve = |ck: &std::path::Path| {
        xtask(&[
            "curve",
            "--checkpoints",
            ck.to_str().unwrap(),
            "--suite",
            suite.to_str().unwrap(),
            "--episodes",
            "2",
            "--out-dir",
            dir.join("curve").to_str().unwrap(),
        ])
    };
    assert_clean_failure(&curve(&ck), "samples");
    let trained = dir.join("trained");
    std::fs::create_dir_all(&trained).unwrap();
    std::fs::copy(ck.join("model.bpk"), trained.join("model.bpk")).unwrap();
    let mut manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(ck.join("manifest.json")).unwrap()).unwrap();
    manifest["provenance"]["details"] = serde_json::json!({"samples_total": 4096});
    std::fs::write(trained.join("manifest.json"), manifest.to_string()).unwrap();
    for run in ["evaluated", "cached"] {
        let out = curve(&trained);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(stdout.contains("| 4096 |"), "{run}: {stdout}");
        assert_eq!(
            String::from_utf8_lossy(&out.stderr).contains("cached"),
            run == "cached",
            "{run}"
        );
    }
    let csv = std::fs::read_to_string(dir.join("curve").join("curve.csv")).unwrap();
    assert!(csv.starts_with("samples,mean,median"), "{csv}");
    assert!(dir.join("curve").join("curve.png").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A missing file names itself and its cause once (the error chain prints each cause after
/// its error; no message repeats its cause).
#[test]
fn a_missing_file_prints_its_cause_once() {
    for args in [
        &["map", "--scenario", "/nonexistent/cave.toml"][..],
        &["eval", "--suite", "/nonexistent/suite.json", "--episodes", "1"][..],
    ] {
        let out = xtask(args);
        assert_clean_failure(&out, "/nonexistent/");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            stderr.matches("No such file or directory").count(),
            1,
            "{args:?}: {stderr}"
        );
    }
}

/// `train` killed with SIGKILL once its first checkpoint is written (wherever the kill
/// lands: mid-step or mid-checkpoint), then `train --resume`, ends with the weights and the
/// metrics rows (step, train loss, validation loss) of a run never interrupted.
#[test]
fn a_training_run_killed_with_sigkill_resumes_as_if_never_stopped() {
    let dir = scratch("sigkill");
    let config = dir.join("tiny.toml");
    std::fs::write(
        &config,
        "steps = 6\nbatch = 2\nlr = 1e-3\nlog_every = 1\nvalidate_every = 3\ncheckpoint_every = 2\n\
         validation_samples = 2\nvalidation_stride = 5\nvalidation_seeds = [9000]\n\
         [schedule]\nkind = \"constant\"\n[generator]\nseed = 3\nshuffle_buffer = 8\nqueue = 4\n",
    )
    .unwrap();
    let (killed, straight) = (dir.join("killed"), dir.join("straight"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "train",
            "--config",
            config.to_str().unwrap(),
            "--out",
            killed.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let state = killed.join("checkpoint").join("state.json");
    let start = std::time::Instant::now();
    while !state.exists() {
        assert!(start.elapsed().as_secs() < 300, "no checkpoint within 5 minutes");
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended before it could be killed: {status}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let out = xtask(&["train", "--resume", killed.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = xtask(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--out",
        straight.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rows = |run: &std::path::Path| -> Vec<String> {
        std::fs::read_to_string(run.join("metrics.csv"))
            .unwrap()
            .lines()
            .map(|l| l.split(',').take(3).collect::<Vec<_>>().join(","))
            .collect()
    };
    assert_eq!(rows(&killed), rows(&straight));
    assert_eq!(rows(&straight).len(), 7, "a header and six steps");
    let weights = |run: &std::path::Path| {
        let device = gridnav_unet::burn::prelude::Device::flex();
        let (model, _) = gridnav_unet::checkpoint::load(&run.join("checkpoint"), &device).unwrap();
        gridnav_unet::weights::state_dict(&model).unwrap()
    };
    assert!(
        weights(&killed) == weights(&straight),
        "the resumed run ended with other weights"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Counts of zero are refused with one line, never a panic or a table of nothing.
#[test]
fn zero_counts_are_clean_errors() {
    let never = std::env::temp_dir().join("gridnav-never-written");
    let never_arg = never.to_str().unwrap();
    assert_clean_failure(
        &xtask(&["train", "--workers", "0", "--out", never_arg]),
        "generator.workers",
    );
    assert!(!never.exists());
    // Refused by the argument parser: a usage error (exit 2) whose first line names the flag.
    for (args, mentions) in [
        (&["bench", "unet", "--batches", "0"][..], "--batches"),
        (
            &["bench", "unet", "--infer-batches", "1,0"][..],
            "--infer-batches",
        ),
        (&["bench", "env", "--runs", "0"][..], "--runs"),
    ] {
        let out = xtask(args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        let first = stderr.lines().next().unwrap_or("");
        assert!(first.starts_with("error") && first.contains(mentions), "{stderr}");
    }
}

/// `predict` draws a moment of the teacher's episode for a model of the paper's six layers
/// (weighted theta = 1's episode) and for a model of the seven layers with `C_T` (`bayes:3`'s
/// episode, `C_T` among the inputs), and names the episode's end when the step is past it.
#[test]
fn predict_shows_six_and_seven_layer_models() {
    let dir = scratch("predict");
    let six = dir.join("six");
    import_reference_weights(&six);
    let config = dir.join("evidence.toml");
    std::fs::write(
        &config,
        "steps = 1\nbatch = 2\nlr = 1e-3\nlog_every = 1\nvalidate_every = 1\ncheckpoint_every = 1\n\
         validation_samples = 2\nvalidation_stride = 5\nvalidation_seeds = [9000]\n\
         [schedule]\nkind = \"constant\"\n[generator]\nseed = 3\nshuffle_buffer = 8\nqueue = 4\n\
         bayes = 3.0\ninput_layers = \"standing\"\n",
    )
    .unwrap();
    let run = dir.join("seven");
    let out = xtask(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for (name, ck) in [("six", six.clone()), ("seven", run.join("checkpoint"))] {
        let png = dir.join(format!("{name}.png"));
        let out = xtask(&[
            "predict",
            "--checkpoint",
            ck.to_str().unwrap(),
            "--seed",
            "9018",
            "--step",
            "30",
            "--out",
            png.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("masked RMSE"),
            "{name}"
        );
        // The PNG's height, from its header: seven input layers take a third row of small
        // panels, a taller picture.
        let bytes = std::fs::read(&png).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{name}");
        let height = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        assert_eq!(height > 400, name == "seven", "{name}: {height}");
    }
    let past = xtask(&[
        "predict",
        "--checkpoint",
        run.join("checkpoint").to_str().unwrap(),
        "--seed",
        "9018",
        "--step",
        "100000",
        "--out",
        dir.join("never.png").to_str().unwrap(),
    ]);
    assert_clean_failure(&past, "--step");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A tiny reinforcement-learning config: one detection map rolled out twice per update, the
/// shipped student as the start, validation on one map every two updates.
fn tiny_rl_config(dir: &std::path::Path) -> PathBuf {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let config = dir.join("rl.toml");
    std::fs::write(
        &config,
        format!(
            "init = {:?}\nupdates = 3\ncheckpoint_every = 1\nkeep_every = 0\n\
             [rollout]\nmaps = 1\nrollouts = 2\nkept_per_episode = 2\n\
             [validation]\nsuite = {:?}\nmaps = 1\nevery = 2\n",
            root.join("checkpoints/unet").to_str().unwrap(),
            root.join("datasets/detection-val.json").to_str().unwrap(),
        ),
    )
    .unwrap();
    config
}

/// `rl` killed with SIGKILL once its first checkpoint is written, then `rl --resume`, ends
/// with the weights and the metrics (all but the timing columns) of a run never interrupted.
#[test]
fn an_rl_run_killed_with_sigkill_resumes_as_if_never_stopped() {
    let dir = scratch("rl-sigkill");
    let config = tiny_rl_config(&dir);
    let (killed, straight) = (dir.join("killed"), dir.join("straight"));
    let mut child = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "rl",
            "--config",
            config.to_str().unwrap(),
            "--out",
            killed.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let state = killed.join("checkpoint").join("state.json");
    let start = std::time::Instant::now();
    while !state.exists() {
        assert!(start.elapsed().as_secs() < 300, "no checkpoint within 5 minutes");
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended before it could be killed: {status}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let out = xtask(&["rl", "--resume", killed.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = xtask(&[
        "rl",
        "--config",
        config.to_str().unwrap(),
        "--out",
        straight.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Every column but the four of seconds at the end.
    let rows = |run: &std::path::Path| -> Vec<String> {
        std::fs::read_to_string(run.join("rl_metrics.csv"))
            .unwrap()
            .lines()
            .map(|l| {
                let fields: Vec<&str> = l.split(',').collect();
                fields[..fields.len() - 4].join(",")
            })
            .collect()
    };
    assert_eq!(rows(&killed), rows(&straight));
    assert_eq!(rows(&straight).len(), 4, "a header and three updates");
    let weights = |run: &std::path::Path| {
        let device = gridnav_unet::burn::prelude::Device::flex();
        let (model, _) = gridnav_unet::checkpoint::load(&run.join("checkpoint"), &device).unwrap();
        gridnav_unet::weights::state_dict(&model).unwrap()
    };
    assert!(
        weights(&killed) == weights(&straight),
        "the resumed run ended with other weights"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Requests `rl` cannot carry out end with one line and write nothing.
#[test]
fn rl_refuses_what_it_cannot_run_with_one_line() {
    let dir = scratch("rl-refusals");
    let config = tiny_rl_config(&dir);
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "init = \"../checkpoints/unet\"\n[rollout]\nrollouts = 1\n").unwrap();
    let out_dir = dir.join("never");
    let out = xtask(&[
        "rl",
        "--config",
        bad.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, "at least 2 rollouts");
    let out = xtask(&["rl", "--out", out_dir.to_str().unwrap()]);
    assert_clean_failure(&out, "`init` is missing");
    let out = xtask(&[
        "rl",
        "--config",
        config.to_str().unwrap(),
        "--init",
        "../datasets",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, "manifest.json");
    let out = xtask(&["rl", "--resume", out_dir.to_str().unwrap()]);
    assert_clean_failure(&out, "not a reinforcement-learning run folder");
    assert!(!out_dir.exists(), "a refused run wrote {}", out_dir.display());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `eval` on a suite it cannot evaluate as asked ends with one line before any episode, not
/// a panic: a controller averaging over the eight symmetries on 64 x 96 maps, and a suite
/// whose seeds repeat (its statistics would count a map several times).
#[test]
fn eval_refuses_an_unfit_controller_and_repeated_seeds_with_one_line() {
    let dir = scratch("eval-refusals");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let mut suite: Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("datasets/detection-100.json")).unwrap())
            .unwrap();
    suite["seeds"] = serde_json::json!([2000, 2001]);
    suite["scenario"]["cols"] = serde_json::json!(96);
    let wide = dir.join("wide.json");
    std::fs::write(&wide, suite.to_string()).unwrap();
    let out_dir = dir.join("out");
    let out = xtask(&[
        "eval",
        "--suite",
        wide.to_str().unwrap(),
        "--policies",
        "nn-perfect@paper/symmetries=8,weighted:1",
        "--out-dir",
        out_dir.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, "64 x 96");
    suite["scenario"]["cols"] = serde_json::json!(64);
    suite["seeds"] = serde_json::json!([2000, 2001, 2000]);
    let repeated = dir.join("repeated.json");
    std::fs::write(&repeated, suite.to_string()).unwrap();
    let out = xtask(&[
        "eval",
        "--suite",
        repeated.to_str().unwrap(),
        "--policies",
        "weighted:1",
        "--out-dir",
        out_dir.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, "seed 2000 appears 2 times");
    assert!(
        !out_dir.exists(),
        "a refused evaluation wrote {}",
        out_dir.display()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
