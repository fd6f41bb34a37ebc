//! A binary tree over records' bounding boxes: a sphere's box (centre ± radius =
//! longest axis) or a tighter box of the zone itself ([`SphereTree::build_boxes`]).
//!
//! Nodes split, once over capacity, on the x, y or z coordinate (at the node box's
//! centre) that gives the most balanced halves, as the thesis describes; a split that
//! leaves one side empty falls back to the median of the widest axis.

use glam::Vec3;

const LEAF: usize = 8;

/// A node of the flattened tree: its box, and either its two children (`leaf = false`,
/// indices `a`, `b` into the node array) or its items (`leaf = true`, the range
/// `a..b` of the item arrays).
#[derive(Clone, Copy, Debug)]
struct Node {
    lo: Vec3,
    hi: Vec3,
    leaf: bool,
    a: u32,
    b: u32,
}

/// The tree; it stores indices into the caller's record list. Nodes are one array
/// (root first) and the leaves' items, with their own boxes, are contiguous, so a query
/// walks memory in order and rejects an item by its box before the caller's test.
#[derive(Clone, Debug, Default)]
pub struct SphereTree {
    nodes: Vec<Node>,
    items: Vec<u32>,
    item_lo: Vec<Vec3>,
    item_hi: Vec<Vec3>,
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

/// Appends the subtree of `items` to `tree` and returns its node index.
fn build(tree: &mut SphereTree, mut items: Vec<u32>, c: &[Vec3], boxes: &[(Vec3, Vec3)]) -> u32 {
    let (lo, hi) = bounds(&items, boxes);
    let index = tree.nodes.len() as u32;
    if items.len() <= LEAF {
        let a = tree.items.len() as u32;
        for &i in &items {
            tree.items.push(i);
            tree.item_lo.push(boxes[i as usize].0);
            tree.item_hi.push(boxes[i as usize].1);
        }
        let b = tree.items.len() as u32;
        tree.nodes.push(Node {
            lo,
            hi,
            leaf: true,
            a,
            b,
        });
        return index;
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
    tree.nodes.push(Node {
        lo,
        hi,
        leaf: false,
        a: 0,
        b: 0,
    });
    let a = build(tree, left, c, boxes);
    let b = build(tree, right, c, boxes);
    tree.nodes[index as usize].a = a;
    tree.nodes[index as usize].b = b;
    index
}

/// The traversal stack of a query (node indices), on the call stack (queries run
/// millions of times per render: no heap allocation); spills to a `Vec` past 64
/// pending nodes, which a tree of 2^32 items split on centres can need only when
/// degenerate.
struct NodeStack {
    fixed: [u32; 64],
    len: usize,
    spill: Vec<u32>,
}

impl NodeStack {
    #[inline]
    fn new(root: u32) -> Self {
        let mut fixed = [0; 64];
        fixed[0] = root;
        Self {
            fixed,
            len: 1,
            spill: Vec::new(),
        }
    }

    #[inline]
    fn push(&mut self, n: u32) {
        if self.len < self.fixed.len() {
            self.fixed[self.len] = n;
            self.len += 1;
        } else {
            self.spill.push(n);
        }
    }

    #[inline]
    fn pop(&mut self) -> Option<u32> {
        if let Some(n) = self.spill.pop() {
            return Some(n);
        }
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        Some(self.fixed[self.len])
    }
}

/// Whether the segment `o + t d`, t ∈ [t0, t1], meets box [lo, hi] (touching counts).
#[inline]
fn segment_hits_box(o: Vec3, inv_d: Vec3, t0: f32, t1: f32, lo: Vec3, hi: Vec3) -> bool {
    let (a, b) = crate::ray::box_span(o, inv_d, lo, hi, t0, t1);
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
        let mut tree = Self::default();
        if !c.is_empty() {
            build(&mut tree, (0..c.len() as u32).collect(), c, boxes);
        }
        tree
    }

    /// Calls `f(i)` for every item in a leaf whose box the segment crosses (candidates;
    /// the caller tests the item itself).
    pub fn segment(&self, o: Vec3, d: Vec3, t0: f32, t1: f32, mut f: impl FnMut(u32)) {
        if self.nodes.is_empty() {
            return;
        }
        let inv = Vec3::new(1.0 / d.x, 1.0 / d.y, 1.0 / d.z);
        let mut stack = NodeStack::new(0);
        while let Some(n) = stack.pop() {
            let n = &self.nodes[n as usize];
            if !segment_hits_box(o, inv, t0, t1, n.lo, n.hi) {
                continue;
            }
            if n.leaf {
                self.items[n.a as usize..n.b as usize]
                    .iter()
                    .for_each(|&i| f(i));
            } else {
                stack.push(n.a);
                stack.push(n.b);
            }
        }
    }

    /// Calls `f(i)` for every item whose box contains `p` (candidates).
    pub fn point(&self, p: Vec3, mut f: impl FnMut(u32)) {
        if self.nodes.is_empty() {
            return;
        }
        let mut stack = NodeStack::new(0);
        while let Some(n) = stack.pop() {
            let n = &self.nodes[n as usize];
            if p.cmplt(n.lo).any() || p.cmpgt(n.hi).any() {
                continue;
            }
            if n.leaf {
                let r = n.a as usize..n.b as usize;
                for ((&i, lo), hi) in self.items[r.clone()]
                    .iter()
                    .zip(&self.item_lo[r.clone()])
                    .zip(&self.item_hi[r])
                {
                    if p.cmpge(*lo).all() && p.cmple(*hi).all() {
                        f(i);
                    }
                }
            } else {
                stack.push(n.a);
                stack.push(n.b);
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
        let mut s = NodeStack::new(0);
        for n in 1..200u32 {
            s.push(n);
        }
        for expect in (0..200u32).rev() {
            assert_eq!(s.pop(), Some(expect));
        }
        assert!(s.pop().is_none());
    }
}
