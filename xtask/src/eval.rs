//! `cargo xtask eval`: every policy on the same maps of a suite (paper Section IV-C, Fig. 13),
//! beside the oracle's lower bound.

use crate::episodes;
use crate::util;
use anyhow::{Context, Result};
use gridnav_policies::{DEFAULT_POLICIES, EvalError, EvalPlan, EvalSummary, merge_records, run_hand_written};
use gridnav_policies::{EpisodeRecord, ValueMapConfig};
use gridnav_render::charts;
use gridnav_trainer::{SHIPPED_CHECKPOINT, default_checkpoint, other_models_note};
use gridnav_unet::burn::prelude::Device;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// Arguments of `eval`.
#[derive(clap::Args)]
pub struct Args {
    /// Episodes: the first N seeds of the suite [default: all of them].
    #[arg(long)]
    episodes: Option<usize>,
    /// A trained U-Net checkpoint folder for the `nn` policy (default: the shipped model,
    /// checkpoints/unet).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Comma-separated policies: nn, nn-perfect (the value-map controller fed the teacher's
    /// own destination map: a flawless model), nn-perfect:TEACHER (the same fed another
    /// teacher's map), weighted:THETA, belief:THRESHOLD, bayes:COST, greedy, random (a uniformly drawn step each step), oracle. `nn` and
    /// `nn-perfect` take a controller after `@` (e.g. `nn-perfect@paper/gamma=0.5`,
    /// `nn-perfect:bayes:3@paper/walk=128`); without one they use --controller.
    #[arg(long, default_value = DEFAULT_POLICIES)]
    policies: String,
    /// The suite file.
    #[arg(long, default_value = "datasets/detection-100.json")]
    suite: PathBuf,
    /// Output directory for episodes.csv, summary.json and eval.png.
    #[arg(long, default_value = "results/eval")]
    out_dir: PathBuf,
    /// Print the JSON summary on stdout instead of the table.
    #[arg(long)]
    json: bool,
    /// The policy every other is compared with map for map (the geometric mean of per-map
    /// step ratios, the paired difference of steps with its standard error, maps better and
    /// worse): one of --policies, as written there. Default: the teacher, weighted:1, when
    /// evaluated.
    #[arg(long)]
    reference: Option<String>,
    /// The value-map controller of `nn` and `nn-perfect` (Algorithm 1): `paper` (SPEC 9)
    /// followed by `/key=value` overrides of gamma, mu, tolerance, walk (STEPS|off: head
    /// for the first unobserved cell or known target on the teacher's walk over the
    /// prediction), belief (THRESHOLD|off: the
    /// network and the controller see only the detections whose posterior of being the
    /// true target is at least THRESHOLD), symmetries (1|2|4|8: the prediction averaged over
    /// that many turns and mirror images of the map, one forward pass each), ties
    /// (order|prediction|teacher: how walk mode breaks a tie between neighbours; teacher, a
    /// residual student's teacher layer, action order for other models).
    #[arg(long, default_value_t = ValueMapConfig::default())]
    controller: ValueMapConfig,
    /// Where the U-Net of `nn` runs.
    #[command(flatten)]
    backend: crate::backend::BackendArgs,
}

/// [`default_checkpoint`] of this project, naming the other model folders on stderr.
pub fn shipped_checkpoint() -> Option<PathBuf> {
    let (shipped, others) = default_checkpoint(&util::project_root());
    if let Some(note) = other_models_note(shipped.as_deref(), &others) {
        eprintln!("{note}");
    }
    shipped
}

pub fn run(args: Args) -> Result<()> {
    // The library's words, in the command line's terms.
    let cli_error = |empty: &'static str| {
        move |e: EvalError| match e {
            EvalError::Reference { reference, policies } => {
                anyhow::anyhow!("--reference {reference} is not among --policies ({policies})")
            }
            EvalError::Empty => anyhow::anyhow!("{empty}"),
            e => e.into(),
        }
    };
    let mut plan = EvalPlan::parse(&args.policies, args.reference.as_deref())
        .map_err(cli_error("--policies is empty"))?;
    let mut checkpoint = None;
    if plan.has_nn() {
        checkpoint = args.checkpoint.clone().or_else(shipped_checkpoint);
        if checkpoint.is_none() {
            eprintln!(
                "note: no shipped model in {SHIPPED_CHECKPOINT}; train one with `cargo xtask train` \
                 (then pass --checkpoint RUN/checkpoint/average): evaluating the other policies"
            );
            plan = plan.without_nn().map_err(cli_error("nothing left to evaluate"))?;
        }
    }
    let (suite, seeds) = episodes::load_suite(&args.suite, args.episodes)?;
    let start = std::time::Instant::now();
    // Every `nn` entry in one lockstep run: one U-Net batch per step for all of them.
    let controllers = plan.nn_controllers(args.controller);
    let hand_written = {
        let bar = episodes::bar("eval", (plan.names.len() - controllers.len()) * seeds.len());
        let records = run_hand_written(&plan, &suite.scenario, &seeds, args.controller, || bar.inc(1))?;
        bar.finish_and_clear();
        records
    };
    let nn = match &checkpoint {
        Some(dir) if !controllers.is_empty() => {
            let device = args.backend.device("eval")?;
            eval_nn_controllers(dir, &controllers, &suite.scenario, &seeds, &device)?
        }
        _ => Vec::new(),
    };
    let records = merge_records(&plan, hand_written, nn);
    let wall = start.elapsed().as_secs_f64();
    let summary = EvalSummary::new(&suite.name, &plan, &records);
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("cannot create {}", args.out_dir.display()))?;
    episodes::write_episodes_csv(
        &args.out_dir.join("episodes.csv"),
        "policy",
        &plan.names,
        &records,
    )?;
    let json = summary.to_json();
    gridnav_files::write_atomic(&args.out_dir.join("summary.json"), json.as_bytes())?;
    let panels = charts::eval_chart(&summary);
    charts::save_png(&args.out_dir.join("eval.png"), 1000, 450, &panels)?;
    if args.json {
        println!("{json}");
        return Ok(());
    }
    println!(
        "eval: {} episodes of suite {}, {} policies, {:.1} s on {} threads",
        seeds.len(),
        suite.name,
        plan.names.len(),
        wall,
        rayon::current_num_threads()
    );
    print!("{}", summary.table());
    println!(
        "wrote {}/episodes.csv, summary.json, eval.png",
        args.out_dir.display()
    );
    Ok(())
}

/// The NN policy with a trained checkpoint under each of `controllers`, every episode of
/// every controller in one lockstep run, with a progress bar; one list of records per
/// controller. Says which model it runs, and where its time went, on stderr.
pub fn eval_nn_controllers(
    dir: &Path,
    controllers: &[ValueMapConfig],
    scenario: &gridnav_env::Scenario,
    seeds: &[u64],
    device: &Device,
) -> Result<Vec<Vec<EpisodeRecord>>> {
    let episodes = seeds.len() * controllers.len();
    // Episodes finish at very different steps, so the bar counts finished episodes (its ETA
    // extrapolates their rate) and the message gives the lockstep step and the episodes left.
    let bar = ProgressBar::new(episodes as u64).with_style(
        ProgressStyle::with_template(
            "nn [{bar:40}] {pos}/{len} episodes done, {msg}, {elapsed} elapsed, ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let mut step = 0usize;
    let runs = gridnav_trainer::run_nn(dir, controllers, scenario, seeds, device, |live| {
        step += 1;
        bar.set_position((episodes - live) as u64);
        bar.set_message(format!("step {step}, {live} running"));
    })?;
    bar.finish_and_clear();
    eprintln!("{}", runs.describe(dir, controllers));
    Ok(runs.records)
}
