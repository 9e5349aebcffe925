//! # gridnav-env
//!
//! The partially observable cave grid-world of the paper (Sections II-A to II-C), as
//! specified in SPEC sections 1-5: cellular-automaton caves with optional MEADOW/FOREST
//! terrain, tabu-disk or random-walk target placement, symmetric-shadowcasting line of sight,
//! probabilistic target detection (Eqs. 1-2), deterministic moves and configurable rewards.
//!
//! ```
//! use gridnav_env::{Action, Env, Scenario};
//! let mut env = Env::new(Scenario::sweep()).unwrap();
//! let first = env.reset(7).unwrap();
//! assert_eq!(first.rows(), 64);
//! let step = env.step(Action::Up).unwrap();
//! assert_eq!(step.reward, -1.0);
//! ```
//!
//! Everything is deterministic given `(scenario, seed)`: all randomness comes from
//! [`episode_rng`].

mod detection;
mod env;
mod error;
mod fov;
mod generate;
mod geom;
mod grid;
mod observation;
mod rng;
mod scenario;

pub use detection::{false_alarm_probability, true_target_probability};
pub use env::{Env, Step, StepInfo, TargetState};
pub use error::{ConfigError, EnvError};
pub use fov::{FieldOfView, LineOfSight};
pub use generate::{Target, World, caves, paint_terrain};
pub use geom::{Action, Pos};
pub use grid::{Cell, Grid, Terrain};
pub use observation::{Layer, Observation};
pub use rng::{EpisodeRng, Stream, episode_rng};
pub use scenario::{
    CaveConfig, DetectionConfig, DetectionCurve, Goal, MAX_CELLS, MIN_SIDE, PlacementConfig, PlacementMethod,
    Rewards, Scenario, TerrainConfig,
};

/// The packed fuzz corpora of `fuzz/replay/` (written by `fuzz/pack.py`), for the tests that
/// replay them in `cargo test`.
pub mod fuzz_corpus {
    use std::path::{Path, PathBuf};

    /// The packed corpus of a fuzz target: `fuzz/replay/TARGET.corpus` of the workspace.
    pub fn path(target: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fuzz/replay")
            .join(format!("{target}.corpus"))
    }

    /// Every input of a packed corpus: each stored as its length (8 bytes, little-endian)
    /// and its bytes. A damaged pack is an error naming it.
    pub fn inputs(target: &str) -> std::io::Result<Vec<Vec<u8>>> {
        read(&path(target))
    }

    /// Every input of the packed corpus file at `path` (see [`inputs`]).
    pub fn read(path: &Path) -> std::io::Result<Vec<Vec<u8>>> {
        let bytes = std::fs::read(path)?;
        let damaged = || std::io::Error::other(format!("{}: damaged corpus pack", path.display()));
        let mut rest = bytes.as_slice();
        let mut inputs = Vec::new();
        while !rest.is_empty() {
            let (len, tail) = rest.split_at_checked(8).ok_or_else(damaged)?;
            let len = usize::try_from(u64::from_le_bytes(len.try_into().map_err(|_| damaged())?))
                .map_err(|_| damaged())?;
            let (input, tail) = tail.split_at_checked(len).ok_or_else(damaged)?;
            inputs.push(input.to_vec());
            rest = tail;
        }
        Ok(inputs)
    }
}

/// Helpers for property tests of generated maps; public so that other crates' tests can
/// check the same invariants.
pub mod invariants {
    use crate::grid::Grid;

    /// Whether any 2x2 window is a diagonal gap (SPEC 2 forbids them).
    pub fn has_diagonal_gap(grid: &Grid) -> bool {
        (0..grid.rows() - 1)
            .any(|r| (0..grid.cols() - 1).any(|c| crate::generate::diagonal_gap(grid, r, c).is_some()))
    }

    /// Number of 4-connected FREE regions.
    pub fn free_regions(grid: &Grid) -> usize {
        let mut seen = vec![false; grid.len()];
        let mut regions = 0;
        let mut stack = Vec::new();
        for s in 0..grid.len() {
            if seen[s] || !grid.cells()[s].is_free() {
                continue;
            }
            regions += 1;
            seen[s] = true;
            stack.push(s);
            while let Some(i) = stack.pop() {
                for n in grid.neighbour_indices(i).into_iter().flatten() {
                    if !seen[n] && grid.cells()[n].is_free() {
                        seen[n] = true;
                        stack.push(n);
                    }
                }
            }
        }
        regions
    }
}
