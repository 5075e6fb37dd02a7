//! What the kinematics test files share: the bundled robot files and random
//! joint positions within the limits.

use std::path::PathBuf;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use recell_kin::Chain;

/// A file of the crate's `data/` folder (the bundled URDF files).
pub fn data_file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data").join(name)
}

/// Joint positions drawn uniformly within each free joint's limits, clipped
/// to ±3 rad.
pub fn random_q(chain: &Chain, rng: &mut ChaCha8Rng) -> Vec<f64> {
    chain
        .free_limits()
        .map(|l| {
            let (lo, hi) = (l.lower.max(-3.0), l.upper.min(3.0));
            rng.random_range(lo..hi)
        })
        .collect()
}
