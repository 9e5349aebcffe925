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

/// Parses `R,C` into a position.
pub fn parse_pos(s: &str) -> Result<Pos, String> {
    let (r, c) = s
        .split_once(',')
        .ok_or_else(|| format!("`{s}` is not of the form ROW,COL"))?;
    let num = |x: &str| {
        x.trim()
            .parse::<usize>()
            .map_err(|_| format!("`{s}` is not of the form ROW,COL with non-negative integers"))
    };
    Ok(Pos::new(num(r)?, num(c)?))
}

/// Writes `bytes` to `path` atomically: a temporary file beside it, then a rename (the one
/// implementation, `gridnav_unet::checkpoint::write_atomic`).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(gridnav_unet::checkpoint::write_atomic(path, bytes)?)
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

/// The CPU's model name as the OS reports it (`model name` in /proc/cpuinfo), for naming the
/// machine beside a speed figure; "unknown CPU" where it cannot be read.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, name)| name.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

/// The project's commit (`git describe --always --dirty`), when this is a git checkout with
/// git installed.
pub fn commit() -> Option<String> {
    let out = std::process::Command::new("git")
        .arg("-C")
        .arg(project_root())
        .args(["describe", "--always", "--dirty", "--abbrev=7"])
        .output()
        .ok()?;
    let text = String::from_utf8(out.stdout).ok()?;
    (out.status.success() && !text.trim().is_empty()).then(|| text.trim().to_owned())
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
    #[arg(long, value_parser = parse_pos)]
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
