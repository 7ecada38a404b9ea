//! Registration benchmark: kiddo kd-tree build and 1-NN query rates on points sampled on the
//! bunny, and ICP wall time on the bunny case (and a large case when given).

use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use super::{BenchError, splitmix, unit_f64};
use crate::align::{IcpOptions, Method, icp, kdtree::KdTree};
use crate::model::TriMesh;
use crate::model::points::PointSet;

#[derive(Debug, Serialize)]
pub struct AlignReport {
    pub kdtree_points: usize,
    pub kdtree_build_s: f64,
    pub queries: usize,
    pub nn_queries_per_s_1_thread: f64,
    pub nn_queries_per_s_2_threads: f64,
    pub bunny_source_points: usize,
    pub bunny_target_points: usize,
    pub bunny_point_to_point_s: f64,
    pub bunny_point_to_point_iterations: usize,
    pub bunny_point_to_point_rmse: f64,
    pub bunny_point_to_plane_s: f64,
    pub bunny_point_to_plane_iterations: usize,
    pub big: Option<BigIcp>,
}

#[derive(Debug, Serialize)]
pub struct BigIcp {
    pub source_points: usize,
    pub target_points: usize,
    pub point_to_point_s: f64,
    pub point_to_point_iterations: usize,
    pub point_to_point_rmse: f64,
    pub point_to_plane_s: f64,
    pub point_to_plane_iterations: usize,
}

type PointList = Vec<[f64; 3]>;

/// `n` points uniform by area on the bunny surface, and `n` queries near them.
fn surface_points(mesh: &TriMesh, n: usize) -> (PointList, PointList) {
    let tris: Vec<[DVec3; 3]> = mesh.indices.iter().map(|t| t.map(|i| mesh.positions[i as usize].as_dvec3())).collect();
    let mut cdf = Vec::with_capacity(tris.len());
    let mut acc = 0.0;
    for t in &tris {
        acc += 0.5 * (t[1] - t[0]).cross(t[2] - t[0]).length();
        cdf.push(acc);
    }
    let sample = |k: u64| {
        let u = |j: u64| unit_f64(splitmix(7, 4 * k + j));
        let i = cdf.partition_point(|&c| c < u(0) * acc).min(tris.len() - 1);
        let (r1, r2) = (u(1).sqrt(), u(2));
        let t = &tris[i];
        (t[0] * (1.0 - r1) + t[1] * (r1 * (1.0 - r2)) + t[2] * (r1 * r2)).to_array()
    };
    let pts: Vec<[f64; 3]> = (0..n as u64).into_par_iter().map(sample).collect();
    let queries = (0..n as u64)
        .into_par_iter()
        .map(|k| {
            let p = sample(k + n as u64);
            let j = |c: u64| (unit_f64(splitmix(11, 3 * k + c)) - 0.5) * 5e-4;
            [p[0] + j(0), p[1] + j(1), p[2] + j(2)]
        })
        .collect();
    (pts, queries)
}

/// kd-tree and ICP figures: `n` points on `surface` (the bunny) for the kd-tree; `bunny` =
/// (source, target) of the shared bunny case; `big` optionally the 1M-point case written by
/// the Open3D peer script.
pub fn run(
    surface: &TriMesh,
    n: usize,
    bunny: (&PointSet, &PointSet),
    big: Option<(&PointSet, &PointSet)>,
) -> Result<AlignReport, BenchError> {
    let (pts, queries) = surface_points(surface, n);
    let t0 = Instant::now();
    let tree = KdTree::build(&pts)?;
    let kdtree_build_s = t0.elapsed().as_secs_f64();
    let rate = |threads: usize| -> Result<f64, BenchError> {
        let pool = super::pool(threads)?;
        let t = Instant::now();
        let r = pool.install(|| tree.nearest_all(&queries));
        std::hint::black_box(r);
        Ok(queries.len() as f64 / t.elapsed().as_secs_f64())
    };
    let (q1, q2) = (rate(1)?, rate(2)?);
    let run = |s: &PointSet, d: &PointSet, method: Method| -> Result<(f64, crate::align::IcpResult), BenchError> {
        let t = Instant::now();
        let r = icp(s, d, &IcpOptions { method, ..Default::default() }, &|_, _| {})?;
        Ok((t.elapsed().as_secs_f64(), r))
    };
    let (bs, bt) = bunny;
    let (p2p_s, p2p) = run(bs, bt, Method::PointToPoint)?;
    let (p2l_s, p2l) = run(bs, bt, Method::PointToPlane)?;
    let big = match big {
        None => None,
        Some((s, t)) => {
            let (a_s, a) = run(s, t, Method::PointToPoint)?;
            let (b_s, b) = run(s, t, Method::PointToPlane)?;
            Some(BigIcp {
                source_points: s.points.len(),
                target_points: t.points.len(),
                point_to_point_s: a_s,
                point_to_point_iterations: a.iterations,
                point_to_point_rmse: a.rmse,
                point_to_plane_s: b_s,
                point_to_plane_iterations: b.iterations,
            })
        }
    };
    Ok(AlignReport {
        kdtree_points: n,
        kdtree_build_s,
        queries: queries.len(),
        nn_queries_per_s_1_thread: q1,
        nn_queries_per_s_2_threads: q2,
        bunny_source_points: bs.points.len(),
        bunny_target_points: bt.points.len(),
        bunny_point_to_point_s: p2p_s,
        bunny_point_to_point_iterations: p2p.iterations,
        bunny_point_to_point_rmse: p2p.rmse,
        bunny_point_to_plane_s: p2l_s,
        bunny_point_to_plane_iterations: p2l.iterations,
        big,
    })
}

impl std::fmt::Display for AlignReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let r = self;
        writeln!(
            f,
            "kd-tree (kiddo ImmutableKdTree) over {} surface points: build {:.3} s",
            r.kdtree_points, r.kdtree_build_s
        )?;
        writeln!(
            f,
            "  1-NN queries: {:.0}/s on 1 thread, {:.0}/s on 2 threads",
            r.nn_queries_per_s_1_thread, r.nn_queries_per_s_2_threads
        )?;
        writeln!(f, "ICP bunny {} -> {} points:", r.bunny_source_points, r.bunny_target_points)?;
        writeln!(
            f,
            "  point-to-point {:.3} s ({} iterations, RMSE {:.6e})",
            r.bunny_point_to_point_s, r.bunny_point_to_point_iterations, r.bunny_point_to_point_rmse
        )?;
        write!(
            f,
            "  point-to-plane {:.3} s ({} iterations, normals included)",
            r.bunny_point_to_plane_s, r.bunny_point_to_plane_iterations
        )?;
        if let Some(b) = &r.big {
            write!(
                f,
                "\nICP large {} -> {} points: point-to-point {:.3} s ({} it., RMSE {:.4e}); point-to-plane {:.3} s ({} it.)",
                b.source_points,
                b.target_points,
                b.point_to_point_s,
                b.point_to_point_iterations,
                b.point_to_point_rmse,
                b.point_to_plane_s,
                b.point_to_plane_iterations
            )?;
        }
        Ok(())
    }
}
