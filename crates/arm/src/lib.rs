//! # barkeep-arm
//!
//! A PA-10-class 7-DoF arm with a simple hand, for the pouring scene: the robot description is
//! a URDF in the repository (`urdf/pa10.urdf`, the PA-10-7C's published link lengths, joint
//! ranges and rated speeds; see the file for the source), read with [`urdf_rs`], and the
//! kinematics are our own on [`nalgebra`]:
//!
//! - [`chain`]: the serial chain from the URDF, forward kinematics and the geometric Jacobian;
//! - [`ik`]: damped-least-squares inverse kinematics whose null-space motion keeps the joints
//!   away from their limits;
//! - [`timing`]: time scaling of a joint path under velocity and acceleration limits;
//! - [`servo`]: the joints' tracking of their reference (a second-order servo, or ideal).
//!
//! The coupling to the particle scene (the grasp, the placement of the arm, the tracking error
//! of each pour) is in `barkeep-pour-sim`'s `robot` module.
//!
//! ```
//! use barkeep_arm::chain::Chain;
//! use nalgebra::DVector;
//!
//! let arm = Chain::pa10()?;
//! assert_eq!(arm.dof(), 7);
//! // at zero the arm stands straight up: the hand's tool frame is 1.417 m above the base
//! let tool = arm.forward(&DVector::zeros(7));
//! assert!((tool.translation.z - 1.417).abs() < 1e-12);
//! # Ok::<(), barkeep_arm::ArmError>(())
//! ```
#![warn(missing_docs)]

pub mod chain;
pub mod error;
pub mod ik;
pub mod servo;
pub mod timing;

pub use error::{ArmError, Result};
