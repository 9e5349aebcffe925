//! # gridnav-render
//!
//! Pictures of gridnav's world, shared by the command line and the Python package: grid
//! panels in the paper's colours ([`draw`]), the charts of results ([`charts`]), one
//! episode's path picture and animation ([`episode`]), a prediction against its label
//! ([`prediction`]), the world as text ([`text`]) and the scene of `cargo xtask render` and of
//! `GridNavEnv.render()` ([`scene`]): the true map, the agent's observation and the six
//! binary observation layers of the current step (paper Figs. 1-2). Every picture file is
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
pub mod draw;
pub mod episode;
pub mod prediction;
pub mod scene;
pub mod text;

pub use scene::{RgbImage, draw_scene, save_scene, scene_rgb, scene_size};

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
