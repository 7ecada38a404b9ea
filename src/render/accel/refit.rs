//! The BVH of each frame of an animated bake: the tree built at frame 0, refitted to the
//! frame's triangles, unless that loosens it too much.

use super::{BuildQuality, Bvh, Layout};

/// How much looser than at frame 0 (node area) a refitted tree may get before the frame gets
/// its own tree instead.
const MAX_REFIT_LOOSENING: f64 = 2.0;

/// The tree built over frame 0's triangles and its node area there.
pub struct FrameTrees {
    base: Option<(Bvh, f64)>,
    /// The previous frame's tree was the base tree refitted: it can be refitted again in
    /// place (a refit is a function of the topology and the triangles alone, so the result
    /// is the same as refitting a fresh copy of the base, without copying it and faulting in
    /// its pages every frame).
    previous_is_refit: bool,
}

impl FrameTrees {
    pub fn new() -> Self {
        FrameTrees { base: None, previous_is_refit: false }
    }

    /// The BVH of an animated frame: the tree built at frame 0 (`frame0` gives its triangles,
    /// whatever frames the bake covers, so a subset bake gets the same trees as a full one and
    /// frames stay bit-identical) refitted to this frame's triangles; a fresh tree where the
    /// triangle count differs or the refit has loosened the tree more than
    /// `MAX_REFIT_LOOSENING` (large rigid motions): a refit is a pass over the nodes where a
    /// build sorts the triangles (`bake bench skin` reports both).
    ///
    /// `previous` is the tree this returned for the previous frame, if the caller has it back.
    pub fn tree_for(
        &mut self,
        tris: &[[glam::Vec3; 3]],
        previous: Option<Bvh>,
        frame0: impl FnOnce() -> Vec<[glam::Vec3; 3]>,
    ) -> Bvh {
        let (base, area) = self.base.get_or_insert_with(|| {
            let bvh = Bvh::build_with(&frame0(), BuildQuality::default().params(), Layout::Bvh8);
            let area = bvh.node_area().unwrap_or(0.0);
            (bvh, area)
        });
        let mut bvh = match previous {
            Some(p) if self.previous_is_refit => p,
            _ => base.clone(),
        };
        if bvh.refit(tris) && bvh.node_area().is_some_and(|a| a <= MAX_REFIT_LOOSENING * *area) {
            self.previous_is_refit = true;
            return bvh;
        }
        self.previous_is_refit = false;
        Bvh::build(tris, BuildQuality::default().params())
    }
}

impl Default for FrameTrees {
    fn default() -> Self {
        Self::new()
    }
}
