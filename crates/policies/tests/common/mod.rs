//! Helpers for the policy tests: small hand-drawn worlds.

#![allow(dead_code)]

#[allow(unused_imports)] // each test file uses some of them
pub use gridnav_test_support::drawn::{env_on, sweep16, world};

use gridnav_policies::{EpisodeRecord, PolicySpec, Runner, ValueMapConfig};

/// One episode on seed `seed` of the policy `spec` names (any that needs no trained model and
/// no true map), built for the runner's scenario, `controller` where the name gives none.
pub fn run_spec(
    runner: &mut Runner,
    spec: PolicySpec,
    controller: ValueMapConfig,
    seed: u64,
) -> EpisodeRecord {
    let mut policy = spec
        .build(controller, runner.scenario())
        .unwrap()
        .expect("a policy without a model");
    runner.run(policy.as_mut(), seed).unwrap()
}
