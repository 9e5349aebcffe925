//! Training: a small batch is learned, and a resumed run equals one that never stopped.

use gridnav_generator::{GeneratorConfig, LabelSource};
use gridnav_trainer::Batch;
use gridnav_trainer::{LrSchedule, Opening, TrainConfig, train};
use gridnav_trainer::{TrainLoss, files, seeded_init, validation_loss};
use gridnav_unet::burn::optim::{AdamConfig, GradientsParams};
use gridnav_unet::burn::prelude::*;
use gridnav_unet::masked_rmse;
use gridnav_unet::weights::{NamedBytes, state_dict};
use std::sync::atomic::AtomicBool;

fn small_config(steps: u64) -> TrainConfig {
    TrainConfig {
        steps,
        batch: 1,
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

/// A fresh run of `config` into `dir` on the CPU, to its end (or to `stop`), unobserved.
fn train_to_end(
    config: &TrainConfig,
    dir: &std::path::Path,
    stop: &AtomicBool,
) -> Result<gridnav_trainer::Outcome, gridnav_trainer::TrainError> {
    train(
        config,
        dir,
        Opening::Fresh,
        gridnav_unet::BackendKind::Flex,
        stop,
        |_| {},
    )
}

/// Model initialisation draws from burn's process-wide device RNG, so the tests that build
/// models take turns.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The names of the tensors whose bytes differ between two state dicts of one architecture.
fn differing_tensors(a: &[NamedBytes], b: &[NamedBytes]) -> Vec<String> {
    a.iter()
        .zip(b)
        .filter(|(x, y)| x != y)
        .map(|(x, _)| x.0.clone())
        .collect()
}

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("gridnav-train-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Four fixed samples, 40 Adam steps: the masked RMSE falls at least 5x.
#[test]
fn a_fixed_small_batch_is_learned() {
    let _turn = serial();
    let device = Device::flex().autodiff();
    let mut model = seeded_init(&device, 1);
    let mut source = LabelSource::new(&GeneratorConfig::default(), 0).unwrap();
    let samples: Vec<_> = (0..4).map(|_| source.next_sample().unwrap()).collect();
    let mut optim = AdamConfig::new().init();
    let mut losses = Vec::new();
    for _ in 0..40 {
        let b = Batch::from_samples(&samples, 64, 64, &device);
        let loss = masked_rmse(model.forward(b.input), b.target, b.mask);
        losses.push(loss.clone().into_data().try_to_vec::<f32>().unwrap()[0]);
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        model = optim.step(1e-3, model, grads);
    }
    let (first, last) = (losses[0], *losses.last().unwrap());
    assert!(last * 5.0 <= first, "loss {first} -> {last}: {losses:?}");
}

/// Validation measures the model in eval mode, as inference will run it: the model in
/// training (on the autodiff device) scores as its folded eval-mode copy does, and
/// validating it leaves its BatchNorm running statistics alone (the validation set is never
/// folded into the model).
#[test]
fn validation_is_eval_mode_and_leaves_the_trained_model_alone() {
    let _turn = serial();
    let plain = Device::flex();
    let device = plain.clone().autodiff();
    let model = seeded_init(&device, 1);
    let mut source = LabelSource::new(&GeneratorConfig::default(), 0).unwrap();
    let samples: Vec<_> = (0..6).map(|_| source.next_sample().unwrap()).collect();
    // Two training-mode passes move the running statistics off their initial 0 and 1.
    for pair in samples[..4].chunks(2) {
        let b = Batch::from_samples(pair, 64, 64, &device);
        let _ = model.forward(b.input);
    }
    let before = state_dict(&model.valid()).unwrap();
    let validation = &samples[4..];
    let loss = validation_loss(&model, validation, 2, 64, 64, &plain, TrainLoss::Rmse);
    let folded = model.valid().fold_batch_norm();
    let want = validation_loss(&folded, validation, 2, 64, 64, &plain, TrainLoss::Rmse);
    assert!(
        (loss - want).abs() < 1e-4 * want,
        "validation loss {loss} but the folded eval-mode network's is {want}"
    );
    let changed = differing_tensors(&before, &state_dict(&model.valid()).unwrap());
    assert!(changed.is_empty(), "validation changed {changed:?}");
}

/// 2 steps straight against 1 step, a stop, a resume and 1 more step: identical weights.
#[test]
fn a_resumed_run_equals_an_uninterrupted_one() {
    let _turn = serial();
    let stop = AtomicBool::new(false);
    let straight = scratch("straight");
    let out = train(
        &small_config(2),
        &straight,
        Opening::Fresh,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |_| {},
    )
    .unwrap();
    assert_eq!(out.state.step, 2);
    assert_eq!(out.state.samples, 2);
    let split = scratch("split");
    train(
        &small_config(1),
        &split,
        Opening::Fresh,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |_| {},
    )
    .unwrap();
    let resumed = train(
        &small_config(2),
        &split,
        Opening::Resume,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |_| {},
    )
    .unwrap();
    let device = Device::flex();
    let (a, _) = gridnav_unet::checkpoint::load(&straight.join(files::CHECKPOINT), &device).unwrap();
    let (b, mb) = gridnav_unet::checkpoint::load(&split.join(files::CHECKPOINT), &device).unwrap();
    let differing = differing_tensors(&state_dict(&a).unwrap(), &state_dict(&b).unwrap());
    assert!(
        differing.is_empty(),
        "{} tensors differ after resume, first: {:?}",
        differing.len(),
        &differing[..differing.len().min(5)]
    );
    assert_eq!(resumed.state, out.state);
    assert_eq!(mb.provenance.steps, 2);
    // The weight average goes on where it stopped, too.
    let average = |dir: &std::path::Path| {
        let (m, _) =
            gridnav_unet::checkpoint::load(&dir.join(files::CHECKPOINT).join(files::AVERAGE), &device)
                .unwrap();
        state_dict(&m).unwrap()
    };
    assert!(
        average(&straight) == average(&split),
        "the weight averages differ after resume"
    );
    assert_eq!(resumed.state.average_updates, 2);
    let metrics = std::fs::read_to_string(split.join(files::METRICS)).unwrap();
    assert_eq!(
        metrics.lines().count(),
        3,
        "a header and one line per step: {metrics}"
    );
    std::fs::remove_dir_all(&straight).unwrap();
    std::fs::remove_dir_all(&split).unwrap();
}

/// `stop_at` and `keep_averages`, the way the shipped model is rebuilt: a cosine run of 3
/// steps stopped at step 1 and resumed ends bit for bit as the run that never stopped (the
/// schedule is the 3-step run's throughout), and both keep the same weight averages at steps
/// 1 and 2, each a checkpoint whose manifest names no machine path.
#[test]
fn a_run_stopped_at_a_step_keeps_its_schedule_and_its_averages() {
    let _turn = serial();
    let stop = AtomicBool::new(false);
    let config = TrainConfig {
        schedule: LrSchedule::Cosine {
            warmup: 1,
            final_fraction: 0.05,
        },
        keep_averages: vec![1, 2],
        ..small_config(3)
    };
    let straight = scratch("kept-straight");
    train_to_end(&config, &straight, &stop).unwrap();
    let stopped = scratch("kept-stopped");
    let first = TrainConfig {
        stop_at: Some(1),
        ..config.clone()
    };
    let out = train_to_end(&first, &stopped, &stop).unwrap();
    assert!(out.interrupted, "stopped at step 1");
    assert_eq!(out.state.step, 1);
    assert!(stopped.join(files::AVERAGES).join("1").exists());
    assert!(!stopped.join(files::AVERAGES).join("2").exists());
    let again = train(
        &first,
        &stopped,
        Opening::Resume,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |_| {},
    );
    assert!(again.is_err(), "stopping at a step already passed is refused");
    train(
        &config,
        &stopped,
        Opening::Resume,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |_| {},
    )
    .unwrap();
    let device = Device::flex();
    let weights = |dir: &std::path::Path| {
        let (m, manifest) = gridnav_unet::checkpoint::load(dir, &device).unwrap();
        (state_dict(&m).unwrap(), manifest)
    };
    let (a, _) = weights(&straight.join(files::CHECKPOINT));
    let (b, _) = weights(&stopped.join(files::CHECKPOINT));
    assert!(
        differing_tensors(&a, &b).is_empty(),
        "the resumed run differs from the straight one"
    );
    let mut kept = Vec::new();
    for step in ["1", "2"] {
        let (a, manifest) = weights(&straight.join(files::AVERAGES).join(step));
        let (b, _) = weights(&stopped.join(files::AVERAGES).join(step));
        assert!(
            differing_tensors(&a, &b).is_empty(),
            "the averages kept at step {step} differ"
        );
        assert_eq!(manifest.provenance.steps, step.parse::<u64>().unwrap());
        let text = serde_json::to_string(&manifest.provenance).unwrap();
        assert!(
            !text.contains(&std::env::temp_dir().display().to_string()),
            "a machine path in the manifest: {text}"
        );
        assert!(
            manifest.provenance.details["val_loss"].is_number(),
            "validated when kept"
        );
        kept.push(a);
    }
    assert!(
        !differing_tensors(&kept[0], &kept[1]).is_empty(),
        "step 2's average moved on"
    );
    std::fs::remove_dir_all(&straight).unwrap();
    std::fs::remove_dir_all(&stopped).unwrap();
}

#[test]
fn a_stop_request_checkpoints_and_ends_the_run() {
    let _turn = serial();
    let stop = AtomicBool::new(true);
    let dir = scratch("stop");
    let out = train(
        &small_config(50),
        &dir,
        Opening::Fresh,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |_| {},
    )
    .unwrap();
    assert!(out.interrupted);
    assert_eq!(out.state.step, 1, "one step, then the stop is seen");
    assert!(dir.join(files::CHECKPOINT).join(files::STATE).exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_training_configs_name_the_field() {
    let e = TrainConfig::from_toml("batch = 0").unwrap_err();
    assert!(e.contains("batch"), "{e}");
    let e = TrainConfig::from_toml("lr = -1.0").unwrap_err();
    assert!(e.contains("lr"), "{e}");
    let e = TrainConfig::from_toml("[generator]\nworkers = 0\n").unwrap_err();
    assert!(e.contains("generator.workers"), "{e}");
    // The generator's checks are written once: a training config and the stream itself
    // refuse the same value with the same words.
    let e = TrainConfig::from_toml("[generator]\nshuffle_buffer = 0\n").unwrap_err();
    assert!(
        e.contains("generator.shuffle_buffer") && e.contains("at least 1"),
        "{e}"
    );
    let zero = GeneratorConfig {
        shuffle_buffer: 0,
        ..Default::default()
    };
    let e = gridnav_generator::Generator::start(&zero)
        .err()
        .expect("refused")
        .to_string();
    assert!(e.contains("shuffle_buffer") && e.contains("at least 1"), "{e}");
    let e = TrainConfig::from_toml("stepz = 3").unwrap_err();
    assert!(e.contains("stepz"), "{e}");
    let c = TrainConfig::from_toml("steps = 10\n[generator]\nworkers = 1\n").unwrap();
    assert_eq!((c.steps, c.generator.workers, c.batch), (10, 1, 32));
    let s = LrSchedule::Cosine {
        warmup: 10,
        final_fraction: 0.1,
    };
    assert!((s.rate(1.0, 0, 100) - 0.1).abs() < 1e-12);
    assert!((s.rate(1.0, 9, 100) - 1.0).abs() < 1e-12);
    assert!((s.rate(1.0, 100, 100) - 0.1).abs() < 1e-9);
}

/// `init` starts a new run from a checkpoint's weights: its first step begins from them (the
/// same loss as the run that wrote them would see on the same batch), and the samples behind
/// them are carried into the new run's count.
#[test]
fn a_run_from_init_starts_from_the_checkpoint_and_counts_its_samples() {
    let _turn = serial();
    let stop = AtomicBool::new(false);
    let first = scratch("init-first");
    train(
        &small_config(2),
        &first,
        Opening::Fresh,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |_| {},
    )
    .unwrap();
    let ck = first.join(files::CHECKPOINT);
    let manifest = gridnav_unet::checkpoint::read_manifest(&ck).unwrap();
    assert_eq!(gridnav_trainer::checkpoint_samples(&manifest), 2);

    // Two runs on the same stream, one from fresh weights and one from the checkpoint: they
    // see the same first batch, so their first losses differ only by the starting weights.
    let from_init = TrainConfig {
        init: Some(ck.clone()),
        ..small_config(1)
    };
    let mut losses = Vec::new();
    for (name, config) in [("init-fresh", small_config(1)), ("init-second", from_init)] {
        let dir = scratch(name);
        let out = train(
            &config,
            &dir,
            Opening::Fresh,
            gridnav_unet::BackendKind::Flex,
            &stop,
            |p| losses.push(p.train_loss),
        )
        .unwrap();
        let expected_total = if config.init.is_some() { 3 } else { 1 };
        assert_eq!(out.state.samples_total(), expected_total, "{name}");
        let (model, m) =
            gridnav_unet::checkpoint::load(&dir.join(files::CHECKPOINT), &Device::flex()).unwrap();
        assert_eq!(gridnav_trainer::checkpoint_samples(&m), expected_total, "{name}");
        // PyTorch's num_batches_tracked on export: one per training step, the init's 2
        // steps included (each BatchNorm, counted the way PyTorch counts).
        let names = gridnav_unet::weights::batch_count_names(&model);
        let counts = m
            .provenance
            .batches_tracked_after(names.iter().map(String::as_str));
        assert_eq!(counts.len(), 46, "{name}");
        let expected_batches = if config.init.is_some() { 3 } else { 1 };
        assert!(
            counts.values().all(|&c| c == expected_batches),
            "{name}: {counts:?}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
    // The run from init saw, on its first batch, exactly the loss of the checkpoint's
    // weights on that batch.
    let device = Device::flex().autodiff();
    let (model, _) = gridnav_unet::checkpoint::load(&ck, &device).unwrap();
    let config = small_config(1);
    let mut stream = gridnav_generator::Generator::start(&config.generator).unwrap();
    let sample = stream.next_sample().unwrap();
    let b = Batch::from_samples(std::slice::from_ref(&sample), 64, 64, &device);
    let expected = masked_rmse(model.forward(b.input), b.target, b.mask)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap()[0] as f64;
    assert!((losses[1] - expected).abs() < 1e-6, "{} vs {expected}", losses[1]);
    assert!(
        (losses[0] - expected).abs() > 1e-6,
        "fresh weights gave the same loss"
    );
    std::fs::remove_dir_all(&first).unwrap();
}

/// A run that dies after a checkpoint and is resumed ends as one that never stopped: the
/// same BatchNorm running statistics (what eval-mode inference uses; a checkpoint holds those
/// of its own step, not of the step before) and each metrics row once.
#[test]
fn a_run_killed_after_a_checkpoint_resumes_as_if_never_stopped() {
    let _turn = serial();
    let stop = AtomicBool::new(false);
    let config = |steps| TrainConfig {
        batch: 2,
        ..small_config(steps)
    };
    // The straight run checkpoints at steps 2 and 4; when step 3 is reported its folder holds
    // the step-2 checkpoint and the process goes on, as a run killed during step 3 would
    // leave it. A copy of the folder taken then is resumed to step 4.
    let straight = scratch("bn-straight");
    let split = scratch("bn-split");
    let crashed = TrainConfig {
        checkpoint_every: 2,
        ..config(4)
    };
    train(
        &crashed,
        &straight,
        Opening::Fresh,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |p| {
            if p.step == 3 {
                copy_dir(&straight, &split);
            }
        },
    )
    .unwrap();
    let state = std::fs::read_to_string(split.join(files::CHECKPOINT).join(files::STATE)).unwrap();
    assert!(state.contains("\"step\": 2"), "{state}");
    train(
        &crashed,
        &split,
        Opening::Resume,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |_| {},
    )
    .unwrap();
    let device = Device::flex();
    let stats = |dir: &std::path::Path| {
        let (m, _) = gridnav_unet::checkpoint::load(&dir.join(files::CHECKPOINT), &device).unwrap();
        state_dict(&m)
            .unwrap()
            .into_iter()
            .filter(|(name, _, _)| name.contains("running_"))
            .collect::<Vec<_>>()
    };
    let (a, b) = (stats(&straight), stats(&split));
    assert!(!a.is_empty());
    // The metrics rows (step, train loss, validation loss): each step once, as if never
    // stopped.
    assert_eq!(metric_rows(&split), metric_rows(&straight));
    let differing = differing_tensors(&a, &b);
    assert!(
        differing.is_empty(),
        "{} of {} running statistics differ after resume, first: {:?}",
        differing.len(),
        a.len(),
        &differing[..differing.len().min(3)]
    );
    std::fs::remove_dir_all(&straight).unwrap();
    std::fs::remove_dir_all(&split).unwrap();
}

/// A run's metrics rows as `step,train_loss,val_loss`: what a resumed run must repeat.
fn metric_rows(dir: &std::path::Path) -> Vec<String> {
    std::fs::read_to_string(dir.join(files::METRICS))
        .unwrap()
        .lines()
        .map(|l| l.split(',').take(3).collect::<Vec<_>>().join(","))
        .collect()
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// Global-norm clipping: each step logs its gradient's norm; a bound it never reaches leaves
/// the run bit for bit as without clipping, and a bound below every norm changes it.
#[test]
fn gradient_clipping_scales_only_gradients_above_the_bound() {
    let _turn = serial();
    let stop = AtomicBool::new(false);
    let run = |name: &str, grad_clip: Option<f64>| {
        let dir = scratch(name);
        let config = TrainConfig {
            grad_clip,
            ..small_config(3)
        };
        let mut progress = Vec::new();
        train(
            &config,
            &dir,
            Opening::Fresh,
            gridnav_unet::BackendKind::Flex,
            &stop,
            |p| progress.push((p.train_loss, p.grad_norm)),
        )
        .unwrap();
        let header = std::fs::read_to_string(dir.join(files::METRICS)).unwrap();
        assert!(header.lines().next().unwrap().ends_with(",grad_norm"), "{header}");
        std::fs::remove_dir_all(&dir).unwrap();
        progress
    };
    let plain = run("clip-none", None);
    assert!(
        plain.iter().all(|&(_, norm)| norm.is_finite() && norm > 0.0),
        "{plain:?}"
    );
    assert_eq!(run("clip-loose", Some(1e9)), plain);
    let smallest = plain.iter().map(|&(_, n)| n).fold(f64::INFINITY, f64::min);
    let tight = run("clip-tight", Some(smallest / 100.0));
    assert_eq!(tight[0], plain[0], "the first loss comes before any update");
    assert_eq!(tight[0].1, plain[0].1, "and so does the first gradient");
    assert_ne!(tight[1].0, plain[1].0, "a clipped update changes what follows");
}

/// A kill during the checkpoint write leaves a resumable run: killed while `checkpoint.new`
/// was being written (a truncated weights file in it), or between the two renames that swap
/// it in (no `checkpoint`, a complete `checkpoint.new` and the previous `checkpoint.old`).
/// Either way the resumed run ends with the weights and metrics rows of one never stopped.
#[test]
fn a_kill_during_the_checkpoint_write_leaves_the_run_resumable() {
    let _turn = serial();
    let stop = AtomicBool::new(false);
    let config = TrainConfig {
        batch: 2,
        checkpoint_every: 2,
        ..small_config(4)
    };
    let straight = scratch("write-straight");
    let during = scratch("write-during");
    let between = scratch("write-between");
    train(
        &config,
        &straight,
        Opening::Fresh,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |p| {
            if p.step == 3 {
                copy_dir(&straight, &during);
                copy_dir(&straight, &between);
            }
        },
    )
    .unwrap();
    let ck = files::CHECKPOINT;
    // During: a partial checkpoint.new beside the intact step-2 checkpoint.
    let partial = during.join(format!("{ck}.new"));
    copy_dir(&during.join(ck), &partial);
    let weights = partial.join("model.bpk");
    let bytes = std::fs::read(&weights).unwrap();
    std::fs::write(&weights, &bytes[..bytes.len() / 3]).unwrap();
    // Between the renames: the step-2 checkpoint already moved to .old, a complete .new.
    std::fs::rename(between.join(ck), between.join(format!("{ck}.old"))).unwrap();
    copy_dir(
        &between.join(format!("{ck}.old")),
        &between.join(format!("{ck}.new")),
    );
    let weights = |dir: &std::path::Path| {
        let (m, _) = gridnav_unet::checkpoint::load(&dir.join(ck), &Device::flex()).unwrap();
        state_dict(&m).unwrap()
    };
    for dir in [&during, &between] {
        train(
            &config,
            dir,
            Opening::Resume,
            gridnav_unet::BackendKind::Flex,
            &stop,
            |_| {},
        )
        .unwrap();
        assert_eq!(metric_rows(dir), metric_rows(&straight), "{}", dir.display());
        assert!(
            weights(dir) == weights(&straight),
            "{}: other weights",
            dir.display()
        );
        let names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(ck))
            .collect();
        assert_eq!(names, vec![ck.to_string()], "no leftover checkpoint folders");
    }
    for dir in [&straight, &during, &between] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

/// A small on-policy setting: rollouts at steps 0 and 4 of a 6-step run, two 5-step
/// episodes each, half of every batch of 2 from them.
fn on_policy_config() -> TrainConfig {
    TrainConfig {
        batch: 2,
        checkpoint_every: 2,
        on_policy: gridnav_trainer::OnPolicyConfig {
            fraction: 0.5,
            every: 4,
            episodes: 2,
            buffer: 4,
            max_episode_steps: 5,
        },
        ..small_config(6)
    }
}

/// On-policy data: every rollout is logged, half of each batch comes from it (the run
/// differs from the teacher's stream alone), and a run killed between two rollouts resumes
/// as if never stopped (the rollout's weights are in the checkpoint, its states collected
/// again): the same metrics rows, rollouts and weights.
#[test]
fn an_on_policy_run_mixes_rollout_states_and_resumes_as_if_never_stopped() {
    let _turn = serial();
    let stop = AtomicBool::new(false);
    let config = on_policy_config();
    let straight = scratch("op-straight");
    let split = scratch("op-split");
    let mut rollouts_seen = Vec::new();
    let outcome = train(
        &config,
        &straight,
        Opening::Fresh,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |p| {
            if let Some(r) = &p.rollout {
                rollouts_seen.push(r.step);
            }
            if p.step == 3 {
                copy_dir(&straight, &split);
            }
        },
    )
    .unwrap();
    assert_eq!(rollouts_seen, [0, 4]);
    assert_eq!(outcome.state.samples, 6, "one teacher sample per step");
    assert_eq!(outcome.state.on_policy_samples, 6, "one rollout sample per step");
    assert_eq!(outcome.state.samples_total(), 12);
    let rollouts = std::fs::read_to_string(straight.join(files::ROLLOUTS)).unwrap();
    let lines: Vec<&str> = rollouts.lines().collect();
    assert_eq!(lines.len(), 3, "{rollouts}");
    // Each rollout: 2 episodes cut at 5 steps -> 10 states, 4 kept.
    for (line, step) in lines[1..].iter().zip([0, 4]) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(
            (f[0], f[1], f[5], f[6]),
            (step.to_string().as_str(), "2", "10", "4"),
            "{line}"
        );
    }
    // The split copy holds the step-2 checkpoint: between the rollouts of steps 0 and 4.
    let state = std::fs::read_to_string(split.join(files::CHECKPOINT).join(files::STATE)).unwrap();
    assert!(state.contains("\"step\": 2"), "{state}");
    assert!(
        split
            .join(files::CHECKPOINT)
            .join(files::ROLLOUT)
            .join("model.bpk")
            .exists()
    );
    train(
        &config,
        &split,
        Opening::Resume,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |_| {},
    )
    .unwrap();
    assert_eq!(metric_rows(&split), metric_rows(&straight));
    assert_eq!(
        std::fs::read_to_string(split.join(files::ROLLOUTS)).unwrap(),
        rollouts
    );
    let device = Device::flex();
    let weights = |dir: &std::path::Path| {
        let (m, _) = gridnav_unet::checkpoint::load(&dir.join(files::CHECKPOINT), &device).unwrap();
        state_dict(&m).unwrap()
    };
    assert!(
        weights(&split) == weights(&straight),
        "the resumed run's weights differ"
    );
    // Without on-policy data the same run trains on other samples.
    let teacher_only = scratch("op-off");
    let off = TrainConfig {
        on_policy: gridnav_trainer::OnPolicyConfig::default(),
        ..config.clone()
    };
    train_to_end(&off, &teacher_only, &stop).unwrap();
    assert_ne!(metric_rows(&teacher_only), metric_rows(&straight));
    assert!(!teacher_only.join(files::ROLLOUTS).exists());
    for d in [&straight, &split, &teacher_only] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// On-policy data for a residual student of the Bayesian teacher (the standing layer, a
/// teacher layer, labels of `bayes:3`, which weighs evidence it gathers step by step): the
/// rollouts run on the model's own eight-layer input and their samples train it beside the
/// stream's, and the run is deterministic (the same twice).
#[test]
fn an_on_policy_run_of_a_residual_bayes_student_trains_on_its_own_inputs() {
    let _turn = serial();
    let stop = AtomicBool::new(false);
    let mut config = on_policy_config();
    config.generator.input_layers = gridnav_policies::InputLayers::Standing;
    config.generator.teacher = gridnav_policies::TeacherSpec::Bayes(3.0);
    config.generator.input_teacher = Some(gridnav_policies::TeacherSpec::Belief(0.01));
    let mut rows = Vec::new();
    for name in ["op-residual-a", "op-residual-b"] {
        let dir = scratch(name);
        let outcome = train_to_end(&config, &dir, &stop).unwrap();
        assert_eq!(outcome.state.on_policy_samples, 6, "one rollout sample per step");
        let device = Device::flex();
        let (model, _) = gridnav_unet::checkpoint::load(&dir.join(files::CHECKPOINT), &device).unwrap();
        assert_eq!(model.residual(), Some(7), "the teacher layer is the eighth input");
        rows.push(metric_rows(&dir));
        std::fs::remove_dir_all(&dir).unwrap();
    }
    assert_eq!(rows[0], rows[1], "the same config gives the same run");
}

/// On-policy settings that cannot work are refused, naming the field.
#[test]
fn bad_on_policy_settings_name_the_field() {
    for (text, field) in [
        ("[on_policy]\nfraction = 1.0\n", "on_policy.fraction"),
        ("[on_policy]\nfraction = -0.1\n", "on_policy.fraction"),
        (
            "[on_policy]\nfraction = 0.25\nepisodes = 0\n",
            "on_policy.episodes",
        ),
        (
            "checkpoint_every = 50\n[on_policy]\nfraction = 0.25\nevery = 120\n",
            "on_policy.every",
        ),
    ] {
        let e = TrainConfig::from_toml(text).unwrap_err();
        assert!(e.contains(field), "{text}: {e}");
    }
    let c = TrainConfig::from_toml("[on_policy]\nfraction = 0.25\n").unwrap();
    assert_eq!(c.on_policy.per_batch(c.batch), 8);
    // Oracle labels were removed: an old config naming them is refused with the commit that
    // has them; the teacher's labels, the only ones, may still be named.
    // The rollouts' controller does not filter the map: a belief-filtered stream is refused.
    let e = TrainConfig::from_toml(
        "[on_policy]\nfraction = 0.25\n[generator]\nteacher = \"belief:0.1\"\nbelief_filter = true\n",
    )
    .unwrap_err();
    assert!(e.contains("belief_filter"), "{e}");
    let e = TrainConfig::from_toml("[generator]\nlabels = \"oracle\"\n").unwrap_err();
    assert!(e.contains("4e2fa64"), "{e}");
    assert!(TrainConfig::from_toml("[generator]\nlabels = \"teacher\"\n").is_ok());
    assert_eq!(c.on_policy.rollout_step(450), 400);
}

/// A run with the standing layer `C_T` (`input_layers = "standing"`, labels of `bayes:3`) from a
/// six-layer checkpoint: the model is widened by a seventh input channel with zero weights,
/// so its first loss is the checkpoint's own on the same batch's six layers, and training
/// moves those new weights (gradients reach them). The checkpoint it writes reads seven
/// layers, and a `--init` with more layers than the run's is refused.
#[test]
fn an_evidence_run_widens_a_six_layer_init_and_trains_the_new_layer() {
    use gridnav_policies::InputLayers;
    let _turn = serial();
    let stop = AtomicBool::new(false);
    let first = scratch("widen-first");
    train(
        &small_config(1),
        &first,
        Opening::Fresh,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |_| {},
    )
    .unwrap();
    let ck = first.join(files::CHECKPOINT);
    let mut evidence = small_config(3);
    evidence.generator.input_layers = InputLayers::Standing;
    evidence.generator.teacher = gridnav_policies::TeacherSpec::Bayes(3.0);
    evidence.init = Some(ck.clone());
    let dir = scratch("widen-second");
    let mut losses = Vec::new();
    train(
        &evidence,
        &dir,
        Opening::Fresh,
        gridnav_unet::BackendKind::Flex,
        &stop,
        |p| losses.push(p.train_loss),
    )
    .unwrap();
    let (widened, _) = gridnav_unet::checkpoint::load(&dir.join(files::CHECKPOINT), &Device::flex()).unwrap();
    assert_eq!(widened.in_channels(), 7);
    let stem = widened
        .encoder
        .conv1
        .weight
        .val()
        .into_data()
        .try_to_vec::<f32>()
        .unwrap();
    // [64, 7, 7, 7]: the seventh input channel's 49 weights of every output channel.
    let seventh = stem.chunks(49).skip(6).step_by(7);
    assert!(
        seventh.flatten().any(|&w| w != 0.0),
        "the new layer's weights never moved"
    );

    // The first loss: the six-layer checkpoint's on the first batch, its seventh layer unseen.
    let device = Device::flex().autodiff();
    let (six, _) = gridnav_unet::checkpoint::load(&ck, &device).unwrap();
    let mut stream = gridnav_generator::Generator::start(&evidence.generator).unwrap();
    let sample = stream.next_sample().unwrap();
    assert_eq!(sample.input.len(), 7 * 64 * 64);
    let mut paper = sample.clone();
    paper.input.truncate(6 * 64 * 64);
    let b = Batch::from_samples(std::slice::from_ref(&paper), 64, 64, &device);
    let expected = masked_rmse(six.forward(b.input), b.target, b.mask)
        .into_data()
        .try_to_vec::<f32>()
        .unwrap()[0] as f64;
    assert!((losses[0] - expected).abs() < 1e-5, "{} vs {expected}", losses[0]);

    // A seven-layer init for a six-layer run is refused, naming the layers.
    let back = TrainConfig {
        init: Some(dir.join(files::CHECKPOINT)),
        ..small_config(1)
    };
    let narrow = scratch("widen-narrow");
    let e = train_to_end(&back, &narrow, &stop).unwrap_err();
    assert!(e.to_string().contains("input layers"), "{e}");
    for d in [first, dir, narrow] {
        let _ = std::fs::remove_dir_all(d);
    }
}
