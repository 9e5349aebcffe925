//! Running many episodes on both cores: the engine behind `sweep` and `eval`.

use crate::util;
use anyhow::Result;
use gridnav_policies::{EpisodeRecord, Suite};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;

/// Loads a suite (a relative path is also looked up from the project root) and its first
/// `episodes` seeds (all of them where `None`), saying so if the suite is shorter.
pub fn load_suite(path: &Path, episodes: Option<usize>) -> Result<(Suite, Vec<u64>)> {
    if episodes == Some(0) {
        anyhow::bail!("--episodes must be at least 1");
    }
    let path = if path.is_relative() && !path.exists() {
        util::project_root().join(path)
    } else {
        path.to_path_buf()
    };
    let suite = Suite::load(&path)?;
    let seeds = suite.first(episodes.unwrap_or(usize::MAX)).to_vec();
    if let Some(episodes) = episodes
        && episodes > seeds.len()
    {
        eprintln!(
            "note: the suite {} has {} episodes; running those",
            suite.name,
            seeds.len()
        );
    }
    Ok((suite, seeds))
}

/// A progress bar of `episodes` episodes labelled `label`.
pub fn bar(label: &str, episodes: usize) -> ProgressBar {
    let bar = ProgressBar::new(episodes as u64).with_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} episodes, {elapsed} elapsed, ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_owned());
    bar
}

/// Writes `episodes.csv` ([`gridnav_policies::episodes_csv`]) to `path`.
pub fn write_episodes_csv(
    path: &Path,
    column: &str,
    labels: &[String],
    records: &[Vec<EpisodeRecord>],
) -> Result<()> {
    let csv = gridnav_policies::episodes_csv(column, labels, records);
    Ok(gridnav_files::write_atomic(path, csv.as_bytes())?)
}
