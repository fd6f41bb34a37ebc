//! A binary tree over records' bounding boxes: a sphere's box (centre ± radius =
//! longest axis) or a tighter box of the zone itself ([`SphereTree::build_boxes`]).
//!
//! Nodes split, once over capacity, on the x, y or z coordinate (at the node box's
//! centre) that gives the most balanced halves, as the thesis describes; a split that
//! leaves one side empty falls back to the median of the widest axis.

use glam::Vec3;

const LEAF: usize = 8;

#[derive(Clone, Debug)]
enum Node {
    Leaf {
        lo: Vec3,
        hi: Vec3,
        items: Vec<u32>,
    },
    Inner {
        lo: Vec3,
        hi: Vec3,
        children: [Box<Node>; 2],
    },
}

/// The tree; it stores indices into the caller's record list.
#[derive(Clone, Debug, Default)]
pub struct SphereTree {
    root: Option<Node>,
}

fn bounds(items: &[u32], boxes: &[(Vec3, Vec3)]) -> (Vec3, Vec3) {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for &i in items {
        lo = lo.min(boxes[i as usize].0);
        hi = hi.max(boxes[i as usize].1);
    }
    (lo, hi)
}

fn build(mut items: Vec<u32>, c: &[Vec3], boxes: &[(Vec3, Vec3)]) -> Node {
    let (lo, hi) = bounds(&items, boxes);
    if items.len() <= LEAF {
        return Node::Leaf { lo, hi, items };
    }
    let mid = (lo + hi) * 0.5;
    let mut best = (usize::MAX, 0usize);
    for a in 0..3 {
        let left = items.iter().filter(|&&i| c[i as usize][a] < mid[a]).count();
        let imbalance = left.abs_diff(items.len() - left);
        if left > 0 && left < items.len() && imbalance < best.0 {
            best = (imbalance, a);
        }
    }
    let (left, right): (Vec<u32>, Vec<u32>) = if best.0 != usize::MAX {
        let a = best.1;
        items.iter().partition(|&&i| c[i as usize][a] < mid[a])
    } else {
        let ext = hi - lo;
        let a = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        items.sort_by(|&x, &y| {
            c[x as usize][a]
                .total_cmp(&c[y as usize][a])
                .then(x.cmp(&y))
        });
        let right = items.split_off(items.len() / 2);
        (items, right)
    };
    Node::Inner {
        lo,
        hi,
        children: [
            Box::new(build(left, c, boxes)),
            Box::new(build(right, c, boxes)),
        ],
    }
}

/// The traversal stack of a query, on the call stack (queries run millions of times
/// per render: no heap allocation); spills to a `Vec` past 64 pending nodes, which a
/// tree of 2^32 items split on centres can need only when degenerate.
struct NodeStack<'a> {
    fixed: [Option<&'a Node>; 64],
    len: usize,
    spill: Vec<&'a Node>,
}

impl<'a> NodeStack<'a> {
    #[inline]
    fn new(root: &'a Node) -> Self {
        let mut fixed = [None; 64];
        fixed[0] = Some(root);
        Self {
            fixed,
            len: 1,
            spill: Vec::new(),
        }
    }

    #[inline]
    fn push(&mut self, n: &'a Node) {
        if self.len < self.fixed.len() {
            self.fixed[self.len] = Some(n);
            self.len += 1;
        } else {
            self.spill.push(n);
        }
    }

    #[inline]
    fn pop(&mut self) -> Option<&'a Node> {
        if let Some(n) = self.spill.pop() {
            return Some(n);
        }
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        self.fixed[self.len]
    }
}

/// Whether the segment `o + t d`, t ∈ [t0, t1], meets box [lo, hi] (touching counts).
#[inline]
fn segment_hits_box(o: Vec3, inv_d: Vec3, t0: f32, t1: f32, lo: Vec3, hi: Vec3) -> bool {
    let (a, b) = super::coverage::box_span(o, inv_d, lo, hi, t0, t1);
    a <= b
}

impl SphereTree {
    /// Builds the tree over spheres (centres `c`, radii `r`).
    pub fn build(c: &[Vec3], r: &[f32]) -> Self {
        let boxes: Vec<(Vec3, Vec3)> = c
            .iter()
            .zip(r)
            .map(|(&c, &r)| (c - Vec3::splat(r), c + Vec3::splat(r)))
            .collect();
        Self::build_boxes(c, &boxes)
    }

    /// Builds the tree over items with centres `c` (which the splits sort) and
    /// bounding boxes `boxes` (which the queries test).
    pub fn build_boxes(c: &[Vec3], boxes: &[(Vec3, Vec3)]) -> Self {
        debug_assert_eq!(c.len(), boxes.len());
        if c.is_empty() {
            return Self { root: None };
        }
        Self {
            root: Some(build((0..c.len() as u32).collect(), c, boxes)),
        }
    }

    /// Calls `f(i)` for every item whose box the segment crosses (candidates; the
    /// caller tests the item itself).
    pub fn segment(&self, o: Vec3, d: Vec3, t0: f32, t1: f32, mut f: impl FnMut(u32)) {
        let Some(root) = &self.root else { return };
        let inv = Vec3::new(1.0 / d.x, 1.0 / d.y, 1.0 / d.z);
        let mut stack = NodeStack::new(root);
        while let Some(n) = stack.pop() {
            match n {
                Node::Leaf { lo, hi, items } => {
                    if segment_hits_box(o, inv, t0, t1, *lo, *hi) {
                        items.iter().for_each(|&i| f(i));
                    }
                }
                Node::Inner { lo, hi, children } => {
                    if segment_hits_box(o, inv, t0, t1, *lo, *hi) {
                        stack.push(&children[0]);
                        stack.push(&children[1]);
                    }
                }
            }
        }
    }

    /// Calls `f(i)` for every item whose box contains `p` (candidates).
    pub fn point(&self, p: Vec3, mut f: impl FnMut(u32)) {
        let Some(root) = &self.root else { return };
        let mut stack = NodeStack::new(root);
        while let Some(n) = stack.pop() {
            let (lo, hi) = match n {
                Node::Leaf { lo, hi, .. } | Node::Inner { lo, hi, .. } => (*lo, *hi),
            };
            if p.cmplt(lo).any() || p.cmpgt(hi).any() {
                continue;
            }
            match n {
                Node::Leaf { items, .. } => items.iter().for_each(|&i| f(i)),
                Node::Inner { children, .. } => {
                    stack.push(&children[0]);
                    stack.push(&children[1]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fixed part and the spill behave as one LIFO stack past 64 entries.
    #[test]
    fn node_stack_is_last_in_first_out_past_its_fixed_part() {
        let nodes: Vec<Node> = (0..200)
            .map(|i| Node::Leaf {
                lo: Vec3::ZERO,
                hi: Vec3::ZERO,
                items: vec![i],
            })
            .collect();
        let mut s = NodeStack::new(&nodes[0]);
        for n in &nodes[1..] {
            s.push(n);
        }
        for expect in (0..200u32).rev() {
            match s.pop() {
                Some(Node::Leaf { items, .. }) => assert_eq!(items[0], expect),
                _ => panic!("missing {expect}"),
            }
        }
        assert!(s.pop().is_none());
    }
}
