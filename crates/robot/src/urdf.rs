//! URDF loading (placeholder until the parser lands).
use crate::error::RobotError;
use crate::model::ModelParts;

pub fn urdf_to_parts(
    _text: &str,
    _base: &str,
    _tip: &str,
    origin: &str,
) -> Result<ModelParts, RobotError> {
    Err(RobotError::Urdf {
        origin: origin.into(),
        message: "URDF loading is not built yet".into(),
    })
}
pub(crate) fn parse(
    text: &str,
    base: &str,
    tip: &str,
    origin: &str,
) -> Result<ModelParts, RobotError> {
    urdf_to_parts(text, base, tip, origin)
}
pub(crate) fn from_urdf_auto<const N: usize>(
    text: &str,
    origin: &str,
) -> Result<crate::RobotModel<N>, RobotError> {
    let p = urdf_to_parts(text, "", "", origin)?;
    crate::RobotModel::from_parts(p)
}
