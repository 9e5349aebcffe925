//! Summary statistics of a set of episodes.

use gridnav_env::EpisodeRng;
use gridnav_teachers::EpisodeRecord;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// Mean, median and spread of the steps of a set of episodes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of episodes.
    pub episodes: usize,
    /// Mean steps.
    pub mean: f64,
    /// Median steps.
    pub median: f64,
    /// Sample standard deviation of the steps (`n - 1` in the denominator).
    pub std: f64,
    /// Fewest steps.
    pub min: usize,
    /// Most steps.
    pub max: usize,
    /// Episodes cut off by `max_steps`.
    pub truncated: usize,
    /// Mean over episodes of steps / oracle steps.
    pub oracle_ratio: f64,
}

impl Summary {
    /// Summarises records (an empty slice gives NaNs and zeros).
    pub fn of(records: &[EpisodeRecord]) -> Self {
        let steps: Vec<f64> = records.iter().map(|r| r.steps as f64).collect();
        let ratios: Vec<f64> = records.iter().map(EpisodeRecord::oracle_ratio).collect();
        Self {
            episodes: records.len(),
            mean: mean(&steps),
            median: median(&steps),
            std: std_dev(&steps),
            min: records.iter().map(|r| r.steps).min().unwrap_or(0),
            max: records.iter().map(|r| r.steps).max().unwrap_or(0),
            truncated: records.iter().filter(|r| r.truncated).count(),
            oracle_ratio: mean(&ratios),
        }
    }
}

/// Arithmetic mean (NaN when empty).
pub fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// Median (NaN when empty).
pub fn median(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return f64::NAN;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Sample standard deviation (0 for fewer than two values).
pub fn std_dev(xs: &[f64]) -> f64 {
    if xs.len() < 2 {
        return 0.0;
    }
    let m = mean(xs);
    (xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (xs.len() - 1) as f64).sqrt()
}

/// How [`Paired`] bootstraps its interval of the geometric mean ratio: resample the maps with
/// replacement `resamples` times from a ChaCha stream seeded with `seed`, and take the
/// central `confidence` share of the resampled geometric means (a percentile bootstrap,
/// Efron & Tibshirani, ch. 13). Seeded, so the same episodes give the same interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bootstrap {
    /// Resamples of the maps.
    pub resamples: usize,
    /// The interval's coverage, in (0, 1).
    pub confidence: f64,
    /// The resampling stream's seed.
    pub seed: u64,
}

impl Default for Bootstrap {
    /// 2,000 resamples, a 95% interval, seed 0: the interval's ends move by about 0.002 of a
    /// ratio between seeds on 300 maps, a tenth of its width.
    fn default() -> Self {
        Self {
            resamples: 2000,
            confidence: 0.95,
            seed: 0,
        }
    }
}

impl Bootstrap {
    /// The interval of `exp(mean(logs))`: `[low, high]`, both `exp` of percentiles of the
    /// resampled means of `logs` (NaNs when `logs` is empty).
    pub fn geometric_mean_interval(&self, logs: &[f64]) -> [f64; 2] {
        if logs.is_empty() || self.resamples == 0 {
            return [f64::NAN, f64::NAN];
        }
        let mut rng = EpisodeRng::seed_from_u64(self.seed);
        let n = logs.len();
        let mut means: Vec<f64> = (0..self.resamples)
            .map(|_| (0..n).map(|_| logs[rng.random_range(0..n)]).sum::<f64>() / n as f64)
            .collect();
        means.sort_by(f64::total_cmp);
        let tail = (1.0 - self.confidence.clamp(0.0, 1.0)) / 2.0;
        [quantile(&means, tail).exp(), quantile(&means, 1.0 - tail).exp()]
    }
}

/// The `q`-quantile of sorted values, linearly interpolated between order statistics
/// (Hyndman & Fan's type 7, numpy's default); NaN when empty.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        n => {
            let h = (n - 1) as f64 * q.clamp(0.0, 1.0);
            let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

/// The step ratios above which a map counts in a policy's tail against the reference
/// ([`Paired::tail`]): 1.5x and 2x the reference's steps.
pub const TAIL_RATIOS: [f64; 2] = [1.5, 2.0];

/// A policy against a reference policy on the same episodes, map for map: what a mean that
/// one stuck episode carries cannot hide.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Paired {
    /// Episodes compared.
    pub episodes: usize,
    /// Geometric mean of the per-episode step ratios, policy / reference
    /// (`exp(mean(ln(a_i / b_i)))`, steps counted as at least 1): below 1 means fewer steps
    /// on the typical map.
    pub geometric_mean_ratio: f64,
    /// The 95% interval of the geometric mean ratio, `[low, high]`: a seeded bootstrap over
    /// the maps ([`Bootstrap::default`]).
    pub ratio_interval: [f64; 2],
    /// The share of maps on which the policy needs more than [`TAIL_RATIOS`]' 1.5x and 2x
    /// the reference's steps: the tail that a geometric mean averages away.
    pub tail: [f64; 2],
    /// Mean per-episode difference of steps, policy - reference.
    pub mean_difference: f64,
    /// Standard error of that mean (the differences' sample standard deviation / sqrt(n)).
    pub difference_se: f64,
    /// Episodes where the policy needed fewer steps than the reference.
    pub better: usize,
    /// Episodes where it needed more.
    pub worse: usize,
}

impl Paired {
    /// Compares `policy` with `reference`, episode `i` with episode `i` (the same map), with
    /// the default bootstrap; `None` unless both hold the same number of episodes, at least
    /// one.
    pub fn of(policy: &[EpisodeRecord], reference: &[EpisodeRecord]) -> Option<Self> {
        Self::with_bootstrap(policy, reference, &Bootstrap::default())
    }

    /// [`Paired::of`] with the interval from `bootstrap`.
    pub fn with_bootstrap(
        policy: &[EpisodeRecord],
        reference: &[EpisodeRecord],
        bootstrap: &Bootstrap,
    ) -> Option<Self> {
        if policy.len() != reference.len() || policy.is_empty() {
            return None;
        }
        let steps = |r: &EpisodeRecord| r.steps.max(1) as f64;
        let logs: Vec<f64> = policy
            .iter()
            .zip(reference)
            .map(|(a, b)| (steps(a) / steps(b)).ln())
            .collect();
        let diffs: Vec<f64> = policy
            .iter()
            .zip(reference)
            .map(|(a, b)| a.steps as f64 - b.steps as f64)
            .collect();
        let share_over = |ratio: f64| {
            let over = policy
                .iter()
                .zip(reference)
                .filter(|(a, b)| steps(a) > ratio * steps(b))
                .count();
            over as f64 / policy.len() as f64
        };
        Some(Self {
            episodes: policy.len(),
            geometric_mean_ratio: mean(&logs).exp(),
            ratio_interval: bootstrap.geometric_mean_interval(&logs),
            tail: TAIL_RATIOS.map(share_over),
            mean_difference: mean(&diffs),
            difference_se: std_dev(&diffs) / (diffs.len() as f64).sqrt(),
            better: diffs.iter().filter(|d| **d < 0.0).count(),
            worse: diffs.iter().filter(|d| **d > 0.0).count(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn records(steps: &[usize]) -> Vec<EpisodeRecord> {
        steps
            .iter()
            .enumerate()
            .map(|(i, &s)| EpisodeRecord {
                seed: i as u64,
                steps: s,
                total_reward: -(s as f64),
                terminated: true,
                truncated: false,
                path: Vec::new(),
                cleared: Vec::new(),
                oracle_steps: 1,
            })
            .collect()
    }

    /// One stuck reference episode makes the policy's mean the lower one, while it is worse
    /// on every other map: the paired statistics say so.
    #[test]
    fn one_stuck_episode_does_not_make_a_win() {
        let reference = records(&[100, 100, 100, 4000]);
        let policy = records(&[120, 120, 120, 800]);
        let p = Paired::of(&policy, &reference).unwrap();
        assert!(Summary::of(&policy).mean < Summary::of(&reference).mean);
        let want = ((1.2f64.ln() * 3.0 + 0.2f64.ln()) / 4.0).exp();
        assert!((p.geometric_mean_ratio - want).abs() < 1e-12);
        assert_eq!((p.better, p.worse), (1, 3));
        assert!((p.mean_difference - (60.0 - 3200.0) / 4.0).abs() < 1e-9);
        let diffs = [20.0, 20.0, 20.0, -3200.0];
        let se = std_dev(&diffs) / 2.0;
        assert!((p.difference_se - se).abs() < 1e-9);
        // Against itself: ratio 1, no difference.
        let same = Paired::of(&policy, &policy).unwrap();
        assert_eq!(same.geometric_mean_ratio, 1.0);
        assert_eq!((same.better, same.worse, same.mean_difference), (0, 0, 0.0));
        assert!(Paired::of(&policy, &reference[..2]).is_none());
    }

    /// The tail shares count the maps strictly over 1.5x and 2x the reference.
    #[test]
    fn tail_shares_count_maps_over_one_and_a_half_and_two_times() {
        let reference = records(&[100, 100, 100, 100, 100]);
        let policy = records(&[150, 151, 200, 201, 90]);
        let p = Paired::of(&policy, &reference).unwrap();
        assert_eq!(p.tail, [3.0 / 5.0, 1.0 / 5.0]);
        assert_eq!(Paired::of(&reference, &reference).unwrap().tail, [0.0, 0.0]);
    }

    /// The same episodes and seed give the same interval; another seed moves it a little.
    #[test]
    fn the_interval_is_seeded() {
        let logs: Vec<f64> = (0..300).map(|i| ((i * 37 % 101) as f64 / 50.0) - 1.0).collect();
        let b = Bootstrap::default();
        assert_eq!(b.geometric_mean_interval(&logs), b.geometric_mean_interval(&logs));
        let other = Bootstrap { seed: 1, ..b }.geometric_mean_interval(&logs);
        assert_ne!(other, b.geometric_mean_interval(&logs));
        let here = b.geometric_mean_interval(&logs);
        assert!((other[0] - here[0]).abs() < 0.01 && (other[1] - here[1]).abs() < 0.01);
    }

    /// Two maps, ratios 1 and 4: a resample holds neither, one or both of the ratio-4 map
    /// (chances 1/4, 1/2, 1/4), so the resampled geometric means are 1, 2 and 4 and the 95%
    /// interval is exactly [1, 4]. All ratios equal: the interval is that ratio.
    #[test]
    fn the_interval_of_known_cases() {
        let p = Paired::of(&records(&[100, 400]), &records(&[100, 100])).unwrap();
        assert!((p.geometric_mean_ratio - 2.0).abs() < 1e-12);
        assert!(
            (p.ratio_interval[0] - 1.0).abs() < 1e-12,
            "{:?}",
            p.ratio_interval
        );
        assert!(
            (p.ratio_interval[1] - 4.0).abs() < 1e-12,
            "{:?}",
            p.ratio_interval
        );
        let p = Paired::of(&records(&[150, 300, 75]), &records(&[100, 200, 50])).unwrap();
        assert!(p.ratio_interval.iter().all(|r| (r - 1.5).abs() < 1e-12));
    }

    /// On many maps the percentile interval of a mean is the normal one,
    /// `mean +- 1.96 sd / sqrt(n)` in the logs, within a tenth of its half-width.
    #[test]
    fn the_interval_of_many_maps_is_the_normal_one() {
        let mut rng = EpisodeRng::seed_from_u64(7);
        let logs: Vec<f64> = (0..1000).map(|_| rng.random_range(-1.0..1.0)).collect();
        let [lo, hi] = Bootstrap::default().geometric_mean_interval(&logs);
        let (m, half) = (mean(&logs), 1.96 * std_dev(&logs) / (logs.len() as f64).sqrt());
        assert!(
            (lo.ln() - (m - half)).abs() < 0.1 * half,
            "{} against {}",
            lo.ln(),
            m - half
        );
        assert!(
            (hi.ln() - (m + half)).abs() < 0.1 * half,
            "{} against {}",
            hi.ln(),
            m + half
        );
    }

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 4.0);
        assert!((quantile(&v, 0.5) - 2.5).abs() < 1e-12);
        assert!(quantile(&[], 0.5).is_nan());
    }

    proptest::proptest! {
        /// Whatever the steps, the interval holds the point estimate.
        #[test]
        fn the_interval_contains_the_point_estimate(
            pairs in proptest::collection::vec((1usize..4000, 1usize..4000), 2..200)
        ) {
            let (a, b): (Vec<usize>, Vec<usize>) = pairs.into_iter().unzip();
            let p = Paired::of(&records(&a), &records(&b)).unwrap();
            let [lo, hi] = p.ratio_interval;
            proptest::prop_assert!(lo <= p.geometric_mean_ratio * (1.0 + 1e-12), "{lo} > {}", p.geometric_mean_ratio);
            proptest::prop_assert!(hi >= p.geometric_mean_ratio * (1.0 - 1e-12), "{hi} < {}", p.geometric_mean_ratio);
        }
    }
}
