//! The world frame (glTF: right-handed, +Y up, metres) and the conversions into it.
//!
//! Conversions happen once, where data enters the program. Bodies face +Z at rest, left is +X.

use glam::{Mat3, Vec3};

/// The world's up axis.
pub const UP: Vec3 = Vec3::Y;
/// The direction a body faces at rest.
pub const FORWARD: Vec3 = Vec3::Z;
/// A body's left at rest.
pub const LEFT: Vec3 = Vec3::X;

/// The rotation that takes a +Z-up frame (Blender, PROX, the MakeHuman/anny data, which faces -Y)
/// into the world frame: `(x, y, z) -> (x, z, -y)`, a rotation of -90 degrees about X. A z-up body
/// facing -Y ends up facing +Z with its left still at +X.
pub fn world_from_z_up() -> Mat3 {
    Mat3::from_cols(Vec3::X, -Vec3::Z, Vec3::Y)
}

/// Converts one point or direction from a +Z-up frame into the world frame.
#[inline]
pub fn z_up_to_world(p: Vec3) -> Vec3 {
    Vec3::new(p.x, p.z, -p.y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn z_up_conversion_is_a_proper_rotation_that_matches_the_point_form() {
        let r = world_from_z_up();
        assert!((r.determinant() - 1.0).abs() < 1e-6);
        let p = Vec3::new(0.3, -0.7, 1.1);
        assert!((r * p - z_up_to_world(p)).length() < 1e-6);
        // z-up, facing -Y  ->  y-up, facing +Z
        assert!((z_up_to_world(Vec3::Z) - UP).length() < 1e-6);
        assert!((z_up_to_world(-Vec3::Y) - FORWARD).length() < 1e-6);
        assert!((z_up_to_world(Vec3::X) - LEFT).length() < 1e-6);
    }
}
