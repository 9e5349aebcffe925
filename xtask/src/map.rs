//! `cargo xtask map`: one generated map as text or JSON.

use crate::util;
use anyhow::Result;
use gridnav_env::Pos;
use serde::Serialize;

/// Arguments of `map`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    moment: util::MapMoment,
    /// Print one JSON object instead of a drawing.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct MapJson {
    rows: usize,
    cols: usize,
    cells: Vec<String>,
    agent: [usize; 2],
    targets: Vec<[usize; 2]>,
    true_target: Option<[usize; 2]>,
    visible: Vec<String>,
}

fn rc(p: Pos) -> [usize; 2] {
    [p.row, p.col]
}

pub fn run(args: Args) -> Result<()> {
    let env = args.moment.env()?;
    let world = env.world().expect("reset succeeded");
    let grid = &world.grid;
    let fov = env.field_of_view();
    let visible: Vec<String> = (0..grid.rows())
        .map(|r| {
            (0..grid.cols())
                .map(|c| {
                    if fov.is_visible(r * grid.cols() + c) {
                        '1'
                    } else {
                        '0'
                    }
                })
                .collect()
        })
        .collect();
    if args.json {
        let out = MapJson {
            rows: grid.rows(),
            cols: grid.cols(),
            cells: grid.to_rows(),
            agent: rc(env.agent()),
            targets: world.targets.iter().map(|t| rc(t.pos)).collect(),
            true_target: world.true_target().map(rc),
            visible,
        };
        println!("{}", serde_json::to_string(&out)?);
        return Ok(());
    }
    println!(
        "scenario {} seed {}: {}x{}, {} free cells, agent {}, {} targets{}",
        env.scenario().name,
        args.moment.seed,
        grid.rows(),
        grid.cols(),
        grid.free_count(),
        env.agent(),
        world.targets.len(),
        world
            .true_target()
            .map(|t| format!(", true target {t}"))
            .unwrap_or_default()
    );
    println!("{}", gridnav_render::text::LEGEND);
    print!("{}", gridnav_render::text::text_scene(&env).unwrap_or_default());
    Ok(())
}
