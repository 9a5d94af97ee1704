//! Shared helpers of the ikseed benchmarks: where the bundled data lives, and seeded random
//! configurations.

use std::path::PathBuf;

/// The workspace's `data/` folder.
pub fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join("data")
}
