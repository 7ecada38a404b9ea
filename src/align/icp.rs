//! Iterative closest point (Besl and McKay 1992).
//!
//! Each iteration matches every source point to its nearest target point (kd-tree), drops
//! pairs farther than `max_distance` (and, when trimming, all but the closest `trim`
//! fraction: Chetverikov's trimmed ICP for partial overlap), estimates the rigid update in
//! closed form and applies it. Point-to-point: centroids, W = Σ (x_i - μx)(p_i - μp)ᵀ,
//! SVD W = U S Vᵀ, R = U diag(1, 1, det(U Vᵀ)) Vᵀ (the reflection case fixed),
//! t = μx - R μp. Point-to-plane: linearised least squares on ((R p + t - x) · n)² solved
//! as a 6x6 system. It stops, as Open3D does, when both the inlier fraction ("fitness")
//! and the inlier RMSE change by less than `tolerance` in an iteration, or after
//! `max_iterations`. Sums are reduced over fixed chunks, so results do not depend on the
//! thread count.

use glam::{DMat3, DMat4, DQuat, DVec3};
use nalgebra::{Matrix3, Matrix6, SymmetricEigen, Vector6};
use rayon::prelude::*;

use super::kdtree::KdTree;
use crate::model::points::PointSet;

pub use crate::model::points::IcpMethod as Method;

/// Why a registration cannot run or did not succeed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IcpError {
    #[error("{what} has {count} points; ICP needs at least 3")]
    TooFewPoints { what: &'static str, count: usize },
    #[error("{what}: all points coincide")]
    Coincident { what: &'static str },
    #[error("{what}: all points are collinear (the rotation about their line is undetermined)")]
    Collinear { what: &'static str },
    #[error("the initial transform is not finite")]
    InitNotFinite,
    #[error("trim must be in (0, 1], found {0}")]
    BadTrim(f64),
    #[error("the maximum correspondence distance must be positive, found {0}")]
    BadMaxDistance(f64),
    #[error(
        "no target point lies within the maximum distance {0:.6} of any source point; raise --max-distance or give a better --init"
    )]
    NoCorrespondences(f64),
    #[error("the transform estimate is degenerate (too few or collinear correspondences)")]
    Degenerate,
    #[error("ICP diverged: no correspondences left within the maximum distance")]
    Diverged,
    #[error("kd-tree construction failed: {0}")]
    KdTree(String),
}

#[derive(Debug, Clone)]
pub struct IcpOptions {
    pub method: Method,
    pub max_iterations: usize,
    /// Pairs farther apart are not used; default 0.1 x the source's bounding-box diagonal.
    pub max_distance: Option<f64>,
    pub init: DMat4,
    /// Convergence: |Δ fitness| and |Δ RMSE| both below this.
    pub tolerance: f64,
    /// Keep only this fraction (0, 1] of the closest pairs each iteration.
    pub trim: Option<f64>,
    /// Iterate on 1/16 and 1/4 of the source points before using all of them.
    pub coarse_to_fine: bool,
    /// Neighbours for target normal estimation (point-to-plane without normals).
    pub normal_neighbours: usize,
}

impl Default for IcpOptions {
    fn default() -> Self {
        IcpOptions {
            method: Method::PointToPoint,
            max_iterations: 50,
            max_distance: None,
            init: DMat4::IDENTITY,
            tolerance: 1e-6,
            trim: None,
            coarse_to_fine: false,
            normal_neighbours: 30,
        }
    }
}

#[derive(Debug, Clone)]
pub struct IterationStats {
    pub fitness: f64,
    pub rmse: f64,
}

#[derive(Debug, Clone)]
pub struct IcpResult {
    /// target ≈ transform · source.
    pub transform: DMat4,
    pub rmse: f64,
    /// Share of source points with a correspondence within max_distance.
    pub fitness: f64,
    pub iterations: usize,
    pub converged: bool,
    pub max_distance: f64,
    /// Fitness and RMSE at the start of each iteration (Open3D's log lines).
    pub history: Vec<IterationStats>,
}

fn dv(p: &[f64; 3]) -> DVec3 {
    DVec3::from_array(*p)
}

/// Refuses point sets ICP cannot register: too few points, all coincident or collinear.
pub fn check_geometry(points: &[[f64; 3]], what: &'static str) -> Result<(), IcpError> {
    if points.len() < 3 {
        return Err(IcpError::TooFewPoints { what, count: points.len() });
    }
    let n = points.len() as f64;
    let mean = points.iter().fold(DVec3::ZERO, |s, p| s + dv(p)) / n;
    let mut c = Matrix3::<f64>::zeros();
    for p in points {
        let d = dv(p) - mean;
        let d = nalgebra::Vector3::new(d.x, d.y, d.z);
        c += d * d.transpose();
    }
    let mut ev: Vec<f64> = SymmetricEigen::new(c / n).eigenvalues.iter().copied().collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    if ev[0] <= 1e-300 {
        return Err(IcpError::Coincident { what });
    }
    if ev[1] <= 1e-12 * ev[0] {
        return Err(IcpError::Collinear { what });
    }
    Ok(())
}

fn bbox_diagonal(points: &[[f64; 3]]) -> f64 {
    let (lo, hi) = points.iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), p| {
        (lo.min(dv(p)), hi.max(dv(p)))
    });
    (hi - lo).length()
}

/// Normals by PCA of the k nearest neighbours (the eigenvector of the smallest eigenvalue).
pub fn estimate_normals(points: &[[f64; 3]], tree: &KdTree, k: usize) -> Vec<[f64; 3]> {
    points
        .par_iter()
        .map(|p| {
            let nb = tree.nearest_k(p, k.max(3));
            let mean = nb.iter().fold(DVec3::ZERO, |s, &i| s + dv(&points[i])) / nb.len() as f64;
            let mut c = Matrix3::<f64>::zeros();
            for &i in &nb {
                let d = dv(&points[i]) - mean;
                let d = nalgebra::Vector3::new(d.x, d.y, d.z);
                c += d * d.transpose();
            }
            let e = SymmetricEigen::new(c);
            let (imin, _) = e.eigenvalues.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).unwrap();
            let v = e.eigenvectors.column(imin);
            [v[0], v[1], v[2]]
        })
        .collect()
}

/// (source index, target index, squared distance) of the accepted pairs.
fn correspond(src: &[[f64; 3]], tree: &KdTree, max_d2: f64, trim: Option<f64>) -> Vec<(u32, u32, f64)> {
    let mut pairs: Vec<(u32, u32, f64)> = src
        .par_iter()
        .enumerate()
        .filter_map(|(i, p)| {
            let (j, d2) = tree.nearest(p);
            (d2 <= max_d2).then_some((i as u32, j as u32, d2))
        })
        .collect();
    if let Some(f) = trim {
        let keep = ((pairs.len() as f64 * f).ceil() as usize).clamp(3.min(pairs.len()), pairs.len());
        if keep < pairs.len() {
            pairs.select_nth_unstable_by(keep, |a, b| a.2.total_cmp(&b.2).then(a.0.cmp(&b.0)));
            pairs.truncate(keep);
            pairs.sort_unstable_by_key(|p| p.0);
        }
    }
    pairs
}

const CHUNK: usize = 4096;

/// Kabsch / Umeyama without scale: the rigid motion taking src[i] onto dst[j].
fn point_to_point(src: &[[f64; 3]], dst: &[[f64; 3]], pairs: &[(u32, u32, f64)]) -> Option<DMat4> {
    let n = pairs.len() as f64;
    let sums: Vec<(DVec3, DVec3)> = pairs
        .par_chunks(CHUNK)
        .map(|c| {
            c.iter().fold((DVec3::ZERO, DVec3::ZERO), |(a, b), &(i, j, _)| {
                (a + dv(&src[i as usize]), b + dv(&dst[j as usize]))
            })
        })
        .collect();
    let (sp, sx) = sums.iter().fold((DVec3::ZERO, DVec3::ZERO), |(a, b), (c, d)| (a + *c, b + *d));
    let (mp, mx) = (sp / n, sx / n);
    let parts: Vec<Matrix3<f64>> = pairs
        .par_chunks(CHUNK)
        .map(|c| {
            let mut w = Matrix3::<f64>::zeros();
            for &(i, j, _) in c {
                let p = dv(&src[i as usize]) - mp;
                let x = dv(&dst[j as usize]) - mx;
                w += nalgebra::Vector3::new(x.x, x.y, x.z) * nalgebra::Vector3::new(p.x, p.y, p.z).transpose();
            }
            w
        })
        .collect();
    let w = parts.iter().fold(Matrix3::zeros(), |a, b| a + b);
    let svd = w.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut d = Matrix3::<f64>::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0; // reflection: flip the axis of the smallest singular value
    }
    let r = u * d * vt;
    let rot = DMat3::from_cols(
        DVec3::new(r[(0, 0)], r[(1, 0)], r[(2, 0)]),
        DVec3::new(r[(0, 1)], r[(1, 1)], r[(2, 1)]),
        DVec3::new(r[(0, 2)], r[(1, 2)], r[(2, 2)]),
    );
    let t = mx - rot * mp;
    Some(DMat4::from_mat3_translation(rot, t))
}

/// One Gauss-Newton step of point-to-plane ICP (small-angle linearisation).
fn point_to_plane(
    src: &[[f64; 3]],
    dst: &[[f64; 3]],
    normals: &[[f64; 3]],
    pairs: &[(u32, u32, f64)],
) -> Option<DMat4> {
    let parts: Vec<(Matrix6<f64>, Vector6<f64>)> = pairs
        .par_chunks(CHUNK)
        .map(|c| {
            let mut a = Matrix6::<f64>::zeros();
            let mut b = Vector6::<f64>::zeros();
            for &(i, j, _) in c {
                let (p, x, n) = (dv(&src[i as usize]), dv(&dst[j as usize]), dv(&normals[j as usize]));
                let pn = p.cross(n);
                let row = Vector6::new(pn.x, pn.y, pn.z, n.x, n.y, n.z);
                let r = (p - x).dot(n);
                a += row * row.transpose();
                b -= row * r;
            }
            (a, b)
        })
        .collect();
    let (a, b) = parts.iter().fold((Matrix6::zeros(), Vector6::zeros()), |(a, b), (c, d)| (a + c, b + d));
    let x = a.cholesky()?.solve(&b);
    let omega = DVec3::new(x[0], x[1], x[2]);
    let angle = omega.length();
    let rot = if angle > 0.0 { DQuat::from_axis_angle(omega / angle, angle) } else { DQuat::IDENTITY };
    Some(DMat4::from_rotation_translation(rot, DVec3::new(x[3], x[4], x[5])))
}

fn stats(pairs: &[(u32, u32, f64)], n_source: usize) -> IterationStats {
    let sums: Vec<f64> = pairs.par_chunks(CHUNK).map(|c| c.iter().map(|p| p.2).sum::<f64>()).collect();
    let sum: f64 = sums.iter().sum();
    let rmse = if pairs.is_empty() { 0.0 } else { (sum / pairs.len() as f64).sqrt() };
    IterationStats { fitness: pairs.len() as f64 / n_source as f64, rmse }
}

fn transform_all(m: &DMat4, pts: &[[f64; 3]]) -> Vec<[f64; 3]> {
    pts.par_iter().map(|p| m.transform_point3(dv(p)).to_array()).collect()
}

/// Registers `source` onto `target`. `on_iteration(i, stats)` is called at the start of
/// every iteration (for `--verbose`).
pub fn icp(
    source: &PointSet,
    target: &PointSet,
    opts: &IcpOptions,
    on_iteration: &dyn Fn(usize, &IterationStats),
) -> Result<IcpResult, IcpError> {
    check_geometry(&source.points, "the source")?;
    check_geometry(&target.points, "the target")?;
    if !opts.init.is_finite() {
        return Err(IcpError::InitNotFinite);
    }
    if let Some(f) = opts.trim
        && !(f > 0.0 && f <= 1.0)
    {
        return Err(IcpError::BadTrim(f));
    }
    let max_distance = opts.max_distance.unwrap_or_else(|| 0.1 * bbox_diagonal(&source.points));
    if !(max_distance > 0.0 && max_distance.is_finite()) {
        return Err(IcpError::BadMaxDistance(max_distance));
    }
    let max_d2 = max_distance * max_distance;
    let tree = KdTree::build(&target.points)?;
    let normals = match opts.method {
        Method::PointToPoint => None,
        Method::PointToPlane => Some(match &target.normals {
            Some(n) => n.clone(),
            None => estimate_normals(&target.points, &tree, opts.normal_neighbours),
        }),
    };

    let levels: Vec<usize> =
        if opts.coarse_to_fine && source.points.len() >= 16 * 64 { vec![16, 4, 1] } else { vec![1] };
    let mut transform = opts.init;
    let mut history = Vec::new();
    let mut iterations = 0;
    for (li, &stride) in levels.iter().enumerate() {
        let last_level = li + 1 == levels.len();
        let sub: Vec<[f64; 3]> = source.points.iter().step_by(stride).copied().collect();
        let mut moved = transform_all(&transform, &sub);
        let mut pairs = correspond(&moved, &tree, max_d2, opts.trim);
        if pairs.is_empty() {
            return Err(IcpError::NoCorrespondences(max_distance));
        }
        let mut cur = stats(&pairs, sub.len());
        let mut converged = false;
        let budget = if last_level { opts.max_iterations } else { opts.max_iterations.div_ceil(levels.len()) };
        for _ in 0..budget {
            if last_level {
                on_iteration(iterations, &cur);
                history.push(cur.clone());
            }
            iterations += 1;
            let update = match &normals {
                None => point_to_point(&moved, &target.points, &pairs),
                Some(n) => point_to_plane(&moved, &target.points, n, &pairs),
            }
            .ok_or(IcpError::Degenerate)?;
            transform = update * transform;
            moved = transform_all(&update, &moved);
            pairs = correspond(&moved, &tree, max_d2, opts.trim);
            if pairs.is_empty() {
                return Err(IcpError::Diverged);
            }
            let next = stats(&pairs, sub.len());
            let done =
                (next.fitness - cur.fitness).abs() < opts.tolerance && (next.rmse - cur.rmse).abs() < opts.tolerance;
            cur = next;
            if done {
                converged = true;
                break;
            }
        }
        if last_level {
            return Ok(IcpResult {
                transform,
                rmse: cur.rmse,
                fitness: cur.fitness,
                iterations: history.len(),
                converged,
                max_distance,
                history,
            });
        }
    }
    unreachable!("the last level returns")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud() -> Vec<[f64; 3]> {
        (0..2000u64)
            .map(|i| {
                let h = crate::render::sampler::hash(&[i, 7]);
                let u = |s: u32| ((h >> s) & 0xffff) as f64 / 65535.0;
                // A bumpy, asymmetric surface patch.
                let (x, y) = (u(0) * 2.0 - 1.0, u(16) * 2.0 - 1.0);
                [x, y, 0.3 * (3.0 * x).sin() * (2.0 * y).cos() + 0.2 * x * x]
            })
            .collect()
    }

    #[test]
    fn exact_correspondences_recover_the_motion() {
        let src = cloud();
        let truth = DMat4::from_rotation_translation(
            DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.2),
            DVec3::new(0.05, -0.03, 0.02),
        );
        let dst = transform_all(&truth, &src);
        let pairs: Vec<(u32, u32, f64)> = (0..src.len() as u32).map(|i| (i, i, 0.0)).collect();
        let m = point_to_point(&src, &dst, &pairs).unwrap();
        let err = (m - truth).to_cols_array().iter().fold(0.0f64, |a, b| a.max(b.abs()));
        assert!(err < 1e-12, "{err}");
        // And through the full loop with nearest neighbours.
        let r = icp(
            &PointSet { points: src, ..Default::default() },
            &PointSet { points: dst, ..Default::default() },
            &IcpOptions::default(),
            &|_, _| {},
        )
        .unwrap();
        let err = (r.transform - truth).to_cols_array().iter().fold(0.0f64, |a, b| a.max(b.abs()));
        assert!(err < 1e-6 && r.converged, "{err}");
    }

    #[test]
    fn degenerate_inputs_are_refused() {
        let two = PointSet { points: vec![[0.0; 3], [1.0, 0.0, 0.0]], ..Default::default() };
        assert!(icp(&two, &two, &IcpOptions::default(), &|_, _| {}).unwrap_err().to_string().contains("at least 3"));
        let line =
            PointSet { points: (0..10).map(|i| [i as f64, 2.0 * i as f64, 0.0]).collect(), ..Default::default() };
        assert!(icp(&line, &line, &IcpOptions::default(), &|_, _| {}).unwrap_err().to_string().contains("collinear"));
        let same = PointSet { points: vec![[1.0; 3]; 5], ..Default::default() };
        assert!(icp(&same, &same, &IcpOptions::default(), &|_, _| {}).unwrap_err().to_string().contains("coincide"));
        let src = PointSet { points: cloud(), ..Default::default() };
        let far = PointSet {
            points: transform_all(&DMat4::from_translation(DVec3::splat(100.0)), &src.points),
            ..Default::default()
        };
        let e = icp(&src, &far, &IcpOptions { max_distance: Some(0.1), ..Default::default() }, &|_, _| {}).unwrap_err();
        assert!(e.to_string().contains("no target point"), "{e}");
    }
}
