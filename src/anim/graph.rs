//! Transform hierarchy: named nodes, each with a parent and a local transform that may be
//! animated; world transforms by forward kinematics (world = parent world × local).

use glam::{DMat4, DQuat, DVec3};

use super::track::{Extrapolation, RotationTrack, Track};
use super::xform::{StackOp, stack_matrix};

/// A node's own clock: an imported clip plays at `(t - offset) × speed`, wrapped over the
/// clip's key range (glTF instances in a scene: time offset, speed, loop mode).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clock {
    pub offset: f64,
    pub speed: f64,
    /// The clip's first and last key time (over all its channels).
    pub start: f64,
    pub end: f64,
    pub mode: Extrapolation,
}

impl Clock {
    pub fn local(&self, t: f64) -> f64 {
        self.mode.wrap((t - self.offset) * self.speed, self.start, self.end)
    }
}

/// Blend-shape weights carried by a node (glTF: the node's or its mesh's default weights,
/// animated by `weights` channels), one per morph target.
#[derive(Debug, Clone, Default)]
pub struct MorphWeights {
    pub defaults: Vec<f64>,
    /// Per target, the clip track that animates it (if any), on the node's clock.
    pub tracks: Vec<Option<Track<f64>>>,
    /// Per target, a scene-file track on scene time; it takes precedence over the clip.
    pub scene_tracks: Vec<Option<Track<f64>>>,
}

#[derive(Debug, Clone)]
pub struct Node {
    pub name: String,
    /// Index of the parent; parents come before children in the list.
    pub parent: Option<usize>,
    pub translation: DVec3,
    pub rotation: DQuat,
    pub scale: DVec3,
    /// A fixed local matrix instead of TRS (no tracks allowed then).
    pub matrix: Option<DMat4>,
    /// An operation stack instead of TRS (USD `xformOpOrder`; no TRS tracks then).
    pub stack: Option<Vec<StackOp>>,
    pub translation_track: Option<Track<DVec3>>,
    pub rotation_track: Option<RotationTrack>,
    pub scale_track: Option<Track<DVec3>>,
    pub clock: Option<Clock>,
    pub morph: Option<MorphWeights>,
}

impl Node {
    pub fn new(name: impl Into<String>) -> Node {
        Node {
            name: name.into(),
            parent: None,
            translation: DVec3::ZERO,
            rotation: DQuat::IDENTITY,
            scale: DVec3::ONE,
            matrix: None,
            stack: None,
            translation_track: None,
            rotation_track: None,
            scale_track: None,
            clock: None,
            morph: None,
        }
    }

    pub fn is_static(&self) -> bool {
        self.translation_track.is_none()
            && self.rotation_track.is_none()
            && self.scale_track.is_none()
            && self.stack.as_ref().is_none_or(|s| s.iter().all(|o| o.op.is_static()))
            && self.morph.as_ref().is_none_or(|m| m.tracks.iter().chain(&m.scene_tracks).all(Option::is_none))
    }

    /// Morph weights at time t (empty when the node has none).
    pub fn weights(&self, t: f64) -> Vec<f64> {
        let Some(m) = &self.morph else { return Vec::new() };
        let local = self.clock.map_or(t, |c| c.local(t));
        (0..m.defaults.len())
            .map(|j| match (m.scene_tracks.get(j).and_then(Option::as_ref), &m.tracks[j]) {
                (Some(s), _) => s.sample(t),
                (None, Some(k)) => k.sample(local),
                (None, None) => m.defaults[j],
            })
            .collect()
    }

    /// Local transform at time t: T · R · S.
    pub fn local(&self, t: f64) -> DMat4 {
        if let Some(m) = self.matrix {
            return m;
        }
        if let Some(stack) = &self.stack {
            return stack_matrix(stack, self.clock.map_or(t, |c| c.local(t)));
        }
        let t = self.clock.map_or(t, |c| c.local(t));
        let tr = self.translation_track.as_ref().map_or(self.translation, |k| k.sample(t));
        let rot = self.rotation_track.as_ref().map_or(self.rotation, |k| k.sample(t));
        let sc = self.scale_track.as_ref().map_or(self.scale, |k| k.sample(t));
        DMat4::from_scale_rotation_translation(sc, rot, tr)
    }
}

/// World transforms of all nodes at time t (nodes in topological order).
pub fn evaluate_nodes(nodes: &[Node], t: f64) -> Vec<DMat4> {
    let local: Vec<DMat4> = nodes.iter().map(|n| n.local(t)).collect();
    world_from_local(nodes, &local)
}

/// Forward kinematics from given local transforms (also used after IK edits them).
pub fn world_from_local(nodes: &[Node], local: &[DMat4]) -> Vec<DMat4> {
    let mut world: Vec<DMat4> = Vec::with_capacity(nodes.len());
    for (n, &l) in nodes.iter().zip(local) {
        let w = match n.parent {
            Some(p) => world[p] * l,
            None => l,
        };
        world.push(w);
    }
    world
}

/// Orders nodes so parents precede children. `parents[i]` is node i's parent index.
/// Returns the order, or the names on a cycle.
pub fn topological_order(parents: &[Option<usize>]) -> Result<Vec<usize>, Vec<usize>> {
    let n = parents.len();
    let mut state = vec![0u8; n]; // 0 new, 1 on the current chain, 2 done
    let mut order = Vec::with_capacity(n);
    for start in 0..n {
        let mut chain = Vec::new();
        let mut cur = Some(start);
        while let Some(c) = cur {
            match state[c] {
                2 => break,
                1 => {
                    let pos = chain.iter().position(|&x| x == c).unwrap_or(0);
                    return Err(chain[pos..].to_vec());
                }
                _ => {
                    state[c] = 1;
                    chain.push(c);
                    cur = parents[c];
                }
            }
        }
        for &c in chain.iter().rev() {
            state[c] = 2;
            order.push(c);
        }
    }
    Ok(order)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_kinematics_composes_parent_first() {
        let mut a = Node::new("a");
        a.translation = DVec3::new(1.0, 0.0, 0.0);
        a.rotation = DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
        let mut b = Node::new("b");
        b.parent = Some(0);
        b.translation = DVec3::new(1.0, 0.0, 0.0);
        let w = evaluate_nodes(&[a, b], 0.0);
        let p = w[1].transform_point3(DVec3::ZERO);
        assert!((p - DVec3::new(1.0, 1.0, 0.0)).length() < 1e-12, "{p}");
    }

    #[test]
    fn cycles_are_found() {
        assert_eq!(topological_order(&[Some(1), None]).unwrap(), vec![1, 0]);
        let cyc = topological_order(&[Some(2), None, Some(0)]).unwrap_err();
        assert_eq!(cyc.len(), 2);
        assert!(topological_order(&[Some(0)]).is_err());
    }
}
