//! The node hierarchy of a glTF file: the one walker of its nodes. The importer turns it
//! into scene nodes; the point reader (`io::points`) takes its rest-pose world transforms.

use std::collections::HashMap;

use glam::{DMat4, DQuat, DVec3};

use super::{GltfError, InstanceOptions, bad};
use crate::anim::{MorphWeights, Node};

/// Parents, a parents-first order, labels and default-scene membership of a file's nodes.
pub(crate) struct Hierarchy {
    pub parent_of: Vec<Option<usize>>,
    /// glTF node indices, parents before children.
    pub order: Vec<usize>,
    /// Position of each glTF node in `order`.
    position: Vec<usize>,
    /// Node names as bake shows them (see `labels`).
    pub labels: Vec<String>,
    /// Whether the node is in the default scene (or the first scene; all nodes without one).
    pub in_scene: Vec<bool>,
    /// The default scene's nodes depth first, each before its children, in file order.
    pub scene_preorder: Vec<usize>,
}

impl Hierarchy {
    pub fn of(doc: &gltf::Document) -> Result<Hierarchy, GltfError> {
        let count = doc.nodes().len();
        let mut parent_of: Vec<Option<usize>> = vec![None; count];
        for n in doc.nodes() {
            for c in n.children() {
                if parent_of[c.index()].is_some() {
                    return Err(bad(format!(
                        "node {} has two parents (the node hierarchy must be a forest)",
                        c.index()
                    )));
                }
                parent_of[c.index()] = Some(n.index());
            }
        }
        let order = crate::anim::graph::topological_order(&parent_of)
            .map_err(|cycle| bad(format!("the node hierarchy has a cycle through node {}", cycle[0])))?;
        let mut position = vec![0usize; count];
        for (k, &g) in order.iter().enumerate() {
            position[g] = k;
        }
        let scene = doc.default_scene().or_else(|| doc.scenes().next());
        let mut in_scene = vec![scene.is_none(); count];
        let mut scene_preorder = Vec::new();
        if let Some(s) = scene {
            let mut stack: Vec<gltf::Node> = s.nodes().collect();
            stack.reverse();
            while let Some(n) = stack.pop() {
                in_scene[n.index()] = true;
                scene_preorder.push(n.index());
                let first = stack.len();
                stack.extend(n.children());
                stack[first..].reverse();
            }
        }
        Ok(Hierarchy { parent_of, order, position, labels: labels(doc), in_scene, scene_preorder })
    }

    /// The scene node index of glTF node `g` when the instance's nodes start at `node_base`
    /// (the instance root first, then the file's nodes parents-first).
    pub fn scene_index(&self, node_base: usize, g: usize) -> usize {
        node_base + 1 + self.position[g]
    }

    /// World transforms of every node at the rest pose (its own TRS or matrix).
    pub fn rest_world(&self, doc: &gltf::Document) -> Vec<DMat4> {
        let nodes: Vec<gltf::Node> = doc.nodes().collect();
        let mut world = vec![DMat4::IDENTITY; nodes.len()];
        for &g in &self.order {
            let local = glam::Mat4::from_cols_array_2d(&nodes[g].transform().matrix()).as_dmat4();
            world[g] = match self.parent_of[g] {
                Some(p) => world[p] * local,
                None => local,
            };
        }
        world
    }

    /// The first node (in file order) carrying a camera, and the camera.
    pub fn first_camera(&self, doc: &gltf::Document) -> Option<(usize, super::Lens)> {
        doc.nodes().find_map(|n| {
            let lens = match n.camera()?.projection() {
                gltf::camera::Projection::Perspective(p) => super::Lens::Perspective((p.yfov() as f64).to_degrees()),
                // `ymag` is half the view's height (glTF 2.0, 3.10.3).
                gltf::camera::Projection::Orthographic(o) => super::Lens::Orthographic(2.0 * o.ymag() as f64),
            };
            Some((n.index(), lens))
        })
    }
}

/// The instance's scene nodes: its root (carrying the instance transform), then the file's
/// nodes parents-first, with their rest transforms and default morph weights.
pub(super) fn scene_nodes(
    doc: &gltf::Document,
    tree: &Hierarchy,
    opts: &InstanceOptions,
    node_base: usize,
) -> Result<Vec<Node>, GltfError> {
    let gnodes: Vec<gltf::Node> = doc.nodes().collect();
    let mut out = Vec::with_capacity(gnodes.len() + 1);
    let mut root_node = Node::new(opts.name.clone());
    root_node.parent = opts.parent;
    root_node.matrix = Some(opts.transform);
    out.push(root_node);
    for &g in &tree.order {
        let n = &gnodes[g];
        let mut node = Node::new(format!("{}/{}", opts.name, tree.labels[g]));
        node.parent = Some(tree.parent_of[g].map_or(node_base, |p| tree.scene_index(node_base, p)));
        match n.transform() {
            gltf::scene::Transform::Matrix { matrix } => {
                let m = DMat4::from_cols_array_2d(&matrix.map(|c| c.map(f64::from)));
                if !m.is_finite() {
                    return Err(bad(format!("node {g} has a non-finite matrix")));
                }
                node.matrix = Some(m);
            }
            gltf::scene::Transform::Decomposed { translation, rotation, scale } => {
                let t = DVec3::from_array(translation.map(f64::from));
                let r = DQuat::from_array(rotation.map(f64::from));
                let s = DVec3::from_array(scale.map(f64::from));
                if !(t.is_finite() && r.is_finite() && s.is_finite()) || r.length() < 1e-12 {
                    return Err(bad(format!("node {g} has a non-finite or zero transform")));
                }
                (node.translation, node.rotation, node.scale) = (t, r.normalize(), s);
            }
        }
        if let Some(mesh) = n.mesh() {
            let targets = mesh.primitives().map(|p| p.morph_targets().len()).max().unwrap_or(0);
            if targets > 0 {
                let defaults: Vec<f64> = match n.weights().or(mesh.weights()) {
                    Some(w) => w.iter().map(|&x| x as f64).collect(),
                    None => vec![0.0; targets],
                };
                if defaults.len() != targets || defaults.iter().any(|w| !w.is_finite()) {
                    return Err(bad(format!(
                        "node {g}: {} default morph weights for {targets} targets (or a non-finite weight)",
                        defaults.len()
                    )));
                }
                node.morph =
                    Some(MorphWeights { defaults, tracks: vec![None; targets], scene_tracks: vec![None; targets] });
            }
        }
        out.push(node);
    }
    Ok(out)
}

/// Node names as bake shows them: the glTF name, or `node<i>` when unnamed; a repeated
/// name gets `#<i>` appended.
fn labels(doc: &gltf::Document) -> Vec<String> {
    let mut seen: HashMap<String, usize> = HashMap::new();
    doc.nodes()
        .map(|n| {
            let base = n.name().map(str::to_string).unwrap_or_else(|| format!("node{}", n.index()));
            let c = seen.entry(base.clone()).or_insert(0);
            *c += 1;
            if *c > 1 { format!("{base}#{}", n.index()) } else { base }
        })
        .collect()
}

/// File-name-safe object names: letters, digits, `_`, `-` and `.` are kept.
pub(crate) fn sanitize(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || "_-.".contains(c) { c } else { '_' }).collect()
}
