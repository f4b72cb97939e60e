//! What a placed body's node carries in a written scene: its body model, pose, parameters, its
//! main joints in world metres and its pose category and, where known, the energy's terms and
//! the check's figures (placement's own figures, so they are put together here and the writers
//! only store them).

use super::energy::Terms;
use super::populate::Check;
use super::posture::{Category, Joints};
use crate::body::{Body, BodyParams};
use crate::meshes::KIND_BODY;

/// The `extras.posa` of a body node: its kind, body model, pose and parameters (what a
/// re-import or another tool needs to pose it again), its main joints (`joints`: pelvis, head,
/// hands, feet in world metres, and the level direction it faces) and pose category, so that a
/// script can check a placement without the body model, and, where known, its energy and check.
pub fn body_extras(
    body: &dyn Body,
    pose: &str,
    params: &BodyParams,
    terms: Option<&Terms>,
    check: Option<&Check>,
) -> serde_json::Value {
    let mut v = serde_json::json!({
        "kind": KIND_BODY,
        "body": body.name(),
        "pose": pose,
        "params": params,
    });
    if let Ok(posed) = body.pose(params) {
        v["joints"] = serde_json::json!(Joints::of(&posed));
        v["category"] = serde_json::json!(Category::of(&posed));
    }
    if let Some(t) = terms {
        v["energy"] = serde_json::json!({
            "total": t.total(),
            "contact": t.contact,
            "penetration": t.penetration,
            "bodies": t.bodies,
            "semantic": t.semantic,
        });
    }
    if let Some(c) = check {
        v["check"] = serde_json::json!(c);
    }
    v
}
