//! # gridnav-render
//!
//! Pictures of gridnav's world, shared by the command line and the Python package, drawn
//! in the paper's colours: the charts of results ([`charts`], the one namespace: a chart
//! per command), one episode's path picture and animation ([`path_picture`],
//! [`animate_episode`]), a prediction against its label ([`prediction_picture`]), the world
//! as text ([`text_scene`]) and the scene of `cargo xtask render` and of
//! `GridNavEnv.render()` ([`save_scene`], [`scene_rgb`]): the true map, the agent's
//! observation and the six binary observation layers of the current step (paper Figs. 1-2). Every picture file is
//! written whole or not at all ([`gridnav_files::write_via_temp`]).
//!
//! ```
//! use gridnav_env::{Env, Scenario};
//! let mut env = Env::new(Scenario::sweep()).unwrap();
//! env.reset(3).unwrap();
//! let picture = gridnav_render::scene_rgb(&env, 3).unwrap();
//! assert_eq!(picture.pixels.len(), 3 * (picture.width * picture.height) as usize);
//! ```

pub mod charts;
mod draw;
mod episode;
mod prediction;
mod scene;
mod text;

pub use episode::{FrameSchedule, PathView, animate_episode, path_picture};
pub use prediction::{PredictionView, prediction_picture};
pub use scene::{RgbImage, draw_scene, save_scene, scene_rgb, scene_size};
pub use text::{LEGEND, moment_line, text_scene};

/// Errors of drawing.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The drawing backend failed (an I/O error while encoding, or a bad font).
    #[error("drawing failed: {0}")]
    Draw(String),
    /// The environment has no episode to draw.
    #[error("the environment has no episode to draw: call reset first")]
    NoEpisode,
    /// A file or folder could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: std::path::PathBuf,
        /// What went wrong.
        source: std::io::Error,
    },
    /// The episode being drawn failed (`episode::animate_episode`).
    #[error(transparent)]
    Run(#[from] gridnav_policies::RunError),
}

impl From<gridnav_files::FileError> for RenderError {
    fn from(e: gridnav_files::FileError) -> Self {
        Self::Io {
            path: e.path,
            source: e.source,
        }
    }
}
