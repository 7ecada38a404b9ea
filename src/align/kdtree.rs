//! Nearest neighbours over 3D points with kiddo's `ImmutableKdTree` (built once, queried
//! many times). kiddo is used rather than our own tree: it is SIMD-tuned and well kept;
//! `bake bench align` reports its build time and query rate.

use std::num::NonZero;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

pub struct KdTree {
    tree: ImmutableKdTree<f64, 3>,
}

impl KdTree {
    pub fn build(points: &[[f64; 3]]) -> Result<KdTree, super::icp::IcpError> {
        let tree =
            ImmutableKdTree::new_from_slice(points).map_err(|e| super::icp::IcpError::KdTree(format!("{e:?}")))?;
        Ok(KdTree { tree })
    }

    /// (index, squared distance) of the nearest point.
    #[inline]
    pub fn nearest(&self, p: &[f64; 3]) -> (usize, f64) {
        let n = self.tree.query(p).nearest_one::<SquaredEuclidean<f64>>().execute();
        (n.item as usize, n.distance)
    }

    /// Nearest neighbours of many points, in parallel on the current rayon pool.
    pub fn nearest_all(&self, queries: &[[f64; 3]]) -> Vec<(usize, f64)> {
        queries.par_iter().map(|q| self.nearest(q)).collect()
    }

    /// Indices of the k nearest points (sorted by distance).
    pub fn nearest_k(&self, p: &[f64; 3], k: usize) -> Vec<usize> {
        let Some(k) = NonZero::new(k) else { return Vec::new() };
        self.tree
            .query(p)
            .nearest_n::<SquaredEuclidean<f64>>(k)
            .execute()
            .into_iter()
            .map(|r| r.item as usize)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_matches_brute_force() {
        let pts: Vec<[f64; 3]> = (0..500)
            .map(|i| {
                let h = crate::render::sampler::hash(&[i]);
                [(h & 0xffff) as f64, ((h >> 16) & 0xffff) as f64, ((h >> 32) & 0xffff) as f64]
            })
            .collect();
        let tree = KdTree::build(&pts).unwrap();
        let q = [30000.0, 20000.0, 10000.0];
        let d2 = |p: &[f64; 3]| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
        let brute = (0..pts.len()).min_by(|&a, &b| d2(&pts[a]).total_cmp(&d2(&pts[b]))).unwrap();
        let (i, d) = tree.nearest(&q);
        assert_eq!(i, brute);
        assert_eq!(d, d2(&pts[brute]));
        assert_eq!(tree.nearest_k(&q, 3)[0], brute);
    }
}
