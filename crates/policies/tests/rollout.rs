//! The rollout teacher: its sampled worlds agree with what the agent knows, it is its base
//! policy when it has no option to weigh, and its episodes are reproducible.

mod common;

use gridnav_env::{Cell, Env, EpisodeRng, Scenario, Stream, episode_rng};
use gridnav_policies::belief::Belief;
use gridnav_policies::evidence::BAYES_THRESHOLD;
use gridnav_policies::rollout::{Rollout, RolloutConfig, WorldSampler};
use gridnav_policies::{OBSERVED_FREE, OBSERVED_WALL, PolicySpec, Runner};
use gridnav_test_support::invariants::free_regions;

/// Midway through `bayes:3` episodes, every sampled world keeps each observed cell as it was
/// seen, the agent where it is, a target on every detected cell and exactly one true target;
/// no target lies on a cell the agent has stood on; the FREE cells are one region, as the
/// generator's caves are; the environment accepts the world; and the same seed gives the
/// same world.
#[test]
fn sampled_worlds_agree_with_the_mental_map() {
    let scenario = Scenario::detection();
    let mut runner = Runner::new(scenario.clone()).unwrap();
    let mut sampler = WorldSampler::new(scenario.clone());
    let mut env = Env::new(scenario.clone()).unwrap();
    let mut detected_somewhere = false;
    for seed in [3u64, 8, 21] {
        let mut base = Belief::with_cost(BAYES_THRESHOLD, 3.0);
        runner.run_to(&mut base, seed, 40).unwrap();
        let map = runner.map();
        let start = runner.env().world().unwrap().agent;
        let llr = base.log_likelihood_ratios().to_vec();
        let ever = map.detections().iter().filter(|t| **t > 0.0).count();
        detected_somewhere |= ever > 0;
        for k in 0..5u64 {
            let mut rng: EpisodeRng = episode_rng(k, Stream::Policy);
            let world = sampler.sample(map, &llr, ever, start, &mut rng).expect("a world");
            let mut again = episode_rng(k, Stream::Policy);
            assert_eq!(
                sampler.sample(map, &llr, ever, start, &mut again).as_ref(),
                Some(&world),
                "seed {seed} world {k}: the same draws give the same world"
            );
            let g = &world.grid;
            for i in 0..g.len() {
                let cell = g.cells()[i];
                match map.occupancy()[i] {
                    OBSERVED_WALL => assert_eq!(cell, Cell::Wall, "seed {seed} cell {i}"),
                    OBSERVED_FREE => {
                        let seen = if map.meadow()[i] == 1.0 {
                            Cell::Meadow
                        } else if map.forest()[i] == 1.0 {
                            Cell::Forest
                        } else {
                            Cell::Free
                        };
                        assert_eq!(cell, seen, "seed {seed} cell {i}");
                    }
                    _ => {}
                }
            }
            assert_eq!(world.agent, map.agent());
            assert_eq!(
                free_regions(g),
                1,
                "seed {seed} world {k}: FREE cells cut off from the agent's region"
            );
            assert_eq!(world.targets.iter().filter(|t| t.is_true).count(), 1);
            assert!(world.targets.len() <= scenario.placement.targets);
            for (i, _) in map.detections().iter().enumerate().filter(|(_, t)| **t > 0.0) {
                assert!(
                    world.targets.iter().any(|t| g.index(t.pos) == i),
                    "seed {seed} world {k}: detected cell {i} holds no target"
                );
            }
            for t in &world.targets {
                let i = g.index(t.pos);
                assert!(
                    map.detections()[i] > 0.0 || map.path()[i] == 0.0,
                    "seed {seed} world {k}: a target where the agent has stood"
                );
            }
            env.reset_world(world, k)
                .expect("the environment accepts the world");
        }
    }
    assert!(detected_somewhere, "no episode had a detection by step 40");
}

/// With no walk-there-first option to weigh, the rollout policy is its base policy,
/// `bayes:3`, step for step.
#[test]
fn rollout_without_options_is_its_base_policy() {
    let scenario = Scenario::detection();
    let mut runner = Runner::new(scenario.clone()).unwrap();
    let config = RolloutConfig {
        candidates: 0,
        worlds: 2,
        ..RolloutConfig::default()
    };
    for seed in [2u64, 6] {
        let base = runner
            .run(&mut Belief::with_cost(BAYES_THRESHOLD, 3.0), seed)
            .unwrap();
        let rollout = runner
            .run(&mut Rollout::new(config, scenario.clone()).unwrap(), seed)
            .unwrap();
        assert_eq!(rollout.path, base.path, "seed {seed}");
    }
}

/// A rollout episode finds the true target, and running it again gives the same episode;
/// the name reads back, and a zero world count is refused.
#[test]
fn rollout_episodes_are_reproducible() {
    let spec: PolicySpec = "rollout:3".parse().unwrap();
    assert_eq!(spec, PolicySpec::Rollout(3));
    assert_eq!(spec.to_string(), "rollout:3");
    assert!("rollout:0".parse::<PolicySpec>().is_err());
    assert!("rollout:x".parse::<PolicySpec>().is_err());
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    let default = gridnav_policies::ValueMapConfig::default();
    let first = common::run_spec(&mut runner, spec, default, 4);
    let second = common::run_spec(&mut runner, spec, default, 4);
    assert!(first.terminated, "the true target was not found");
    assert_eq!(first.path, second.path);
}
