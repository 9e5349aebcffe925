//! The learning curve's points (how much training buys what quality): a checkpoint's NN
//! policy on a suite, placed by the training samples its weights had seen, and cached by the
//! weights' hash, the suite and the controller, so that adding a checkpoint to a curve
//! evaluates only that one.

use gridnav_files::write_atomic;
use gridnav_policies::{Driver, EpisodeRecord, PolicySpec, Summary, ValueMapConfig};
use gridnav_unet::UnetError;
use gridnav_unet::checkpoint;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Why a point of the curve cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum CurveError {
    /// The checkpoint's manifest records no training samples: the point has no place.
    #[error(
        "{0}: the manifest records no training samples (samples_total), so the point has no place on the curve"
    )]
    NoSamples(String),
    /// The checkpoint cannot be read.
    #[error(transparent)]
    Model(#[from] UnetError),
    /// The cache cannot be written.
    #[error(transparent)]
    Cache(#[from] gridnav_files::FileError),
    /// The evaluation failed.
    #[error(transparent)]
    Evaluate(Box<dyn std::error::Error + Send + Sync>),
}

/// One point of the curve: a checkpoint's NN policy on a suite.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CurvePoint {
    /// The checkpoint folder, as given.
    pub checkpoint: String,
    /// The hash of its weights (the manifest's).
    pub weights_sha256: String,
    /// Training samples the weights had seen.
    pub samples: u64,
    /// The suite's name.
    pub suite: String,
    /// The controller, as `--controller` writes it.
    pub controller: String,
    /// The steps' statistics.
    #[serde(flatten)]
    pub summary: Summary,
    /// Steps per episode, in the suite's order.
    pub steps: Vec<usize>,
}

/// The suite a point is measured on.
#[derive(Clone, Copy, Debug)]
pub struct CurveSuite<'a> {
    /// The suite's name.
    pub name: &'a str,
    /// Episodes evaluated (the suite's first seeds).
    pub episodes: usize,
    /// The controller, as `--controller` writes it.
    pub controller: &'a str,
}

/// The point of the checkpoint `dir` on `suite`: read from `cache_dir` where these weights
/// were evaluated on this suite and controller before (`cached` is then true), else made
/// from `evaluate()` (one record per episode) and stored there.
pub fn point<E>(
    dir: &Path,
    suite: CurveSuite<'_>,
    cache_dir: &Path,
    evaluate: impl FnOnce() -> Result<Vec<EpisodeRecord>, E>,
) -> Result<(CurvePoint, bool), CurveError>
where
    E: Into<Box<dyn std::error::Error + Send + Sync>>,
{
    let manifest = checkpoint::read_manifest(dir)?;
    let samples = crate::checkpoint_samples(&manifest);
    if samples == 0 {
        return Err(CurveError::NoSamples(dir.display().to_string()));
    }
    let cache = cache_file(cache_dir, &manifest.weights_sha256, suite);
    let cached = std::fs::read_to_string(&cache)
        .ok()
        .and_then(|t| serde_json::from_str::<CurvePoint>(&t).ok());
    let checkpoint = dir.display().to_string();
    if let Some(p) = cached {
        // The same weights, wherever they are now.
        return Ok((CurvePoint { checkpoint, ..p }, true));
    }
    let records = evaluate().map_err(|e| CurveError::Evaluate(e.into()))?;
    let point = CurvePoint {
        checkpoint,
        weights_sha256: manifest.weights_sha256.clone(),
        samples,
        suite: suite.name.to_string(),
        controller: suite.controller.to_string(),
        summary: Summary::of(&records),
        steps: records.iter().map(|r| r.steps).collect(),
    };
    let json = serde_json::to_string_pretty(&point).expect("a point serialises");
    write_atomic(&cache, json.as_bytes())?;
    Ok((point, false))
}

/// Where the point of the weights hashed `sha256` on `suite` is cached in `cache_dir`.
pub fn cache_file(cache_dir: &Path, sha256: &str, suite: CurveSuite<'_>) -> PathBuf {
    let key = format!(
        "{}-{}-{}-{}",
        &sha256[..sha256.len().min(16)],
        suite.name,
        suite.episodes,
        suite.controller.replace(['/', '='], "_")
    );
    cache_dir.join(format!("{key}.json"))
}

/// `curve.csv`: one line per point, `samples,mean,median,std,truncated,checkpoint`.
pub fn curve_csv(points: &[CurvePoint]) -> String {
    let mut csv = String::from("samples,mean,median,std,truncated,checkpoint\n");
    for p in points {
        let s = &p.summary;
        csv += &format!(
            "{},{:.2},{:.1},{:.2},{},{}\n",
            p.samples, s.mean, s.median, s.std, s.truncated, p.checkpoint
        );
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cache key holds what decides the point: the weights, the suite, its length and
    /// the controller; another of any of them is another file.
    #[test]
    fn the_cache_key_tells_weights_suites_and_controllers_apart() {
        let dir = Path::new("cache");
        let suite = CurveSuite {
            name: "detection-val",
            episodes: 100,
            controller: "paper/walk=128",
        };
        let a = cache_file(dir, "0123456789abcdef0123", suite);
        assert_eq!(
            a,
            dir.join("0123456789abcdef-detection-val-100-paper_walk_128.json")
        );
        assert_ne!(a, cache_file(dir, "1123456789abcdef0123", suite));
        assert_ne!(
            a,
            cache_file(
                dir,
                "0123456789abcdef0123",
                CurveSuite {
                    episodes: 40,
                    ..suite
                }
            )
        );
        let other = CurveSuite {
            controller: "paper/walk=64",
            ..suite
        };
        assert_ne!(a, cache_file(dir, "0123456789abcdef0123", other));
    }
}

/// A learning curve with its references on the same maps: `curve.json` of `cargo xtask
/// curve`.
#[derive(Clone, Debug)]
pub struct Curve {
    /// The suite's name.
    pub suite: String,
    /// Episodes per point.
    pub episodes: usize,
    /// The NN policy's controller, as text.
    pub controller: String,
    /// The teacher (weighted theta = 1) on the same maps.
    pub teacher: Summary,
    /// The same controller with a flawless predictor (`nn-perfect`) on the same maps.
    pub perfect_predictor: Summary,
    /// The points, by training samples.
    pub points: Vec<CurvePoint>,
}

/// The curve's references on `seeds` of `scenario`, on all cores (`on_episode` after each
/// episode): the teacher (weighted theta = 1) and `controller` with a flawless predictor
/// (`nn-perfect`).
pub fn references(
    scenario: &gridnav_env::Scenario,
    seeds: &[u64],
    controller: ValueMapConfig,
    on_episode: impl Fn() + Sync,
) -> Result<(Summary, Summary), gridnav_policies::JobsError> {
    let specs = [
        PolicySpec::Weighted(1.0),
        PolicySpec::NnPerfect(Default::default(), Some(controller)),
    ];
    let names: Vec<String> = specs.iter().map(ToString::to_string).collect();
    let driver = |c: usize| Driver::of(specs[c], controller, scenario);
    let runs = gridnav_policies::run_jobs(scenario, &names, seeds, driver, on_episode)?;
    Ok((Summary::of(&runs[0]), Summary::of(&runs[1])))
}

impl Curve {
    /// The curve of `points` (sorted here by samples) with the references' summaries.
    pub fn new(
        on: CurveSuite<'_>,
        teacher: Summary,
        perfect_predictor: Summary,
        mut points: Vec<CurvePoint>,
    ) -> Self {
        points.sort_by_key(|p| p.samples);
        Self {
            suite: on.name.to_owned(),
            episodes: on.episodes,
            controller: on.controller.to_owned(),
            teacher,
            perfect_predictor,
            points,
        }
    }

    /// `curve.json`: the suite, the controller, both references and every point.
    pub fn to_json(&self) -> String {
        let json = serde_json::json!({
            "suite": self.suite,
            "episodes": self.episodes,
            "controller": self.controller,
            "teacher": self.teacher,
            "perfect_predictor": self.perfect_predictor,
            "points": self.points,
        });
        serde_json::to_string_pretty(&json).expect("plain numbers and strings")
    }

    /// The table `curve` prints (Markdown, one row per point) and the references' line.
    pub fn table(&self) -> String {
        let mut out = format!(
            "learning curve on {} ({} episodes), controller {}\n| samples | mean | median | truncated |\n|---|---|---|---|\n",
            self.suite, self.episodes, self.controller
        );
        for p in &self.points {
            let s = &p.summary;
            out += &format!(
                "| {} | {:.1} | {:.1} | {} |\n",
                p.samples, s.mean, s.median, s.truncated
            );
        }
        let (t, q) = (&self.teacher, &self.perfect_predictor);
        out += &format!(
            "teacher (weighted theta = 1): {:.1} / {:.1}; perfect predictor: {:.1} / {:.1}\n",
            t.mean, t.median, q.mean, q.median
        );
        out
    }
}
