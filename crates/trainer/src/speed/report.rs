//! What `bench` prints of the measurements of [`super`]: one table or line per target, and
//! the U-Net against PyTorch's smp (the timings of `scripts/bench_torch.py`, their ratios).

use super::{EnvSpeed, PolicySpeed, StreamSpeed, UnetSpeed, UnetSpeedConfig};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// `bench env`'s table: generation time, random-action steps per second (the environment
/// alone, and with the mental map updated) and random waypoint actions per second per
/// scenario, medians of `runs` runs of `maps` maps and `steps` steps.
pub fn env_table(rows: &[EnvSpeed], runs: usize, maps: usize, steps: usize) -> String {
    let mut out = format!(
        "bench env: median of {runs} runs, {maps} maps and {steps} random-action steps per run, one thread\n"
    );
    let _ = writeln!(
        out,
        "{:<10} {:>18} {:>16} {:>20} {:>18} {:>15}",
        "scenario",
        "generation ms/map",
        "steps/second",
        "with mental map/s",
        "waypoints/second",
        "steps/waypoint"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{:<10} {:>18.3} {:>16.0} {:>20.0} {:>18.0} {:>15.1}",
            r.scenario,
            r.generation_ms_per_map,
            r.steps_per_second,
            r.observed_steps_per_second,
            r.waypoints_per_second,
            r.steps_per_waypoint
        );
    }
    out
}

/// `bench policy`'s table: the weighted policy's decisions per second per scenario, medians
/// of `runs` runs of `decisions` decisions.
pub fn policy_table(rows: &[PolicySpeed], runs: usize, decisions: usize) -> String {
    let mut out = format!(
        "bench policy: weighted theta = 1, median of {runs} runs of {decisions} decisions, one thread\n"
    );
    let _ = writeln!(
        out,
        "{:<10} {:>18} {:>14} {:>16} {:>10}",
        "scenario", "decisions/second", "us/decision", "map update us", "act us"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{:<10} {:>18.0} {:>14.1} {:>16.1} {:>10.1}",
            r.scenario, r.decisions_per_second, r.us_per_decision, r.map_update_us, r.act_us
        );
    }
    out
}

/// `bench generator`'s line for one bare teacher: `rate` samples per second, the median of
/// `runs` runs.
pub fn generator_line(rate: f64, runs: usize) -> String {
    format!(
        "bench generator: one teacher (weighted theta = 1) on detection episodes, one thread, median of {runs} runs\n\
         {rate:.0} samples per second (input layers, D' and mask, then the teacher's step)\n"
    )
}

/// `bench generator --workers`'s table: the threaded stream's samples per second per
/// worker count on the CPU `cpu`, medians of `runs` runs.
pub fn stream_table(rows: &[StreamSpeed], runs: usize, cpu: &str) -> String {
    let mut out = format!(
        "bench generator: the threaded label stream (teachers, queues, shuffle buffer), {cpu}, median of {runs} runs\n"
    );
    for r in rows {
        let _ = writeln!(
            out,
            "{:>3} workers: {:>8.0} samples per second",
            r.workers, r.samples_per_second
        );
    }
    out
}

/// `bench unet --json --compare-torch`: ours, PyTorch's (absent without torch) and our time
/// over PyTorch's per configuration.
#[derive(Clone, Debug, Serialize)]
pub struct UnetComparison<'a> {
    /// Ours.
    #[serde(flatten)]
    pub ours: &'a UnetSpeed,
    /// PyTorch's, timed just before.
    pub torch: Option<&'a UnetSpeed>,
    /// Ours over PyTorch's.
    pub ratio: Option<UnetRatios>,
}

/// Our milliseconds per sample over PyTorch's, by batch size.
#[derive(Clone, Debug, Serialize)]
pub struct UnetRatios {
    /// Training steps.
    pub train: BTreeMap<usize, f64>,
    /// Inference.
    pub infer: BTreeMap<usize, f64>,
}

impl<'a> UnetComparison<'a> {
    /// Ours beside PyTorch's, with the ratios where both timed a configuration.
    pub fn new(ours: &'a UnetSpeed, torch: Option<&'a UnetSpeed>) -> Self {
        let over = |a: &BTreeMap<usize, f64>, b: &BTreeMap<usize, f64>| {
            a.iter()
                .filter_map(|(k, v)| b.get(k).map(|w| (*k, v / w)))
                .collect()
        };
        let ratio = torch.map(|t| UnetRatios {
            train: over(&ours.train, &t.train),
            infer: over(&ours.infer, &t.infer),
        });
        Self { ours, torch, ratio }
    }

    /// `bench unet`'s table: ms per sample by batch size (medians of `steps` steps), with
    /// PyTorch's and the ratio where there are both, the transformed filters kept and the
    /// training path's time where measured.
    pub fn table(&self, steps: usize) -> String {
        let (ours, torch) = (self.ours, self.torch);
        let mut out = format!(
            "bench unet: {} backend, {} threads, median of {steps} steps after a warm-up, ms per sample\n",
            ours.backend, ours.threads
        );
        let _ = writeln!(out, "CPU: {}, GEMM kernels: {}", ours.cpu, ours.simd);
        if let Some(t) = torch {
            let _ = writeln!(
                out,
                "PyTorch: {}, {} threads, timed just before",
                t.backend, t.threads
            );
        }
        let row = |out: &mut String, what: &str, b: usize, ms: f64, theirs: Option<f64>| {
            let _ = match theirs {
                Some(t) => writeln!(
                    out,
                    "{what} batch {b:>3}: {ms:>8.1} ms/sample   PyTorch {t:>7.1}   ratio {:>5.2}",
                    ms / t
                ),
                None => writeln!(out, "{what} batch {b:>3}: {ms:>8.1} ms/sample"),
            };
        };
        let small = |out: &mut String, ms: f64, before: Option<&f64>| {
            if let Some(before) = before {
                let _ = writeln!(
                    out,
                    "      F(2x2) tiles: {before:>8.1} ms/sample   default / F(2x2) {:>5.2}",
                    ms / before
                );
            }
        };
        for (b, ms) in &ours.train {
            row(
                &mut out,
                "train",
                *b,
                *ms,
                torch.and_then(|t| t.train.get(b).copied()),
            );
            small(&mut out, *ms, ours.train_small_tiles.get(b));
        }
        for (b, ms) in &ours.infer {
            row(
                &mut out,
                "infer",
                *b,
                *ms,
                torch.and_then(|t| t.infer.get(b).copied()),
            );
            if let Some(mb) = ours.filter_cache_mb.get(b) {
                let _ = writeln!(out, "      transformed filters kept: {mb:.0} MB");
            }
            if let Some(before) = ours.infer_training_path.get(b) {
                let _ = writeln!(
                    out,
                    "      training path: {before:>8.1} ms/sample   default / training path {:>5.2}",
                    ms / before
                );
            }
            small(&mut out, *ms, ours.infer_small_tiles.get(b));
        }
        out.push_str("train = forward, masked RMSE, backward, Adam; infer = eval-mode forward\n");
        out
    }
}

/// PyTorch's smp U-Net timed by `script` (`scripts/bench_torch.py`) under `python` with the
/// batch sizes and steps of `config` on `threads` threads, or why not (the interpreter,
/// torch or segmentation_models_pytorch missing, the script failing).
pub fn torch_speed(
    python: &Path,
    script: &Path,
    config: &UnetSpeedConfig,
    threads: usize,
) -> Result<UnetSpeed, String> {
    let list = |v: &[usize]| v.iter().map(usize::to_string).collect::<Vec<_>>().join(",");
    let output = std::process::Command::new(python)
        .arg(script)
        .args(["--batches", &list(&config.train_batches)])
        .args(["--infer-batches", &list(&config.infer_batches)])
        .args(["--steps", &config.steps.max(1).to_string()])
        .args(["--threads", &threads.to_string()])
        .output();
    match output {
        Err(e) => Err(format!("cannot run {}: {e}", python.display())),
        Ok(out) if out.status.success() => serde_json::from_slice::<UnetSpeed>(&out.stdout)
            .map_err(|e| format!("{} printed no timings: {e}", script.display())),
        Ok(out) => Err(String::from_utf8_lossy(&out.stderr)
            .lines()
            .last()
            .unwrap_or("the script failed")
            .to_owned()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn speed(train: &[(usize, f64)], infer: &[(usize, f64)]) -> UnetSpeed {
        UnetSpeed {
            backend: "flex".into(),
            threads: 2,
            train: train.iter().copied().collect(),
            infer: infer.iter().copied().collect(),
            ..UnetSpeed::default()
        }
    }

    /// The ratios are ours over PyTorch's, only where both timed a batch size, and the
    /// table shows them beside both times.
    #[test]
    fn the_comparison_divides_ours_by_pytorchs_where_both_ran() {
        let ours = speed(&[(32, 30.0)], &[(1, 20.0), (32, 8.0)]);
        let torch = speed(&[(32, 40.0)], &[(32, 10.0)]);
        let c = UnetComparison::new(&ours, Some(&torch));
        let ratio = c.ratio.as_ref().unwrap();
        assert_eq!(ratio.train[&32], 0.75);
        assert_eq!(ratio.infer.get(&1), None);
        assert_eq!(ratio.infer[&32], 0.8);
        let table = c.table(5);
        assert!(
            table.contains("infer batch  32:      8.0 ms/sample   PyTorch    10.0   ratio  0.80"),
            "{table}"
        );
        assert!(table.contains("infer batch   1:     20.0 ms/sample\n"), "{table}");
        assert!(UnetComparison::new(&ours, None).ratio.is_none());
    }
}
