//! Typed errors of the robot crate.
use thiserror::Error;

/// Everything that can go wrong building or using a robot model.
#[derive(Debug, Error)]
pub enum RobotError {
    /// A file could not be read.
    #[error("{origin}: cannot read file: {source}")]
    Io {
        origin: String,
        #[source]
        source: std::io::Error,
    },
    /// The TOML text does not parse or has unknown keys / wrong types.
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    /// A value outside its allowed range (railmill-core's one configuration error).
    #[error(transparent)]
    Spec(#[from] railmill_core::SpecError),
    /// The model has a different number of movable joints than the type asks for.
    #[error("{origin}: the model has {found} movable joints, expected {expected}")]
    JointCount {
        origin: String,
        expected: usize,
        found: usize,
    },
    /// A URDF problem (missing link, not a serial chain, unsupported joint type, ...).
    #[error("{origin}: URDF: {message}")]
    Urdf { origin: String, message: String },
    /// A preset name that does not exist.
    #[error("unknown robot preset `{name}` (known: {known})")]
    UnknownPreset { name: String, known: String },
    /// Inverse kinematics did not converge.
    #[error(
        "inverse kinematics did not converge in {iterations} iterations (position error {pos_err:.3e} m, orientation error {rot_err:.3e} rad)"
    )]
    IkNoConvergence {
        iterations: usize,
        pos_err: f64,
        rot_err: f64,
    },
    /// A numeric input is not finite or out of the joint limits.
    #[error("invalid input: {0}")]
    Input(String),
}
