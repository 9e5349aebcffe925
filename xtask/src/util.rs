//! Helpers shared by subcommands: argument parsing, atomic writes, the project root.

use anyhow::{Context, Result, bail};
use gridnav_env::{Env, Pos, Scenario};
use std::path::{Path, PathBuf};

/// The workspace root, found from this crate's manifest directory.
pub fn project_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// A built-in scenario name or a scenario file.
pub fn scenario(name_or_path: &str) -> Result<Scenario> {
    Ok(Scenario::resolve(name_or_path)?)
}

/// Creates the parent directory of `path` if needed.
pub fn ensure_parent(path: &Path) -> Result<()> {
    if let Some(dir) = path.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    Ok(())
}

/// Fails unless `path` ends in one of `exts`.
pub fn require_extension(path: &Path, exts: &[&str]) -> Result<()> {
    let ok = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| exts.iter().any(|x| x.eq_ignore_ascii_case(e)));
    if !ok {
        bail!(
            "{}: expected a file ending in .{}",
            path.display(),
            exts.join(" or .")
        );
    }
    Ok(())
}

/// A map at its first moment, as `map` and `render` choose it: scenario, seed, and where the
/// agent stands.
#[derive(clap::Args)]
pub struct MapMoment {
    /// Built-in scenario (`detection`, `sweep`) or a .toml/.json scenario file.
    #[arg(long, default_value = "detection")]
    pub scenario: String,
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Put the agent on this FREE cell, `ROW,COL`, to inspect line of sight from there.
    #[arg(long)]
    pub agent: Option<Pos>,
}

impl MapMoment {
    /// The environment reset to this moment.
    pub fn env(&self) -> Result<Env> {
        let mut env = Env::new(scenario(&self.scenario)?)?;
        env.reset_with_agent(self.seed, self.agent)?;
        Ok(env)
    }
}
