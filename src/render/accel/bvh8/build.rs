//! Building the 8-wide layout from obvhs's BVH2 (a greedy collapse), refitting it to moved
//! triangles, and quantising its child boxes.

use glam::Vec3;
use obvhs::bvh2::Bvh2;
use rayon::prelude::*;

use super::Bvh8;
use super::huge_pages::HugePageBuf;
use super::layout::*;

impl Bvh8 {
    /// Re-lays a BVH2 out as 8-wide nodes: each node takes its BVH2 children and keeps
    /// opening the inner child of largest surface area until it has 8 (the usual greedy
    /// collapse). `None` if a leaf or the pack count exceeds the child encoding.
    pub fn from_bvh2(b: &Bvh2, tris: &[[Vec3; 3]]) -> Option<Bvh8> {
        let n2 = &b.nodes;
        if n2.is_empty() {
            return None;
        }
        // obvhs's leaves are kept as they are: merging small subtrees into full packs
        // gained nothing in `bake bench rays`.
        let is_leaf = |k: usize| n2[k].is_leaf();
        let (mut nodes, mut packs, mut max_depth) = (Vec::new(), Vec::new(), 1);
        // (BVH2 node whose subtree a new node covers, parent node and slot to point at it, depth)
        let mut work: Vec<(usize, usize, usize, usize)> = vec![(0, usize::MAX, 0, 1)];
        while let Some((i2, parent, slot, depth)) = work.pop() {
            let me = nodes.len();
            nodes.push(EMPTY_NODE);
            if parent != usize::MAX {
                nodes[parent].child[slot] = me as u32;
            }
            max_depth = max_depth.max(depth);
            let mut kids: Vec<usize> = if is_leaf(i2) {
                vec![i2]
            } else {
                let f = n2[i2].first_index as usize;
                vec![f, f + 1]
            };
            while kids.len() < 8 {
                let best = kids
                    .iter()
                    .enumerate()
                    .filter(|(_, k)| !is_leaf(**k))
                    .max_by(|a, b| n2[*a.1].aabb().half_area().total_cmp(&n2[*b.1].aabb().half_area()));
                let Some((j, &k)) = best else { break };
                let f = n2[k].first_index as usize;
                kids[j] = f;
                kids.insert(j + 1, f + 1);
            }
            let mut inner = Vec::new();
            for (s, &k) in kids.iter().enumerate() {
                let n = &n2[k];
                let (lo, hi) = if is_leaf(k) {
                    let ids: Vec<u32> = (n.first_index..n.first_index + n.prim_count)
                        .map(|slot| b.primitive_indices[slot as usize])
                        .collect();
                    let first = packs.len();
                    for c in ids.chunks(4) {
                        packs.push(pack(tris, c));
                    }
                    let count = packs.len() - first;
                    if first >= 1 << PACK_BITS || count >= 1 << (31 - PACK_BITS) || count == 0 {
                        return None;
                    }
                    nodes[me].child[s] = LEAF | (count << PACK_BITS) as u32 | first as u32;
                    tri_bounds(tris, ids.into_iter())
                } else {
                    inner.push((k, s));
                    (n.aabb().min.into(), n.aabb().max.into())
                };
                for k in 0..3 {
                    nodes[me].bounds[2 * k][s] = lo[k];
                    nodes[me].bounds[2 * k + 1][s] = hi[k];
                }
            }
            // Reverse, so the first inner child is laid out right after this node.
            for &(k, s) in inner.iter().rev() {
                work.push((k, me, s, depth + 1));
            }
        }
        let mut out = Bvh8 {
            nodes: HugePageBuf::from_slice(&nodes),
            qnodes: HugePageBuf::default(),
            packs: HugePageBuf::from_slice(&packs),
            depth: max_depth,
            isa: super::Isa::detect(),
            extent: 0.0,
        };
        out.quantise(nodes.len() * std::mem::size_of::<Node>() > QUANTISE_ABOVE);
        Some(out)
    }

    /// Moves the triangles (same count and indices as at the build) and recomputes every box,
    /// keeping the topology.
    pub fn refit(&mut self, tris: &[[Vec3; 3]]) {
        self.refit_padded(tris, &[]);
    }

    /// `refit` with each triangle's box grown by `pad[i]` on every side (none if `pad` is
    /// empty): for triangles that move along arcs between two refitted steps.
    pub fn refit_padded(&mut self, tris: &[[Vec3; 3]], pad: &[f32]) {
        // The packs and the leaves' boxes depend on the triangles alone, so they are redone
        // in parallel (serially a core would idle). Then the inner children's boxes, bottom-up (a node's
        // children come after it in the array), from the child nodes' own boxes.
        self.packs.par_chunks_mut(1024).for_each(|c| c.iter_mut().for_each(|p| *p = pack(tris, &p.id)));
        let packs = &*self.packs;
        self.nodes.par_chunks_mut(64).for_each(|c| {
            for node in c {
                for s in 0..8 {
                    let c = node.child[s];
                    if c == EMPTY || c & LEAF == 0 {
                        continue;
                    }
                    let (first, count) = leaf_range(c);
                    let ids = || packs[first..first + count].iter().flat_map(|p| p.id);
                    let (lo, hi) = tri_bounds(tris, ids());
                    let grow = if pad.is_empty() { 0.0 } else { ids().map(|i| pad[i as usize]).fold(0.0f32, f32::max) };
                    let (lo, hi) = (lo - Vec3::splat(grow), hi + Vec3::splat(grow));
                    for k in 0..3 {
                        node.bounds[2 * k][s] = lo[k];
                        node.bounds[2 * k + 1][s] = hi[k];
                    }
                }
            }
        });
        for i in (0..self.nodes.len()).rev() {
            for s in 0..8 {
                let c = self.nodes[i].child[s];
                if c == EMPTY || c & LEAF != 0 {
                    continue;
                }
                let n = &self.nodes[c as usize];
                let lo = Vec3::from_array([0, 2, 4].map(|a| n.bounds[a].iter().copied().fold(f32::INFINITY, f32::min)));
                let hi =
                    Vec3::from_array([1, 3, 5].map(|a| n.bounds[a].iter().copied().fold(f32::NEG_INFINITY, f32::max)));
                for k in 0..3 {
                    self.nodes[i].bounds[2 * k][s] = lo[k];
                    self.nodes[i].bounds[2 * k + 1][s] = hi[k];
                }
            }
        }
        self.quantise(!self.qnodes.is_empty());
    }

    /// (Re)derives the quantised nodes from the float ones, or drops them.
    /// Also updates `extent` from the root's boxes.
    pub(super) fn quantise(&mut self, on: bool) {
        let q: Vec<QNode> = if on { self.nodes.iter().map(QNode::from_node).collect() } else { Vec::new() };
        self.qnodes = HugePageBuf::from_slice(&q);
        let root = &self.nodes[0];
        let bounds = (0..8).filter(|&s| root.child[s] != EMPTY).flat_map(|s| root.bounds.map(|row| row[s]));
        // A quantised box may reach two grid steps past its float box: a little more.
        self.extent = bounds.fold(0.0f32, |a, b| a.max(b.abs())) * 1.01;
    }

    /// Bytes of its nodes (float and quantised) and triangle packs.
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(&*self.nodes) + std::mem::size_of_val(&*self.qnodes) + std::mem::size_of_val(&*self.packs)
    }

    /// Sum of the child boxes' half areas: the SAH traversal term up to a constant.
    pub fn node_area(&self) -> f64 {
        let mut sum = 0.0f64;
        for n in &self.nodes {
            for s in 0..8 {
                if n.child[s] != EMPTY {
                    let e = [0, 2, 4].map(|a| (n.bounds[a + 1][s] - n.bounds[a][s]).max(0.0) as f64);
                    sum += e[0] * e[1] + e[1] * e[2] + e[2] * e[0];
                }
            }
        }
        sum
    }
}
