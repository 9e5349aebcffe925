//! Policy names (`PolicySpec`), the sweep, and the policies built from names: the random
//! policy, `bayes`, `nn-perfect` and the controller's tie settings.

use gridnav_controller::ValueMapConfig;
use gridnav_env::Scenario;
use gridnav_eval::PolicySpec;
use gridnav_teachers::{EpisodeRecord, Runner};

/// One episode on seed `seed` of the policy `spec` names (any that needs no trained model and
/// no true map), built for the runner's scenario, `controller` where the name gives none.
fn run_spec(runner: &mut Runner, spec: PolicySpec, controller: ValueMapConfig, seed: u64) -> EpisodeRecord {
    let mut policy = spec
        .build(controller, runner.scenario())
        .unwrap()
        .expect("a policy without a model");
    runner.run(policy.as_mut(), seed).unwrap()
}

/// The random policy walks the same path for the same episode seed and another for
/// another: its draws come from the episode's policy stream alone.
#[test]
fn the_random_policy_is_seeded_by_the_episode() {
    use gridnav_controller::ValueMapConfig;
    use gridnav_eval::PolicySpec;
    let scenario = Scenario::builtin("search-16").unwrap();
    let mut runner = Runner::new(scenario.clone()).unwrap();
    let spec: PolicySpec = "random".parse().unwrap();
    let mut policy = spec.build(ValueMapConfig::default(), &scenario).unwrap().unwrap();
    let a = runner.run(policy.as_mut(), 5).unwrap();
    let b = runner.run(policy.as_mut(), 5).unwrap();
    let c = runner.run(policy.as_mut(), 6).unwrap();
    assert_eq!(a, b);
    assert_ne!(a.path, c.path);
}

/// Every policy name survives a round trip through [`PolicySpec`], and bad names are clear
/// errors, never panics.
#[test]
fn policy_names_round_trip() {
    use gridnav_controller::ValueMapConfig;
    use gridnav_eval::PolicySpec;
    for name in [
        "greedy",
        "random",
        "oracle",
        "weighted:1",
        "weighted:-0.25",
        "nn",
        "nn-perfect",
        "nn@paper",
        "nn-perfect@paper/walk=128",
        "nn@paper/gamma=0.5/walk=64",
    ] {
        let spec: PolicySpec = name.parse().unwrap();
        assert_eq!(spec.to_string(), name, "{name}");
    }
    assert_eq!(
        "nn-perfect"
            .parse::<PolicySpec>()
            .unwrap()
            .controller(ValueMapConfig::paper()),
        Some(ValueMapConfig::paper()),
        "a bare name takes the default controller"
    );
    assert!(
        "greedy"
            .parse::<PolicySpec>()
            .unwrap()
            .build(ValueMapConfig::default(), &Scenario::detection())
            .unwrap()
            .is_some()
    );
    assert!(
        "nn".parse::<PolicySpec>()
            .unwrap()
            .build(ValueMapConfig::default(), &Scenario::detection())
            .unwrap()
            .is_none()
    );
    for (bad, says) in [
        ("weighted:x", "theta"),
        ("weighted:inf", "theta"),
        ("greedy@paper", "only nn"),
        ("nn@tuned", "controller"),
        ("uniform", "unknown policy"),
        ("", "unknown policy"),
    ] {
        let e = bad.parse::<PolicySpec>().unwrap_err();
        assert!(e.contains(says), "{bad}: {e}");
    }
}

/// The sweep's theta grid hits both ends without drift and refuses what cannot be a grid; its
/// summary has one row per theta, a table line for each, and the oracle's mean beside it.
#[test]
fn the_sweep_grid_and_summary() {
    use gridnav_eval::{SweepSummary, ThetaGridError, run_sweep, theta_grid};
    let grid = theta_grid(-2.0, 2.0, 0.25).unwrap();
    assert_eq!(grid.len(), 17);
    assert_eq!((grid[0], grid[8], grid[16]), (-2.0, 0.0, 2.0));
    assert_eq!(theta_grid(1.0, 0.0, 0.5), Err(ThetaGridError::Invalid));
    assert_eq!(theta_grid(0.0, 1.0, f32::NAN), Err(ThetaGridError::Invalid));
    assert_eq!(theta_grid(0.0, 2.0, 1e-4), Err(ThetaGridError::TooMany(20_001)));
    let scenario = Scenario::sweep();
    let thetas = [-1.0, 1.0];
    let per_theta = run_sweep(&scenario, &thetas, &[1, 2], || {}).unwrap();
    let summary = SweepSummary::new("sweep-test", &thetas, &per_theta);
    assert_eq!(summary.episodes, 2);
    assert_eq!(summary.thetas.len(), 2);
    let oracle = per_theta[0].iter().map(|r| r.oracle_steps as f64).sum::<f64>() / 2.0;
    assert_eq!(summary.oracle_mean, oracle);
    assert_eq!(summary.table().lines().count(), 3);
    assert!(!summary.to_json().contains("oracle_mean"));
}

/// `run`'s policy names are `eval`'s; the older `weighted` with a separate theta is the same
/// policy, and a theta beside any other name is an error, not ignored.
#[test]
fn policy_names_with_a_separate_theta() {
    use gridnav_eval::PolicySpec;
    let spec = PolicySpec::with_theta;
    assert_eq!(spec("weighted:0.5", None).unwrap(), PolicySpec::Weighted(0.5));
    assert_eq!(spec("weighted", Some(0.5)).unwrap(), PolicySpec::Weighted(0.5));
    assert_eq!(spec("weighted", None).unwrap(), PolicySpec::Weighted(1.0));
    assert_eq!(spec("belief:0.1", None).unwrap(), PolicySpec::Belief(0.1));
    assert_eq!(
        spec("nn-perfect", None).unwrap(),
        PolicySpec::NnPerfect(gridnav_teachers::TeacherSpec::Weighted(1.0), None)
    );
    assert!(spec("weighted:1", Some(1.0)).is_err());
    assert!(spec("greedy", Some(1.0)).is_err());
    assert!(spec("weighted", Some(f32::NAN)).is_err());
    assert!(spec("wieghted:1", None).is_err());
}

/// `bayes:COST` is `belief:0.01` with head starts: a cost so small that every head start
/// rounds to 0 walks `belief:0.01`'s episodes step for step; the name reads back.
#[test]
fn bayes_with_one_candidate_is_the_belief_teacher() {
    use gridnav_eval::PolicySpec;
    use gridnav_teachers::{Belief, Runner};
    assert_eq!("bayes:3".parse::<PolicySpec>().unwrap(), PolicySpec::Bayes(3.0));
    assert_eq!(PolicySpec::Bayes(3.0).to_string(), "bayes:3");
    assert!("bayes:0".parse::<PolicySpec>().is_err());
    assert!("bayes:-1".parse::<PolicySpec>().is_err());
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    for seed in [1, 4, 9] {
        let plain = runner.run(&mut Belief::new(0.01), seed).unwrap();
        let tiny = runner.run(&mut Belief::with_cost(0.01, 1e-9), seed).unwrap();
        assert_eq!(plain.path, tiny.path, "seed {seed}");
    }
}

/// The controller fed the paper teacher's map computed on the mental map (`TeacherFed`)
/// walks `nn-perfect`'s episodes step for step (fed the map reconstructed from the input
/// layers), with the paper's controller and with walk mode; the names read back, the paper
/// teacher's flawless student has one name (`nn-perfect`), and a teacher that is not one is
/// refused.
#[test]
fn nn_perfect_of_the_paper_teacher_is_nn_perfect() {
    use gridnav_controller::{TeacherFed, ValueMapConfig};
    use gridnav_eval::PolicySpec;
    use gridnav_teachers::{Runner, TeacherSpec};
    for name in [
        "nn-perfect:bayes:3",
        "nn-perfect:belief:0.1@paper/walk=128",
        "nn-perfect:weighted:0.5",
        "nn-perfect@paper",
    ] {
        let spec: PolicySpec = name.parse().unwrap();
        assert_eq!(spec.to_string(), name);
    }
    for alias in ["nn-perfect:weighted:1", "nn-perfect"] {
        assert_eq!(alias.parse::<PolicySpec>().unwrap().to_string(), "nn-perfect");
    }
    assert_eq!(
        "nn-perfect:bayes:3".parse::<PolicySpec>().unwrap(),
        PolicySpec::NnPerfect(TeacherSpec::Bayes(3.0), None)
    );
    for bad in [
        "nn-perfect:greedy",
        "nn-perfect:oracle",
        "nn-perfect:bayes:0",
        "nn-perfect:nn",
    ] {
        assert!(bad.parse::<PolicySpec>().is_err(), "{bad}");
    }
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    for controller in [ValueMapConfig::paper(), "paper/walk=128".parse().unwrap()] {
        let plain = PolicySpec::NnPerfect(TeacherSpec::Weighted(1.0), Some(controller));
        let mut fed = TeacherFed::new(TeacherSpec::Weighted(1.0), controller, runner.scenario());
        for seed in [2, 5, 11] {
            let a = run_spec(&mut runner, plain, controller, seed);
            let b = runner.run(&mut fed, seed).unwrap();
            assert_eq!(a.path, b.path, "{controller} seed {seed}");
        }
    }
}

/// Walk mode's value map is a shortest path to the walk's destination alone, so two
/// neighbours are often equally valued; when the destination alternates between two goals
/// from one step to the next, action-order ties can send the agent back and forth between two
/// cells for good (the controller fed `bayes:3`'s maps did so for 4,000 steps on detection
/// seed 30001). `ties=prediction` breaks them by the prediction and finds the true target.
#[test]
fn ties_broken_by_the_prediction_end_the_two_cell_loop() {
    use gridnav_controller::ValueMapConfig;
    use gridnav_eval::PolicySpec;
    use gridnav_teachers::Runner;
    let controller: ValueMapConfig = "paper/walk=128/ties=prediction".parse().unwrap();
    let spec: PolicySpec = "nn-perfect:bayes:3".parse().unwrap();
    let mut runner = Runner::new(Scenario::detection()).unwrap();
    let record = run_spec(&mut runner, spec, controller, 30001);
    assert!(record.terminated && record.steps < 500, "{} steps", record.steps);
}
