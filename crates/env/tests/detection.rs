//! The detection model (SPEC 3, Eqs. 1-2).

#![allow(clippy::needless_range_loop)] // grid tests index rows, columns and cells together

use gridnav_env::{
    Action, Cell, DetectionConfig, Env, Grid, Pos, Scenario, Target, World, false_alarm_probability,
    true_target_probability,
};

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn equations_1_and_2_at_their_break_points() {
    let d = DetectionConfig::default();
    let (m, f) = (&d.meadow, &d.forest);
    // Eq. 1, MEADOW a = 5, b = 0.2.
    assert!(close(true_target_probability(m, 0.0), 1.0));
    assert!(close(true_target_probability(m, 4.999), 1.0));
    assert!(close(true_target_probability(m, 5.0), 1.0));
    assert!(close(true_target_probability(m, 10.0), 0.5));
    assert!(close(true_target_probability(m, 15.0), 1.0 / 3.0));
    // Eq. 1, FOREST a = 3, b = 0.5.
    assert!(close(true_target_probability(f, 2.999), 1.0));
    assert!(close(true_target_probability(f, 3.0), 1.0));
    assert!(close(true_target_probability(f, 5.0), 0.5));
    // Eq. 2: 0 under 1, 0.8 at 1, then 0.8 / (b (d - 1) + 1).
    assert!(close(false_alarm_probability(0.8, m, 0.999), 0.0));
    assert!(close(false_alarm_probability(0.8, m, 1.0), 0.8));
    assert!(close(false_alarm_probability(0.8, m, 11.0), 0.4));
    assert!(close(false_alarm_probability(0.8, f, 6.0), 0.4));
    // Without terrain, or with detection off, everything visible is detected.
    assert!(close(d.probability(true, None, 30.0), 1.0));
    let off = DetectionConfig {
        enabled: false,
        ..DetectionConfig::default()
    };
    assert!(close(
        off.probability(false, Some(gridnav_env::Terrain::Forest), 30.0),
        1.0
    ));
}

/// Detection rate observed over many steps from a fixed distance matches the formula. The
/// agent stands against a wall and bumps into it, so the target stays at distance `d`.
/// Tolerance: 4.5 standard errors of a binomial proportion over `STEPS` draws.
#[test]
fn sampled_detection_rates_match_the_formula() {
    const STEPS: usize = 20_000;
    let cases = [
        (Cell::Meadow, true, 8usize),
        (Cell::Meadow, true, 12),
        (Cell::Forest, true, 5),
        (Cell::Forest, true, 9),
        (Cell::Meadow, false, 4),
        (Cell::Forest, false, 10),
    ];
    for (terrain, is_true, d) in cases {
        let mut s = Scenario::detection();
        s.rows = 16;
        s.cols = 16;
        s.max_steps = STEPS + 1;
        let mut grid = Grid::filled(16, 16, Cell::Wall);
        for c in 1..15 {
            grid.set(Pos::new(1, c), terrain);
        }
        let agent = Pos::new(1, 1);
        let target = Pos::new(1, 1 + d);
        let mut targets = vec![Target { pos: target, is_true }];
        if !is_true {
            // The scenario needs a true target; put it out of sight.
            grid.set(Pos::new(3, 3), Cell::Meadow);
            targets.push(Target {
                pos: Pos::new(3, 3),
                is_true: true,
            });
        }
        let mut env = Env::new(s.clone()).unwrap();
        env.reset_world(
            World {
                grid,
                agent,
                targets,
                separation: None,
            },
            d as u64,
        )
        .unwrap();
        let mut hits = 0;
        for _ in 0..STEPS {
            let st = env.step(Action::Up).unwrap();
            hits += st
                .observation
                .detections()
                .iter()
                .filter(|&&p| p == target)
                .count();
        }
        let curve = s.detection.curve(terrain.terrain().unwrap());
        let p = if is_true {
            true_target_probability(curve, d as f64)
        } else {
            false_alarm_probability(0.8, curve, d as f64)
        };
        let rate = hits as f64 / STEPS as f64;
        let tol = 4.5 * (p * (1.0 - p) / STEPS as f64).sqrt();
        assert!(
            (rate - p).abs() <= tol,
            "{terrain:?} true={is_true} d={d}: rate {rate:.4}, formula {p:.4}, tolerance {tol:.4}"
        );
    }
}
