//! Automatic skin weights for rigs declared in a scene file: each vertex is weighted by its
//! distance to each bone segment (joint i to joint i+1), w ∝ 1 / d^falloff, the nearest four
//! kept and normalised. `falloff = 0` binds each vertex rigidly to its nearest bone (a robot
//! arm of rigid parts).

use glam::Vec3;

use super::skin::Influences;

fn segment_distance(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + ab * t)).length()
}

/// Influences on bones `0..segments.len()` (bone i is driven by joint i).
pub fn from_segments(positions: &[Vec3], segments: &[(Vec3, Vec3)], falloff: f32) -> Influences {
    let scale = segments.iter().map(|(a, b)| (*b - *a).length()).fold(0.0f32, f32::max).max(1e-6);
    let eps = 1e-4 * scale;
    let mut joints = Vec::with_capacity(positions.len() * 4);
    let mut weights = Vec::with_capacity(positions.len() * 4);
    let mut d: Vec<(f32, u16)> = Vec::with_capacity(segments.len());
    for &p in positions {
        d.clear();
        d.extend(segments.iter().enumerate().map(|(i, (a, b))| (segment_distance(p, *a, *b), i as u16)));
        d.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        let mut w = [0.0f32; 4];
        let mut j = [0u16; 4];
        if falloff <= 0.0 {
            (w[0], j[0]) = (1.0, d[0].1);
        } else {
            for (k, &(dist, i)) in d.iter().take(4).enumerate() {
                j[k] = i;
                w[k] = 1.0 / (dist + eps).powf(falloff);
            }
            let s: f32 = w.iter().sum();
            w.iter_mut().for_each(|x| *x /= s);
        }
        joints.extend_from_slice(&j);
        weights.extend_from_slice(&w);
    }
    Influences { per_vertex: 4, joints, weights }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_follow_the_nearest_bone_and_sum_to_one() {
        let segs = [(Vec3::ZERO, Vec3::X), (Vec3::X, Vec3::X * 2.0)];
        let inf =
            from_segments(&[Vec3::new(0.2, 0.1, 0.0), Vec3::new(1.0, 0.1, 0.0), Vec3::new(1.9, 0.0, 0.1)], &segs, 4.0);
        for v in 0..3 {
            let s: f32 = inf.weights[v * 4..v * 4 + 4].iter().sum();
            assert!((s - 1.0).abs() < 1e-6);
        }
        assert_eq!(inf.joints[0], 0);
        assert!(inf.weights[0] > 0.99);
        assert_eq!(inf.joints[8], 1);
        // At the joint both bones are equally near: an even split.
        assert!((inf.weights[4] - 0.5).abs() < 1e-3);
        let rigid = from_segments(&[Vec3::new(1.2, 0.0, 0.0)], &segs, 0.0);
        assert_eq!((rigid.joints[0], rigid.weights[0]), (1, 1.0));
    }
}
