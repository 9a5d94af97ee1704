#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

pub mod arm;
mod block;
pub mod build;
pub mod completion;
pub mod error;
pub mod format;
pub mod grid;
pub mod inspect;
pub mod map;
pub mod provider;
mod tail_index;

pub use arm::{
    Arm, ArmDescription, ArmJoint, ArmJointKind, ArmsFile, LifterSpec, MAX_STATE, TrunkSpec, VirtualBaseJoints,
    WristSlot,
};
pub use build::{BuildOptions, BuildProgress, BuildReport, BuildStage, MapBuilder};
pub use completion::{Completion, CompletionKind};
pub use error::{ArmError, BuildError, MapError, Section};
pub use grid::{CentreKinematics, JointGrid, JointSpec, MAX_ARM_JOINTS, MAX_SAMPLES};
pub use inspect::{ArmProposal, ArmReport, InspectError, RobotReport, WristSearch, inspect};
pub use map::{Candidate, CellInfo, QueryWorkspace, ReachabilityMap};
pub use provider::{ArmInitialGuessProvider, ArmStates, ProviderWorkspace, SampleView};
/// The thread-pool crate the builder runs on: build in a pool of your own with
/// `rayon::ThreadPoolBuilder::new().num_threads(n).build()?.install(|| builder.build(..))`.
pub use rayon;
