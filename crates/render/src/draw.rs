//! Drawing helpers shared by the picture-making subcommands: grid panels, the agent and
//! target symbols, labels. Colours follow the paper's figures.

use crate::RenderError;
use gridnav_env::{Cell, Pos};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::Once;

/// WALL.
pub const WALL: RGBColor = RGBColor(0, 0, 0);
/// FREE without terrain.
pub const FREE: RGBColor = RGBColor(255, 255, 255);
/// MEADOW (tan).
pub const MEADOW: RGBColor = RGBColor(222, 196, 140);
/// FOREST (green).
pub const FOREST: RGBColor = RGBColor(46, 139, 60);
/// Unobserved cells.
pub const UNSEEN: RGBColor = RGBColor(150, 150, 150);
/// The agent.
pub const AGENT: RGBColor = RGBColor(220, 30, 30);
/// False alarms and sweep targets.
pub const TARGET: RGBColor = RGBColor(30, 80, 230);
/// The true target.
pub const TRUE_TARGET: RGBColor = RGBColor(255, 140, 0);
/// Path drawn over a map.
pub const PATH: RGBColor = RGBColor(220, 30, 30);

/// Ten distinct colours for the lines of a chart, one per series (Tableau 10, in order).
pub const SERIES: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Font family name registered for all labels.
pub const FONT: &str = "sans-serif";

static FONTS: Once = Once::new();

/// Registers the embedded DejaVu Sans font (once), so pictures need no system fonts.
pub fn init_fonts() {
    FONTS.call_once(|| {
        // The font is compiled in; failing to parse it would be a build defect.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
        let _ = plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold());
    });
}

/// The colour of a true-map cell.
pub fn cell_colour(cell: Cell) -> RGBColor {
    match cell {
        Cell::Wall => WALL,
        Cell::Free => FREE,
        Cell::Meadow => MEADOW,
        Cell::Forest => FOREST,
    }
}

/// The result of a drawing call.
pub type Result<T> = std::result::Result<T, RenderError>;

/// Converts a plotters error (whose types are generic over the backend) into a
/// [`RenderError`].
pub fn de<E: std::fmt::Debug>(e: E) -> RenderError {
    RenderError::Draw(format!("{e:?}"))
}

/// A square-celled panel placed on a drawing area: top-left corner and cell size in pixels.
#[derive(Clone, Copy, Debug)]
pub struct Panel {
    /// Left edge.
    pub x: i32,
    /// Top edge.
    pub y: i32,
    /// Cell side in pixels.
    pub cell: i32,
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
}

impl Panel {
    /// Pixel width.
    pub fn width(&self) -> i32 {
        self.cell * self.cols as i32
    }

    /// Pixel height.
    pub fn height(&self) -> i32 {
        self.cell * self.rows as i32
    }

    /// Pixel centre of a cell.
    pub fn centre(&self, p: Pos) -> (i32, i32) {
        (
            self.x + p.col as i32 * self.cell + self.cell / 2,
            self.y + p.row as i32 * self.cell + self.cell / 2,
        )
    }

    /// Fills every cell with `colour(index)`, row-major, and frames the panel.
    pub fn cells<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        colour: impl Fn(usize) -> RGBColor,
    ) -> Result<()> {
        for r in 0..self.rows {
            for c in 0..self.cols {
                let x0 = self.x + c as i32 * self.cell;
                let y0 = self.y + r as i32 * self.cell;
                let col = colour(r * self.cols + c);
                area.draw(&Rectangle::new(
                    [(x0, y0), (x0 + self.cell, y0 + self.cell)],
                    col.filled(),
                ))
                .map_err(de)?;
            }
        }
        area.draw(&Rectangle::new(
            [
                (self.x - 1, self.y - 1),
                (self.x + self.width(), self.y + self.height()),
            ],
            RGBColor(60, 60, 60).stroke_width(1),
        ))
        .map_err(de)
    }

    /// The agent: a red disc, enlarged for clarity as in the paper.
    pub fn agent<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, p: Pos) -> Result<()> {
        let r = (self.cell * 3 / 2).max(3);
        area.draw(&Circle::new(self.centre(p), r, AGENT.filled()))
            .map_err(de)?;
        area.draw(&Circle::new(self.centre(p), r, BLACK.stroke_width(1)))
            .map_err(de)
    }

    /// A target: a cross, enlarged; `colour` tells a true target from a false alarm.
    pub fn target<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        p: Pos,
        colour: RGBColor,
    ) -> Result<()> {
        let (x, y) = self.centre(p);
        let h = (self.cell * 3 / 2).max(3);
        let w = (self.cell / 2).max(2) as u32;
        for (a, b) in [((x - h, y - h), (x + h, y + h)), ((x - h, y + h), (x + h, y - h))] {
            area.draw(&PathElement::new(vec![a, b], WHITE.stroke_width(w + 2)))
                .map_err(de)?;
            area.draw(&PathElement::new(vec![a, b], colour.stroke_width(w)))
                .map_err(de)?;
        }
        Ok(())
    }

    /// A polyline through cell centres.
    pub fn path<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        cells: &[Pos],
        colour: RGBColor,
    ) -> Result<()> {
        let points: Vec<(i32, i32)> = cells.iter().map(|&p| self.centre(p)).collect();
        area.draw(&PathElement::new(
            points,
            colour.stroke_width((self.cell / 3).max(1) as u32),
        ))
        .map_err(de)
    }

    /// A title centred above the panel.
    pub fn title<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        text: &str,
        size: u32,
    ) -> Result<()> {
        label(
            area,
            text,
            (self.x + self.width() / 2, self.y - 4),
            size,
            Pos::new(2, 1),
        )
    }
}

/// Draws text; `anchor` is `(vertical, horizontal)` with 0 top/left, 1 centre, 2 bottom/right.
pub fn label<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    at: (i32, i32),
    size: u32,
    anchor: Pos,
) -> Result<()> {
    use plotters::style::text_anchor::{HPos, Pos as Anchor, VPos};
    let v = [VPos::Top, VPos::Center, VPos::Bottom][anchor.row.min(2)];
    let h = [HPos::Left, HPos::Center, HPos::Right][anchor.col.min(2)];
    let style = TextStyle::from((FONT, size).into_font())
        .color(&BLACK)
        .pos(Anchor::new(h, v));
    area.draw(&Text::new(text.to_owned(), at, style)).map_err(de)
}

/// A grey level for a value in `[0, 1]` (0 black, 1 white); non-finite values are drawn as
/// the unobserved grey's complement (a light blue) so that they stand out.
pub fn grey(v: f32) -> RGBColor {
    if !v.is_finite() {
        return RGBColor(170, 200, 255);
    }
    let g = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    RGBColor(g, g, g)
}

/// The viridis colour map, for continuous layers (destination and value maps).
pub fn viridis(v: f32) -> RGBColor {
    if !v.is_finite() {
        return UNSEEN;
    }
    let c = ViridisRGB::get_color_normalized(v.clamp(0.0, 1.0), 0.0, 1.0);
    RGBColor(c.0, c.1, c.2)
}

/// A colour halfway to the unobserved grey (cells out of sight in animations).
pub fn dim(c: RGBColor) -> RGBColor {
    let mix = |a: u8, b: u8| ((a as u16 + b as u16) / 2) as u8;
    RGBColor(mix(c.0, UNSEEN.0), mix(c.1, UNSEEN.1), mix(c.2, UNSEEN.2))
}
