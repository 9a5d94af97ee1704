//! How a map sample becomes a full arm state: the **arm completion**. The map samples some of an
//! arm's joints and indexes each sample by a point of the arm (the wrist centre); a completion
//! solves the remaining joints for a hand pose. The map build, the provider and the goodness
//! bound reach it only through [`Completion`], so another kind of arm (one without a spherical
//! wrist) is a new member here, not an edit of three layers.

use ikseed_kinematics::SphericalWrist;
use ikseed_kinematics::glam::DVec3;
use serde::{Deserialize, Serialize};

/// The completion an arms file asks for (`completion = "..."` in an `[[arm]]` table).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum CompletionKind {
    /// Three free wrist joints whose axes meet in a point, solved analytically (the paper's).
    #[default]
    SphericalWrist,
}

impl CompletionKind {
    /// True for the default kind (an arms file may leave it out).
    pub fn is_default(&self) -> bool {
        *self == CompletionKind::default()
    }

    /// Its name in arms files.
    pub fn name(&self) -> &'static str {
        match self {
            CompletionKind::SphericalWrist => "spherical-wrist",
        }
    }
}

/// An arm's completion, resolved against the model.
#[derive(Clone, Debug)]
#[non_exhaustive]
pub enum Completion {
    /// A spherical wrist: both branches of its analytic solution, inside the joint limits.
    SphericalWrist(SphericalWrist),
}

impl Completion {
    /// The kind.
    pub fn kind(&self) -> CompletionKind {
        match self {
            Completion::SphericalWrist(_) => CompletionKind::SphericalWrist,
        }
    }

    /// The point the map indexes samples by, in the lower-arm link's frame (the wrist centre).
    pub fn center_in_lower_arm(&self) -> DVec3 {
        match self {
            Completion::SphericalWrist(w) => w.center_in_lower_arm(),
        }
    }

    /// The same point in the hand link's frame: where a hand pose puts it.
    pub fn center_in_hand(&self) -> DVec3 {
        match self {
            Completion::SphericalWrist(w) => w.center_in_hand(),
        }
    }

    /// The spherical wrist, when the completion is one.
    pub fn spherical_wrist(&self) -> Option<&SphericalWrist> {
        match self {
            Completion::SphericalWrist(w) => Some(w),
        }
    }
}
