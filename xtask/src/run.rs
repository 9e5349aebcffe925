//! `cargo xtask run`: one episode of one policy, with a picture of its path (paper Fig. 8)
//! and, optionally, an animation of the mental map (Figs. 4-7).

use crate::util;
use anyhow::{Result, bail};
use gridnav_env::Env;
use gridnav_policies::{EpisodeRecord, NnPolicy, Policy, PolicySpec, Runner, ValueMapConfig};
use gridnav_render::{FrameSchedule, PathView, animate_episode};
use gridnav_trainer::SHIPPED_CHECKPOINT;
use gridnav_trainer::UnetPredictor;
use gridnav_unet::burn::prelude::Device;
use std::path::{Path, PathBuf};

/// Arguments of `run`.
#[derive(clap::Args)]
pub struct Args {
    /// The policy, named as in `eval --policies`: greedy, weighted:THETA (> 0 exploitation,
    /// < 0 exploration), belief:THRESHOLD, bayes:COST, oracle, nn (a trained U-Net:
    /// the shipped model unless `--checkpoint` names another), nn-perfect (fed the teacher's own destination map), nn-perfect:TEACHER
    /// (fed that teacher's map); `nn` and `nn-perfect` take a controller after `@`. The older spelling `--policy weighted --theta THETA` still works.
    #[arg(long, default_value = "weighted:1")]
    policy: String,
    /// Theta of `--policy weighted` (the older spelling of `--policy weighted:THETA`).
    #[arg(long, allow_negative_numbers = true)]
    theta: Option<f32>,
    /// Built-in scenario (`detection`, `sweep`) or a .toml/.json scenario file.
    #[arg(long, default_value = "sweep")]
    scenario: String,
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The U-Net checkpoint folder of `--policy nn` (default: the shipped model,
    /// checkpoints/unet).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// The value-map controller of `nn` and `nn-perfect`: `paper` (SPEC 9) followed by
    /// `/key=value` overrides (see `eval --help`).
    #[arg(long, default_value_t = ValueMapConfig::default())]
    controller: ValueMapConfig,
    /// Write a PNG of the path over the true map.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write a GIF of the episode with the mental-map layers.
    #[arg(long)]
    gif: Option<PathBuf>,
    /// GIF: one frame every this many steps (0 = choose so the GIF has at most 200 frames).
    #[arg(long, default_value_t = 0)]
    gif_every: usize,
    /// Print `{"steps", "terminated", "truncated", "path", "cleared"}` as JSON.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<()> {
    if let Some(p) = &args.out {
        util::require_extension(p, &["png"])?;
    }
    if let Some(p) = &args.gif {
        util::require_extension(p, &["gif"])?;
    }
    let spec = PolicySpec::with_theta(&args.policy, args.theta).map_err(anyhow::Error::msg)?;
    let spec = match spec {
        PolicySpec::Nn(c) => PolicySpec::Nn(Some(c.unwrap_or(args.controller))),
        PolicySpec::NnPerfect(t, c) => PolicySpec::NnPerfect(t, Some(c.unwrap_or(args.controller))),
        other => other,
    };
    let controller = spec.controller(args.controller).unwrap_or(args.controller);
    if args.gif.is_some() && spec == PolicySpec::Oracle {
        bail!("--gif shows the agent's mental map; the oracle has none (use --out for its path)");
    }
    let scenario = util::scenario(&args.scenario)?;
    let mut runner = Runner::new(scenario)?;
    let name = match spec {
        PolicySpec::Nn(_) => "nn".to_string(),
        PolicySpec::NnPerfect(t, _) => PolicySpec::NnPerfect(t, None).to_string(),
        _ => spec.to_string(),
    };
    let no_model = || anyhow::anyhow!("--policy nn: no model in {SHIPPED_CHECKPOINT}; pass --checkpoint DIR");
    let checkpoint = match spec {
        PolicySpec::Nn(_) => Some(
            args.checkpoint
                .clone()
                .or_else(crate::eval::shipped_checkpoint)
                .ok_or_else(no_model)?,
        ),
        _ => None,
    };
    let make = |scenario: &gridnav_env::Scenario| -> Result<Box<dyn Policy>> {
        if let Some(dir) = &checkpoint {
            let (predictor, _) = UnetPredictor::load(dir, &Device::flex())?;
            return Ok(Box::new(NnPolicy::for_scenario(predictor, controller, scenario)?));
        }
        Ok(spec
            .build(controller, scenario)?
            .expect("not the oracle, which has no policy"))
    };
    let record = match spec {
        PolicySpec::Oracle => runner.run_oracle(args.seed)?,
        _ => {
            let mut policy = make(runner.scenario())?;
            runner.run(policy.as_mut(), args.seed)?
        }
    };
    if let Some(gif) = &args.gif {
        // Replay the same deterministic episode, drawing frames as it goes.
        let schedule = FrameSchedule {
            policy: &name,
            steps: record.steps,
            every: args.gif_every,
        };
        let mut policy = make(runner.scenario())?;
        animate_episode(&mut runner, policy.as_mut(), args.seed, schedule, gif)?;
        if !args.json {
            println!("wrote {}", gif.display());
        }
    }
    if let Some(out) = &args.out {
        path_picture(out, runner.env(), &record, &name)?;
        if !args.json {
            println!("wrote {}", out.display());
        }
    }
    if args.json {
        println!("{}", record.to_json(&name));
    } else {
        println!("{}", record.describe(&name, &runner.scenario().name));
    }
    Ok(())
}

/// Fig. 8 of the episode into the PNG `out`, written atomically.
fn path_picture(out: &Path, env: &Env, record: &EpisodeRecord, name: &str) -> Result<()> {
    let view = PathView {
        policy: name,
        seed: record.seed,
        steps: record.steps,
        truncated: record.truncated,
        oracle_steps: record.oracle_steps,
        path: &record.path,
        cleared: &record.cleared,
    };
    Ok(gridnav_render::path_picture(out, env, &view)?)
}
