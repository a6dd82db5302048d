//! railmill-robot: the 7-DOF linear-axis + six-axis robot of the paper (Section 3, Eqs. 1–9,
//! Table 1): model (modified DH or URDF), kinematics, dynamics, inverse kinematics and
//! redundancy resolution. Const-generic over the joint count; the model is immutable and every
//! algorithm writes into a preallocated [`RobotWorkspace`], so no call allocates.
//!
//! Conventions: SI units; the world is the rail frame (x along the rail, z up). Twists and
//! accelerations of the tool are `[linear; angular]`, world-aligned, at the tool point.

mod dynamics;
mod error;
mod ik;
mod kinematics;
mod lanes;
mod linalg;
mod localrot;
mod model;
mod redundancy;
pub mod simd;
pub mod sincos;
#[cfg(feature = "bench")]
pub mod timing;
mod toml_spec;
mod urdf;

pub use dynamics::{
    Wrench, crba, forward_dynamics, forward_dynamics_with_armature, gravity_torques, rnea,
};
pub use error::RobotError;
pub use ik::{IkOptions, inverse_kinematics};
pub use kinematics::{RobotWorkspace, forward_kinematics, jdot_qdot, tool_jacobian};
pub use model::{
    DhRow, Inertial, Joint, JointType, JointVec, ModelParts, PAPER_URDF, PRESETS, Robot7,
    RobotModel, Tool, rpy_matrix,
};
pub use redundancy::{RedundancyParams, RedundancyResolver, ResolverStatus};
pub use urdf::urdf_to_parts;

/// The 6×N Jacobian type.
pub type Matrix6xN<const N: usize> = nalgebra::SMatrix<f64, 6, N>;
