//! Small geometric and statistical helpers that several parts of the library share.

use glam::Vec3;

/// The closest point to `p` on segment `a`-`b` (`a` when the segment has no length).
#[inline]
pub fn closest_on_segment(p: Vec3, a: Vec3, b: Vec3) -> Vec3 {
    let d = b - a;
    let l2 = d.length_squared();
    let t = if l2 > 0.0 { ((p - a).dot(d) / l2).clamp(0.0, 1.0) } else { 0.0 };
    a + d * t
}

/// The `q` quantile of `values` by nearest rank (the value of rank `round((n - 1) q)`), which
/// reorders them; `None` when there are none. NaNs sort last.
pub fn quantile(values: &mut [f32], q: f32) -> Option<f32> {
    if values.is_empty() {
        return None;
    }
    let k = (((values.len() - 1) as f32 * q).round() as usize).min(values.len() - 1);
    let (_, v, _) = values.select_nth_unstable_by(k, f32::total_cmp);
    Some(*v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_by_nearest_rank() {
        let mut v = [5.0, 1.0, 4.0, 2.0, 3.0];
        assert_eq!(quantile(&mut v, 0.0), Some(1.0));
        assert_eq!(quantile(&mut v, 0.5), Some(3.0));
        assert_eq!(quantile(&mut v, 0.95), Some(5.0));
        assert_eq!(quantile(&mut v, 1.0), Some(5.0));
        assert_eq!(quantile(&mut [], 0.5), None);
    }

    #[test]
    fn the_closest_point_is_clamped_to_the_segment() {
        let (a, b) = (Vec3::ZERO, Vec3::X);
        assert_eq!(closest_on_segment(Vec3::new(0.5, 1.0, 0.0), a, b), Vec3::new(0.5, 0.0, 0.0));
        assert_eq!(closest_on_segment(Vec3::new(-2.0, 0.0, 0.0), a, b), a);
        assert_eq!(closest_on_segment(Vec3::new(3.0, 1.0, 0.0), a, b), b);
        assert_eq!(closest_on_segment(Vec3::ONE, a, a), a);
    }
}
