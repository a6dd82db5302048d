//! URDF: loading a serial chain (revolute, continuous, prismatic and fixed joints) into the
//! model's general form, and writing a model as URDF.
//!
//! URDF joints are not DH: a joint has an origin (xyz, rpy) in its parent link and an axis in
//! its child link. The model wants every joint to move about / along its own frame's z axis, so
//! each movable joint i gets the frame F_i = L_i·A_i, where L_i is the URDF child link frame and
//! A_i a constant rotation with A_i·ẑ = axis_i. Then F_i = F_{i−1}·(A_{i−1}ᵀ·O_i·A_i)·Motion(q),
//! so the fixed transform of joint i is A_{i−1}ᵀ·O_i·A_i (with the origins of fixed joints in
//! between folded in), and link inertias are re-expressed in F_i. Links rigidly attached by fixed
//! joints are merged into the moving link they hang on; those after the last movable joint's
//! child (the flange) are the tool.
//!
//! Optional railmill extension (ignored by other URDF tools): a top-level element
//! `<railmill home="q1 … qN" gravity="gx gy gz" qdd_max="a1 … aN"/>`. Without it: home = the
//! middle of each joint's range (0 for continuous joints), gravity (0, 0, −9.81), and
//! qdd_max = 10 × the velocity limit (URDF has no acceleration limit).
//!
//! The module reads the document as written ([`read`]), builds the model's joints and tool
//! from the chain ([`chain`]) and writes a model back out ([`write`]).

mod chain;
mod read;
mod write;

use crate::error::RobotError;
use crate::model::{ModelParts, RobotModel};
use read::{err, parse_doc};

/// The URDF chain from link `base` to link `tip` as model parts.
pub fn urdf_to_parts(
    text: &str,
    base: &str,
    tip: &str,
    origin: &str,
) -> Result<ModelParts, RobotError> {
    let doc = parse_doc(text, origin)?;
    chain::build(&doc, base, tip, origin)
}

pub(crate) fn parse(
    text: &str,
    base: &str,
    tip: &str,
    origin: &str,
) -> Result<ModelParts, RobotError> {
    urdf_to_parts(text, base, tip, origin)
}

/// Load a URDF choosing the chain automatically: from the root link (the one that is no joint's
/// child) to the link `tool_tip`, else `tool`, else the single leaf link.
pub(crate) fn from_urdf_auto<const N: usize>(
    text: &str,
    origin: &str,
) -> Result<RobotModel<N>, RobotError> {
    let doc = parse_doc(text, origin)?;
    let children: std::collections::HashSet<&str> =
        doc.joints.iter().map(|j| j.child.as_str()).collect();
    let parents: std::collections::HashSet<&str> =
        doc.joints.iter().map(|j| j.parent.as_str()).collect();
    let roots: Vec<&str> = doc
        .link_order
        .iter()
        .map(String::as_str)
        .filter(|l| !children.contains(l))
        .collect();
    let [root] = roots.as_slice() else {
        return Err(err(
            origin,
            format!("expected one root link, found {}: {roots:?}", roots.len()),
        ));
    };
    let tip = if doc.links.contains_key("tool_tip") {
        "tool_tip".to_string()
    } else if doc.links.contains_key("tool") {
        "tool".to_string()
    } else {
        let leaves: Vec<&str> = doc
            .link_order
            .iter()
            .map(String::as_str)
            .filter(|l| !parents.contains(l))
            .collect();
        match leaves.as_slice() {
            [one] => one.to_string(),
            _ => {
                return Err(err(
                    origin,
                    format!(
                        "cannot tell the tip link among the leaves {leaves:?}; name it `tool_tip`"
                    ),
                ));
            }
        }
    };
    RobotModel::from_parts(chain::build(&doc, root, &tip, origin)?)
}
