//! `metrics.csv`: what the training loop writes, the reader reads back.

use gridnav_trainer::metrics::Progress;
use gridnav_trainer::metrics::{self, HEADER, MetricsError};

fn progress(step: u64, val: Option<f64>) -> Progress {
    Progress {
        step,
        total: 100,
        train_loss: 0.0123456,
        val_loss: val,
        val_loss_average: val.map(|v| v / 2.0),
        samples_per_second: 27.25,
        data_wait_fraction: 0.0125,
        lr: 3e-4,
        grad_norm: 0.0731,
        rollout: None,
    }
}

/// Every column survives the round trip at the precision it is written with, and lines
/// without a validation leave it empty.
#[test]
fn written_lines_read_back() {
    let text = format!(
        "{HEADER}\n{}\n{}\n",
        metrics::line(&progress(5, None)),
        metrics::line(&progress(10, Some(0.0251)))
    );
    let rows = metrics::parse(&text, "test").unwrap();
    assert_eq!(rows.len(), 2);
    let (a, b) = (&rows[0], &rows[1]);
    assert_eq!((a.step, b.step), (5, 10));
    assert_eq!((a.val_loss, a.val_loss_average), (None, None));
    assert_eq!((b.val_loss, b.val_loss_average), (Some(0.0251), Some(0.01255)));
    assert!((a.train_loss - 0.012346).abs() < 1e-12);
    assert_eq!((a.samples_per_second, a.data_wait_fraction), (27.25, 0.0125));
    assert!((a.lr - 3e-4).abs() < 1e-12);
    assert_eq!(a.grad_norm, Some(0.0731));
}

/// Files from before the gradient norm was logged read with it absent; damaged files are
/// errors naming the line.
#[test]
fn old_and_damaged_files() {
    let old = "step,train_loss,val_loss,samples_per_second,data_wait_fraction,lr,val_loss_average\n\
               5,0.1,,20.0,0.01,1e-3,\n";
    let rows = metrics::parse(old, "old").unwrap();
    assert_eq!(rows[0].grad_norm, None);
    let e = metrics::parse(&format!("{HEADER}\n5,0.1,x,20,0,1e-3,,0.1\n"), "bad").unwrap_err();
    assert!(matches!(e, MetricsError::Malformed { line: 2, .. }), "{e}");
    let e = metrics::parse(&format!("{HEADER}\n"), "empty").unwrap_err();
    assert!(e.to_string().contains("no metrics yet"), "{e}");
}
