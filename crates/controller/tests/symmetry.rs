//! The symmetry that test-time averaging ([`gridnav_agent::Symmetries`]) relies on: the
//! teacher's destination map of a turned or mirrored mental map is the turned or mirrored
//! destination map, on the states the teacher itself visits.

use gridnav_agent::{INPUT_CHANNELS, InputScaling, Symmetry};
use gridnav_controller::{Predictor, TeacherPredictor, ValueMapConfig, run_lockstep_visiting};
use gridnav_env::Scenario;

/// `D'(T x) = T D'(x)` for all eight symmetries, exactly, on every 5th decision state of the
/// NN controller fed the teacher's map on ten detection maps.
#[test]
fn the_teachers_labels_turn_with_the_map() {
    let scenario = Scenario::detection();
    let (rows, cols) = (scenario.rows, scenario.cols);
    let n = rows * cols;
    let seeds: Vec<u64> = (4100..4110).collect();
    let mut teacher = TeacherPredictor::new(1.0);
    let mut checker = TeacherPredictor::new(1.0);
    let mut visits = 0usize;
    let mut checked = 0usize;
    let (mut turned, mut plain, mut of_turned, mut expected) = (
        vec![0.0; INPUT_CHANNELS * n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
    run_lockstep_visiting(
        &scenario,
        &seeds,
        &mut teacher,
        ValueMapConfig::default(),
        |_, map, _| {
            visits += 1;
            if !visits.is_multiple_of(5) {
                return;
            }
            let x = map.input(InputScaling::RAW);
            checker.predict(&x, 1, rows, cols, &mut plain).unwrap();
            for s in Symmetry::ALL {
                s.transform(&x, rows, cols, &mut turned);
                checker.predict(&turned, 1, rows, cols, &mut of_turned).unwrap();
                s.transform(&plain, rows, cols, &mut expected);
                assert_eq!(of_turned, expected, "{s:?}, decision {visits}");
            }
            checked += 1;
        },
    )
    .unwrap();
    assert!(checked > 100, "only {checked} states checked");
}
