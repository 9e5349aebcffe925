//! Seeded random streams. Every random draw of an episode comes from one of these, built
//! from the episode seed; there is no global or thread RNG anywhere in gridnav.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The RNG type of an episode.
pub type EpisodeRng = ChaCha8Rng;

/// Independent streams derived from one episode seed, so that, for example, a policy's
/// draws never shift the environment's detection draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// Map generation, placement and detection.
    Environment = 0,
    /// Draws made by a policy (the value map's destination sampling).
    Policy = 1,
    /// Draws that turn training samples (the label stream's symmetry augmentation).
    Augmentation = 2,
}

/// The RNG of `stream` for the episode with this seed.
pub fn episode_rng(seed: u64, stream: Stream) -> EpisodeRng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream as u64);
    rng
}
