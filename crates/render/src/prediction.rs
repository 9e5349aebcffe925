//! The picture of one prediction (paper Figs. 10-11): a training sample's input layers, the
//! teacher's destination map `D'`, the U-Net's prediction and their difference on the mask.

use crate::draw::{self, Panel, Result};
use gridnav_env::Pos;
use plotters::prelude::*;
use std::path::Path;

/// What [`prediction_picture`] draws; every map is `rows x cols`, row-major.
#[derive(Clone, Copy, Debug)]
pub struct PredictionView<'a> {
    /// The line on top (the moment, the checkpoint, the loss).
    pub title: &'a str,
    /// The map's rows.
    pub rows: usize,
    /// The map's columns.
    pub cols: usize,
    /// The input layers, each with its name, drawn small in grey (scaled by their largest
    /// value), three to a row.
    pub inputs: &'a [(&'a str, &'a [f32])],
    /// The large panels, each with its title, in viridis over [0, 1]: `D'`, the prediction,
    /// their difference.
    pub maps: &'a [(&'a str, &'a [f32])],
    /// The agent, marked on the large panels.
    pub agent: Pos,
}

/// Draws `view` into the PNG `file`, written whole or not at all.
pub fn prediction_picture(file: &Path, view: &PredictionView<'_>) -> Result<()> {
    gridnav_files::write_via_temp(file, |tmp| draw_prediction_picture(tmp, view))
}

fn draw_prediction_picture(file: &Path, view: &PredictionView<'_>) -> Result<()> {
    let (rows, cols) = (view.rows, view.cols);
    draw::init_fonts();
    let cell = (256 / cols.max(rows)).max(2) as i32;
    let small = (cell / 2).max(1);
    // Tall enough for the large panels and for every row of three input layers (seven
    // layers take three rows).
    let input_rows = view.inputs.len().div_ceil(3) as i32;
    let (w, h) = (
        view.maps.len() as i32 * (cell * cols as i32 + 20) + 3 * (small * cols as i32 + 12) + 40,
        (cell * rows as i32 + 110).max(50 + input_rows * (small * rows as i32 + 28) + 10),
    );
    let area = BitMapBackend::new(file, (w as u32, h as u32)).into_drawing_area();
    area.fill(&WHITE).map_err(draw::de)?;
    draw::label(&area, view.title, (16, 8), 15, Pos::new(0, 0))?;
    for (k, (name, layer)) in view.inputs.iter().enumerate() {
        let top = layer.iter().copied().fold(1e-12f32, f32::max);
        let p = Panel {
            x: 16 + (k % 3) as i32 * (small * cols as i32 + 12),
            y: 50 + (k / 3) as i32 * (small * rows as i32 + 28),
            cell: small,
            rows,
            cols,
        };
        p.cells(&area, |i| draw::grey(layer[i].max(0.0) / top))?;
        p.title(&area, name, 12)?;
    }
    let x0 = 16 + 3 * (small * cols as i32 + 12) + 20;
    for (k, (title, values)) in view.maps.iter().enumerate() {
        let p = Panel {
            x: x0 + k as i32 * (cell * cols as i32 + 20),
            y: 50,
            cell,
            rows,
            cols,
        };
        p.cells(&area, |i| draw::viridis(values[i]))?;
        p.title(&area, title, 13)?;
        p.agent(&area, view.agent)?;
    }
    area.present().map_err(draw::de)?;
    Ok(())
}
