//! A bounding-volume tree over the point and spot lights, for choosing one of many lights
//! in time logarithmic in their number (Conty Estevez & Kulla, "Importance sampling of
//! many lights with adaptive tree splitting", 2018; the node importance of pbrt-v4's
//! `BVHLightSampler`, without the adaptive splitting).
//!
//! Each node bounds its lights by a box, the sum `Φ` of their strengths (luminance of the
//! intensity) and a cone of emission directions (axis `w`, half-angle `θ_o`: every
//! light's lit directions lie within it; π for a point light). A light is chosen by
//! walking down from the root, taking each child with probability
//! `(1 − δ) w_c/(w_l + w_r) + δ/n₊` ([`super::receiver::defensive_pdf`]), `w` the child's
//! importance at the receiver; the light's probability is the product along its path.

use super::receiver::{Receiver, defensive_pdf};
use crate::sampling::Rng;
use glam::Vec3;
use std::f32::consts::PI;

/// A cone of directions: axis and cosine of the half-angle (−1: every direction).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cone {
    pub axis: Vec3,
    pub cos_half: f32,
}

impl Cone {
    /// Every direction.
    pub const SPHERE: Cone = Cone {
        axis: Vec3::Z,
        cos_half: -1.0,
    };

    /// The smallest cone (of this construction) holding both `a` and `b`: half-angle
    /// `(θ_a + θ_d + θ_b)/2`, `θ_d` the angle between the axes, the axis turned from
    /// `a`'s toward `b`'s by that half-angle minus `θ_a` (pbrt-v4's `Union`).
    pub fn union(a: Cone, b: Cone) -> Cone {
        if a.cos_half <= -1.0 || b.cos_half <= -1.0 {
            return Cone::SPHERE;
        }
        let (th_a, th_b) = (
            a.cos_half.clamp(-1.0, 1.0).acos(),
            b.cos_half.clamp(-1.0, 1.0).acos(),
        );
        let th_d = a.axis.dot(b.axis).clamp(-1.0, 1.0).acos();
        if (th_d + th_b).min(PI) <= th_a {
            return a;
        }
        if (th_d + th_a).min(PI) <= th_b {
            return b;
        }
        let th_o = (th_a + th_d + th_b) / 2.0;
        if th_o >= PI {
            return Cone::SPHERE;
        }
        let th_r = th_o - th_a;
        let w_r = a.axis.cross(b.axis);
        if w_r.length_squared() < 1e-12 {
            return Cone::SPHERE;
        }
        let axis = glam::Quat::from_axis_angle(w_r.normalize(), th_r) * a.axis;
        Cone {
            axis: axis.normalize(),
            cos_half: th_o.cos(),
        }
    }
}

/// What a node knows of its lights.
#[derive(Clone, Copy, Debug)]
pub struct NodeBounds {
    pub lo: Vec3,
    pub hi: Vec3,
    /// Σ of the lights' strengths.
    pub strength: f32,
    pub cone: Cone,
}

impl NodeBounds {
    fn union(a: &NodeBounds, b: &NodeBounds) -> NodeBounds {
        NodeBounds {
            lo: a.lo.min(b.lo),
            hi: a.hi.max(b.hi),
            strength: a.strength + b.strength,
            cone: Cone::union(a.cone, b.cone),
        }
    }

    /// Importance of the node at `r`: `Φ · o · c / max(d², (|diag|/2)²)`, `d` the distance
    /// to the box's centre, `o` 0 when no direction of the emission cone reaches the box's
    /// directions from `r` (`θ_w − θ_o − θ_b > 0`, `θ_w` the angle between the axis and the
    /// direction from the centre to `r`, `θ_b` the half-angle the box's bounding sphere
    /// subtends) and 1 otherwise, `c` the receiver's cosine bound over that sphere.
    pub fn importance(&self, r: &Receiver) -> f32 {
        let centre = (self.lo + self.hi) * 0.5;
        let radius = (self.hi - self.lo).length() * 0.5;
        let v = r.x - centre;
        let d2 = v.length_squared();
        if d2 <= radius * radius {
            // Inside the bounding sphere: every direction may bring light.
            return self.strength / (radius * radius).max(1e-12);
        }
        let d = d2.sqrt();
        let sin_b = radius / d;
        let cos_b = (1.0 - sin_b * sin_b).max(0.0).sqrt();
        if self.cone.cos_half > -1.0 {
            // θ_w − θ_o − θ_b > 0: the box's lights all point away from r.
            let th_w = self.cone.axis.dot(v / d).clamp(-1.0, 1.0).acos();
            let th_o = self.cone.cos_half.clamp(-1.0, 1.0).acos();
            if th_w - th_o - sin_b.asin() > 0.0 {
                return 0.0;
            }
        }
        let c = r.cos_bound(-v / d, sin_b, cos_b);
        self.strength * c / d2.max(radius * radius)
    }

    /// Importance of the node for the segment `o + t d`, `t ∈ [a, b]`, as equiangular
    /// sampling weighs a point light: `Φ ∫_a^b dt/(h² + (t − Δ)²) = Φ (θ_b − θ_a)/h`, with
    /// the box's centre for the light and `h` at least the box's half-diagonal.
    pub fn segment_importance(&self, o: Vec3, d: Vec3, (a, b): (f32, f32)) -> f32 {
        let centre = (self.lo + self.hi) * 0.5;
        let radius = (self.hi - self.lo).length() * 0.5;
        let delta = (centre - o).dot(d);
        let h = (centre - (o + d * delta)).length().max(radius).max(1e-6);
        let (th_a, th_b) = (((a - delta) / h).atan(), ((b - delta) / h).atan());
        (self.strength * (th_b - th_a) / h).max(0.0)
    }
}

#[derive(Clone, Debug)]
enum Node {
    /// One light: its index among the scene's lights.
    Leaf {
        light: usize,
    },
    Inner {
        left: u32,
        right: u32,
    },
}

/// A node of at most this many lights is weighed by the sum of its lights' exact
/// importances rather than by its bounds: near the leaves the choice is exact, and a
/// small node none of whose lights can reach the receiver weighs exactly 0 (a walk that
/// reaches a node whose two children weigh 0 finds no light).
pub const EXACT_SUBTREE: usize = 4;

/// The tree: nodes (root first), their bounds and parents, and each light's leaf.
#[derive(Clone, Debug)]
pub struct LightTree {
    nodes: Vec<Node>,
    bounds: Vec<NodeBounds>,
    parent: Vec<u32>,
    /// The lights below each node: `order[start..start + len]`.
    range: Vec<(u32, u32)>,
    /// The lights in leaf order.
    order: Vec<usize>,
    /// `leaf_of[light]`: the leaf node of a light in the tree, `u32::MAX` if not in it.
    leaf_of: Vec<u32>,
}

impl LightTree {
    /// Builds the tree over `lights` (index among the scene's lights, and its bounds),
    /// splitting at the median of the centres along the centres' widest axis;
    /// `light_count` is the number of the scene's lights. `None` without lights.
    pub fn build(lights: &[(usize, NodeBounds)], light_count: usize) -> Option<LightTree> {
        if lights.is_empty() {
            return None;
        }
        let mut tree = LightTree {
            nodes: Vec::new(),
            bounds: Vec::new(),
            parent: Vec::new(),
            range: Vec::new(),
            order: Vec::new(),
            leaf_of: vec![u32::MAX; light_count],
        };
        let mut items = lights.to_vec();
        tree.build_node(&mut items, 0, u32::MAX);
        tree.order = items.iter().map(|&(i, _)| i).collect();
        Some(tree)
    }

    fn build_node(&mut self, items: &mut [(usize, NodeBounds)], start: u32, parent: u32) -> u32 {
        let id = self.nodes.len() as u32;
        self.parent.push(parent);
        self.range.push((start, items.len() as u32));
        if let [(light, b)] = items {
            self.nodes.push(Node::Leaf { light: *light });
            self.bounds.push(*b);
            self.leaf_of[*light] = id;
            return id;
        }
        self.nodes.push(Node::Leaf { light: 0 });
        self.bounds.push(items[0].1);
        let centre = |b: &NodeBounds| (b.lo + b.hi) * 0.5;
        let (lo, hi) = items.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), (_, b)| (lo.min(centre(b)), hi.max(centre(b))),
        );
        let ext = hi - lo;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        items.sort_by(|a, b| centre(&a.1)[axis].total_cmp(&centre(&b.1)[axis]));
        let mid = items.len() / 2;
        let (l, r) = items.split_at_mut(mid);
        let left = self.build_node(l, start, id);
        let right = self.build_node(r, start + mid as u32, id);
        self.nodes[id as usize] = Node::Inner { left, right };
        self.bounds[id as usize] =
            NodeBounds::union(&self.bounds[left as usize], &self.bounds[right as usize]);
        id
    }

    /// The root's bounds.
    pub fn root(&self) -> &NodeBounds {
        &self.bounds[0]
    }

    /// Probability of taking `child` at its parent, given the importance `weigh` of nodes.
    fn branch_pdf(&self, child: u32, weigh: &impl Fn(&NodeBounds, Option<&[usize]>) -> f32) -> f32 {
        let parent = self.parent[child as usize];
        let Node::Inner { left, right } = self.nodes[parent as usize] else {
            return 1.0;
        };
        let sibling = if left == child { right } else { left };
        let (wc, ws) = (self.weight(child, weigh), self.weight(sibling, weigh));
        defensive_pdf(wc, wc + ws, (wc > 0.0) as u32 + (ws > 0.0) as u32)
    }

    /// `weigh` of node `n`, given its lights when there are at most [`EXACT_SUBTREE`].
    fn weight(&self, n: u32, weigh: &impl Fn(&NodeBounds, Option<&[usize]>) -> f32) -> f32 {
        let (start, len) = self.range[n as usize];
        let lights = (len as usize <= EXACT_SUBTREE)
            .then(|| &self.order[start as usize..(start + len) as usize]);
        weigh(&self.bounds[n as usize], lights)
    }

    /// Walks down from the root choosing children by `weigh` (of a node's bounds, and of
    /// its lights when they are few): (light, its probability);
    /// `None` when both children of a node have zero importance (no light below can
    /// reach the receiver).
    pub fn pick(
        &self,
        rng: &mut Rng,
        weigh: impl Fn(&NodeBounds, Option<&[usize]>) -> f32,
    ) -> Option<(usize, f32)> {
        let mut n = 0u32;
        let mut pdf = 1.0f32;
        loop {
            match self.nodes[n as usize] {
                Node::Leaf { light } => return Some((light, pdf)),
                Node::Inner { left, right } => {
                    let (wl, wr) = (self.weight(left, &weigh), self.weight(right, &weigh));
                    let positive = (wl > 0.0) as u32 + (wr > 0.0) as u32;
                    let pl = defensive_pdf(wl, wl + wr, positive);
                    let pr = defensive_pdf(wr, wl + wr, positive);
                    if pl + pr <= 0.0 || !(pl + pr).is_finite() {
                        return None;
                    }
                    if rng.uniform() * (pl + pr) < pl {
                        pdf *= pl;
                        n = left;
                    } else {
                        pdf *= pr;
                        n = right;
                    }
                }
            }
        }
    }

    /// The probability that [`pick`](Self::pick) with the same `weigh` chooses `light`
    /// (0 if it is not in the tree).
    pub fn pdf(&self, light: usize, weigh: impl Fn(&NodeBounds, Option<&[usize]>) -> f32) -> f32 {
        let Some(&leaf) = self.leaf_of.get(light) else {
            return 0.0;
        };
        if leaf == u32::MAX {
            return 0.0;
        }
        let mut n = leaf;
        let mut pdf = 1.0f32;
        while self.parent[n as usize] != u32::MAX {
            pdf *= self.branch_pdf(n, &weigh);
            n = self.parent[n as usize];
        }
        pdf
    }
}
