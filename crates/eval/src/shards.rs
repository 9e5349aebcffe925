//! An evaluation cut into shards of a suite's seeds and merged back (docs/scale.md): each
//! shard is evaluated on its own (`cargo xtask eval` on a suite of some of the seeds, on any
//! machine), and the shards' `episodes.csv` files are read back into records, put in the
//! suite's order and summarised by the same code as one evaluation of the whole suite, so
//! the merged `episodes.csv` and summary are those of `eval` on one machine.

use crate::evaluation::{EPISODE_FIELDS, EvalPlan, EvalSummary, episodes_csv};
use gridnav_teachers::EpisodeRecord;
use std::collections::HashMap;

/// The seeds of shard `k` of `count`: every `count`-th seed of `seeds` from the `k`-th, so
/// that the shards' long and short episodes balance. Refused unless `k < count`.
pub fn shard_seeds(seeds: &[u64], k: usize, count: usize) -> Result<Vec<u64>, String> {
    if k >= count {
        return Err(format!("shard {k} of {count}: give 0 <= k < count"));
    }
    Ok(seeds.iter().skip(k).step_by(count).copied().collect())
}

/// The records of one shard's `episodes.csv`, by policy name and seed. The path and the
/// rewards are not in the file: the summary does not read them.
fn read_shard(text: &str, origin: &str) -> Result<HashMap<(String, u64), EpisodeRecord>, String> {
    let header = format!("policy,{EPISODE_FIELDS}");
    let mut lines = text.lines();
    if lines.next() != Some(header.as_str()) {
        return Err(format!(
            "{origin}: not an episodes.csv of `eval` (its header is `{header}`)"
        ));
    }
    let mut records = HashMap::new();
    for (k, line) in lines.enumerate() {
        let bad = || format!("{origin}: line {}: not an episode line", k + 2);
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 7 {
            return Err(bad());
        }
        let number = |i: usize| f[i].parse::<u64>().map_err(|_| bad());
        let flag = |i: usize| f[i].parse::<bool>().map_err(|_| bad());
        let record = EpisodeRecord {
            seed: number(1)?,
            steps: number(2)? as usize,
            total_reward: 0.0,
            terminated: flag(3)?,
            truncated: flag(4)?,
            path: Vec::new(),
            cleared: Vec::new(),
            oracle_steps: number(5)? as usize,
        };
        if records.insert((f[0].to_owned(), record.seed), record).is_some() {
            return Err(format!("{origin}: policy {} on seed {} twice", f[0], f[1]));
        }
    }
    Ok(records)
}

/// The evaluation of `plan` on `seeds` (a suite's, in its order) from the `episodes.csv`
/// texts of its shards (`(origin, text)` pairs, any order): `episodes.csv` and the summary
/// (`summary.json`) of `eval` on the whole suite. Refused, with the file named, where a
/// shard is not an `episodes.csv`, or a seed of the suite is missing or evaluated twice.
pub fn merge_shards(
    suite: &str,
    plan: &EvalPlan,
    seeds: &[u64],
    shards: &[(String, String)],
) -> Result<(String, String), String> {
    let mut all: HashMap<(String, u64), EpisodeRecord> = HashMap::new();
    for (origin, text) in shards {
        for (key, record) in read_shard(text, origin)? {
            if all.insert(key.clone(), record).is_some() {
                return Err(format!(
                    "{origin}: policy {} on seed {} is in another shard too",
                    key.0, key.1
                ));
            }
        }
    }
    let mut records = Vec::with_capacity(plan.names.len());
    for name in &plan.names {
        let mut column = Vec::with_capacity(seeds.len());
        for &seed in seeds {
            let record = all
                .remove(&(name.clone(), seed))
                .ok_or_else(|| format!("no shard has policy {name} on seed {seed}"))?;
            column.push(record);
        }
        records.push(column);
    }
    if let Some(((name, seed), _)) = all.into_iter().next() {
        return Err(format!(
            "policy {name} on seed {seed} is in a shard but not in the suite or the policies"
        ));
    }
    let csv = episodes_csv("policy", &plan.names, &records);
    Ok((csv, EvalSummary::new(suite, plan, &records).to_json()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluation::{merge_records, run_hand_written};
    use gridnav_controller::ValueMapConfig;
    use gridnav_env::Scenario;

    /// The shards of a suite, merged, are the whole suite's evaluation byte for byte.
    #[test]
    fn merged_shards_are_the_evaluation_of_the_whole_suite() {
        let scenario = Scenario::builtin("find-16").unwrap();
        let plan = EvalPlan::parse("weighted:1,greedy,random,oracle", None).unwrap();
        let seeds: Vec<u64> = (300_000..300_012).collect();
        let evaluate = |seeds: &[u64]| {
            let records =
                run_hand_written(&plan, &scenario, seeds, ValueMapConfig::default(), || {}).unwrap();
            merge_records(&plan, records, Vec::new())
        };
        let whole = evaluate(&seeds);
        let expected = (
            episodes_csv("policy", &plan.names, &whole),
            EvalSummary::new("s", &plan, &whole).to_json(),
        );
        let shards: Vec<(String, String)> = (0..3)
            .rev()
            .map(|k| {
                let part = evaluate(&shard_seeds(&seeds, k, 3).unwrap());
                (format!("shard {k}"), episodes_csv("policy", &plan.names, &part))
            })
            .collect();
        assert_eq!(merge_shards("s", &plan, &seeds, &shards).unwrap(), expected);
        // A missing shard, a shard given twice, a file that is no episodes.csv: one line each.
        let e = merge_shards("s", &plan, &seeds, &shards[..2]).unwrap_err();
        assert!(e.starts_with("no shard has policy weighted:1 on seed"), "{e}");
        let twice = [shards.clone(), shards[..1].to_vec()].concat();
        assert!(
            merge_shards("s", &plan, &seeds, &twice)
                .unwrap_err()
                .contains("in another shard too")
        );
        let junk = [("x.csv".to_string(), "a,b\n".to_string())];
        assert!(
            merge_shards("s", &plan, &seeds, &junk)
                .unwrap_err()
                .starts_with("x.csv: not an episodes.csv")
        );
    }

    #[test]
    fn shards_take_every_kth_seed() {
        let seeds: Vec<u64> = (0..7).collect();
        assert_eq!(shard_seeds(&seeds, 0, 3).unwrap(), [0, 3, 6]);
        assert_eq!(shard_seeds(&seeds, 2, 3).unwrap(), [2, 5]);
        assert!(shard_seeds(&seeds, 3, 3).is_err() && shard_seeds(&seeds, 0, 0).is_err());
    }
}
