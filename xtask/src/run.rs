//! `cargo xtask run`: one episode of one policy, with a picture of its path (paper Fig. 8)
//! and, optionally, an animation of the mental map (Figs. 4-7).

use crate::draw::{self, Panel};
use crate::util;
use anyhow::{Result, bail};
use gridnav_env::{Env, Pos};
use gridnav_policies::{
    EpisodeRecord, MentalMap, NnPolicy, Policy, PolicySpec, Runner, UNOBSERVED, ValueMapConfig,
};
use gridnav_trainer::UnetPredictor;
use gridnav_unet::burn::prelude::Device;
use plotters::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Arguments of `run`.
#[derive(clap::Args)]
pub struct Args {
    /// The policy, named as in `eval --policies`: greedy, weighted:THETA (> 0 exploitation,
    /// < 0 exploration), belief:THRESHOLD, oracle, nn (a trained U-Net, `--checkpoint`),
    /// nn-perfect (fed the teacher's own destination map); `nn` and `nn-perfect` take a
    /// controller after `@`. The older spelling `--policy weighted --theta THETA` still works.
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
    /// The U-Net checkpoint folder of `--policy nn`.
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

/// The policy of `--policy` (and, for the older spelling `--policy weighted`, `--theta`).
fn policy_spec(policy: &str, theta: Option<f32>) -> Result<PolicySpec> {
    if policy == "weighted" {
        let theta = theta.unwrap_or(1.0);
        if !theta.is_finite() {
            bail!("--theta must be a finite number");
        }
        return Ok(PolicySpec::Weighted(theta));
    }
    if theta.is_some() {
        bail!("--theta goes with `--policy weighted`; write the policy as `--policy weighted:THETA`");
    }
    policy.parse().map_err(anyhow::Error::msg)
}

#[derive(Serialize)]
struct RunJson<'a> {
    policy: String,
    seed: u64,
    steps: usize,
    terminated: bool,
    truncated: bool,
    oracle_steps: usize,
    path: Vec<[usize; 2]>,
    cleared: Vec<[usize; 2]>,
    #[serde(skip)]
    _record: &'a EpisodeRecord,
}

pub fn run(args: Args) -> Result<()> {
    if let Some(p) = &args.out {
        util::require_extension(p, &["png"])?;
    }
    if let Some(p) = &args.gif {
        util::require_extension(p, &["gif"])?;
    }
    let spec = policy_spec(&args.policy, args.theta)?;
    let spec = match spec {
        PolicySpec::Nn(c) => PolicySpec::Nn(Some(c.unwrap_or(args.controller))),
        PolicySpec::NnPerfect(c) => PolicySpec::NnPerfect(Some(c.unwrap_or(args.controller))),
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
        PolicySpec::NnPerfect(_) => "nn-perfect".to_string(),
        _ => spec.to_string(),
    };
    let make = || -> Result<Box<dyn Policy>> {
        if let PolicySpec::Nn(_) = spec {
            let Some(dir) = &args.checkpoint else {
                bail!("--policy nn needs --checkpoint DIR (a training run's checkpoint folder)");
            };
            let (predictor, _) = UnetPredictor::load(dir, &Device::flex())?;
            return Ok(Box::new(NnPolicy::with_config(predictor, controller)));
        }
        Ok(spec
            .build(controller)
            .expect("not the oracle, which has no policy"))
    };
    let record = match spec {
        PolicySpec::Oracle => runner.run_oracle(args.seed)?,
        _ => runner.run(make()?.as_mut(), args.seed)?,
    };
    if let Some(gif) = &args.gif {
        let every = if args.gif_every > 0 {
            args.gif_every
        } else {
            record.steps.div_ceil(200).max(1)
        };
        // Replay the same deterministic episode, drawing frames as it goes.
        util::ensure_parent(gif)?;
        let tmp = util::temp_path(gif);
        let mut frames = GifWriter::new(&tmp, runner.scenario().rows, runner.scenario().cols)?;
        let mut step = 0usize;
        let total = record.steps;
        let mut failure = None;
        let mut draw_frame = |env: &Env, map: &MentalMap, policy: &dyn Policy| {
            frames.path.push(env.agent());
            let last = env.is_done();
            if failure.is_none()
                && (step.is_multiple_of(every) || last)
                && let Err(e) = frames.frame(env, map, policy, &name, step, total)
            {
                failure = Some(e);
            }
            step += 1;
        };
        let mut policy = make()?;
        let replay = runner.run_observed(policy.as_mut(), args.seed, &mut draw_frame);
        drop(frames);
        if let Some(e) = failure.or(replay.err().map(anyhow::Error::from)) {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
        std::fs::rename(&tmp, gif)?;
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
    let rc = |p: &Pos| [p.row, p.col];
    if args.json {
        let j = RunJson {
            policy: name,
            seed: args.seed,
            steps: record.steps,
            terminated: record.terminated,
            truncated: record.truncated,
            oracle_steps: record.oracle_steps,
            path: record.path.iter().map(rc).collect(),
            cleared: record.cleared.iter().map(rc).collect(),
            _record: &record,
        };
        println!("{}", serde_json::to_string(&j)?);
    } else {
        println!(
            "{name} on {} seed {}: {} steps ({}), oracle {} steps (x{:.2}), {} targets cleared",
            runner.scenario().name,
            args.seed,
            record.steps,
            if record.terminated {
                "goal reached"
            } else {
                "truncated at max_steps"
            },
            record.oracle_steps,
            record.oracle_ratio(),
            record.cleared.len()
        );
    }
    Ok(())
}

/// Fig. 8: the path drawn over the true map, the start, the targets numbered in the order
/// they were cleared.
fn path_picture(out: &Path, env: &Env, record: &EpisodeRecord, name: &str) -> Result<()> {
    draw::init_fonts();
    let world = env.world().expect("an episode ran");
    let g = &world.grid;
    let cell = (640 / g.cols().max(g.rows())).max(3) as i32;
    let panel = Panel {
        x: 20,
        y: 50,
        cell,
        rows: g.rows(),
        cols: g.cols(),
    };
    let (w, h) = (panel.width() + 60, panel.height() + 80);
    util::with_atomic_path(out, |tmp| {
        let area = BitMapBackend::new(tmp, (w as u32, h as u32)).into_drawing_area();
        area.fill(&WHITE).map_err(draw::de)?;
        draw::label(
            &area,
            &format!(
                "{name} · {} seed {} · {} steps{} · oracle {}",
                env.scenario().name,
                record.seed,
                record.steps,
                if record.truncated { " (truncated)" } else { "" },
                record.oracle_steps
            ),
            (20, 14),
            18,
            Pos::new(0, 0),
        )?;
        panel.cells(&area, |i| draw::cell_colour(g.cells()[i]))?;
        panel.path(&area, &record.path, draw::PATH)?;
        for t in &world.targets {
            let colour = if t.is_true {
                draw::TRUE_TARGET
            } else {
                draw::TARGET
            };
            panel.target(&area, t.pos, colour)?;
        }
        for (k, p) in record.cleared.iter().enumerate() {
            let (x, y) = panel.centre(*p);
            draw::label(
                &area,
                &format!("{}", k + 1),
                (x + cell, y - cell),
                13,
                Pos::new(2, 0),
            )?;
        }
        panel.agent(&area, record.path[0])?;
        area.present().map_err(draw::de)?;
        Ok(())
    })
}

/// A per-cell colour function of one layer panel.
type Colouring<'m> = Box<dyn Fn(usize) -> RGBColor + 'm>;

/// Writes an animation frame by frame: the true map with the path so far beside the
/// mental-map layers `M_O`, `M_P`, `M_T`, `M_R`.
struct GifWriter<'a> {
    area: DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>,
    big: Panel,
    small: [Panel; 4],
    path: Vec<Pos>,
}

impl<'a> GifWriter<'a> {
    /// A writer encoding into `file` (the caller renames it into place when done).
    fn new(file: &'a Path, rows: usize, cols: usize) -> Result<Self> {
        draw::init_fonts();
        let big_cell = (320 / cols.max(rows)).max(2) as i32;
        let small_cell = (big_cell / 2).max(1);
        let big = Panel {
            x: 16,
            y: 44,
            cell: big_cell,
            rows,
            cols,
        };
        let sw = small_cell * cols as i32;
        let sh = small_cell * rows as i32;
        let x0 = big.x + big.width() + 24;
        // Trail of every position so far (pushed by the caller each step).
        let small = [0, 1, 2, 3].map(|k| Panel {
            x: x0 + (k % 2) * (sw + 14),
            y: big.y + (k / 2) * (sh + 26),
            cell: small_cell,
            rows,
            cols,
        });
        let width = (x0 + 2 * (sw + 14) + 8) as u32;
        let height = (big.y + big.height().max(2 * sh + 26) + 16) as u32;
        let area = BitMapBackend::gif(file, (width, height), 80)
            .map_err(draw::de)?
            .into_drawing_area();
        Ok(Self {
            area,
            big,
            small,
            path: Vec::new(),
        })
    }

    fn frame(
        &mut self,
        env: &Env,
        map: &MentalMap,
        policy: &dyn Policy,
        name: &str,
        step: usize,
        total: usize,
    ) -> Result<()> {
        let area = &self.area;
        area.fill(&WHITE).map_err(draw::de)?;
        let world = env.world().expect("an episode is running");
        let g = &world.grid;
        draw::label(
            area,
            &format!("{name} · step {step} of {total}"),
            (16, 10),
            16,
            Pos::new(0, 0),
        )?;
        let fov = env.field_of_view();
        let big = self.big;
        big.cells(area, |i| {
            let c = draw::cell_colour(g.cells()[i]);
            if fov.is_visible(i) { c } else { draw::dim(c) }
        })?;
        big.title(area, "True map (dim: out of sight now)", 12)?;
        big.path(area, &self.path, draw::PATH)?;
        for t in env.targets().iter().filter(|t| !t.cleared) {
            big.target(
                area,
                t.pos,
                if t.is_true {
                    draw::TRUE_TARGET
                } else {
                    draw::TARGET
                },
            )?;
        }
        big.agent(area, env.agent())?;
        let max_path = map.path().iter().copied().fold(1.0f32, f32::max);
        let max_targets = map.targets().iter().copied().fold(1.0f32, f32::max);
        let inspected = policy.inspect();
        let mut layers: Vec<(&str, Colouring)> = vec![
            (
                "M_O occupancy",
                Box::new(|i| {
                    let v = map.occupancy()[i];
                    if v == UNOBSERVED {
                        draw::UNSEEN
                    } else {
                        draw::grey(v)
                    }
                }),
            ),
            (
                "M_P path history",
                Box::new(move |i| draw::viridis((map.path()[i].max(0.0) / max_path).sqrt())),
            ),
            (
                "M_T target history",
                Box::new(move |i| draw::viridis(map.targets()[i] / max_targets)),
            ),
            ("M_R time since seen", Box::new(|i| draw::grey(map.recency()[i]))),
        ];
        // A policy with layers of its own (the NN policy's prediction and value map, Figs. 12
        // and 15) shows them in place of M_T and M_R.
        let inspected = inspected.into_iter().filter(|(_, v)| v.len() == map.len());
        for (k, (title, values)) in inspected.take(2).enumerate() {
            let top = values.iter().copied().fold(1e-12f32, f32::max);
            layers[2 + k] = (title, Box::new(move |i| draw::viridis(values[i] / top)));
        }
        for (panel, (title, colour)) in self.small.iter().zip(layers) {
            panel.cells(area, colour)?;
            panel.title(area, title, 12)?;
        }
        area.present().map_err(draw::de)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `--policy` takes `eval`'s names; the older `--policy weighted --theta T` is the same
    /// policy, and `--theta` beside any other name is an error, not ignored.
    #[test]
    fn run_takes_evals_policy_names_and_the_old_spelling() {
        assert_eq!(
            policy_spec("weighted:0.5", None).unwrap(),
            PolicySpec::Weighted(0.5)
        );
        assert_eq!(
            policy_spec("weighted", Some(0.5)).unwrap(),
            PolicySpec::Weighted(0.5)
        );
        assert_eq!(policy_spec("weighted", None).unwrap(), PolicySpec::Weighted(1.0));
        assert_eq!(policy_spec("belief:0.1", None).unwrap(), PolicySpec::Belief(0.1));
        assert_eq!(
            policy_spec("nn-perfect", None).unwrap(),
            PolicySpec::NnPerfect(None)
        );
        assert!(policy_spec("weighted:1", Some(1.0)).is_err());
        assert!(policy_spec("greedy", Some(1.0)).is_err());
        assert!(policy_spec("weighted", Some(f32::NAN)).is_err());
        assert!(policy_spec("wieghted:1", None).is_err());
    }
}
