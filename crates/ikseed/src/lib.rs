#![doc = include_str!("../README.md")]

/// Robot models, FK, Jacobians and analytic sub-solvers (`ikseed-kinematics`).
pub use ikseed_kinematics as kinematics;
