//! The majorant structure of a medium: an octree of σ_t bounds whose leaves are sized
//! by the medium's optical structure, not by its voxel count, and the walk that visits
//! a ray's constant-majorant segments through it.
//!
//! Build (in the density grid's lookup index space, after the voxel-centre shift):
//! - Level 0 is a dense grid of cells of `F` voxels (4, doubled while the box would hold
//!   more than 8 M cells). Each cell gathers, over the `(F+1)³` voxels that trilinear
//!   interpolation reads inside it (the cell dilated by one voxel on the high side), the
//!   max, min and sum of the density and whether the emission grid is non-zero there.
//!   Bricks (OpenVDB leaves) of equal origin z form a slab; slabs far enough apart reach
//!   disjoint z-planes of cells, so they are taken in a few phases, the slabs of one
//!   phase in parallel, each reducing its bricks' 512 values over the cells that read
//!   them and merging the results straight into its planes in a fixed order (phase,
//!   slab, brick), so the tree is the same at any thread count. Tiles add their constant analytically; reads that
//!   fall in no brick nor tile read the background.
//! - Level ℓ + 1 merges 2×2×2 cells of level ℓ (max of maxima, min of minima, sum of
//!   sums), up to a top level of at most [`TOP_CELLS`] cells per axis.
//! - A node of edge `a` (world length) with majorant σ̄ and residual bound μ costs a ray
//!   that crosses it, in expectation over uniformly distributed lines (mean chord
//!   `2a/3`), `C_leaf = C_STEP + C_LOOKUP · (2a/3)(σ̄ + μ)`: one traversal step, and
//!   the tentative collisions of delta tracking (rate σ̄) and of residual ratio tracking
//!   (rate μ). Split into its 8 children, each of which a line through the parent
//!   crosses with probability `S_child/S_parent = 1/4`, it costs
//!   `C_split = Σ_children C(child)/4`. Bottom-up, `C(node) = min(C_leaf, C_split)` and a
//!   node is split where `C_split < C_leaf`. For a smooth field the saving of a split
//!   falls as `a²|∇σ_t|`, so the leaves stop refining at the field's own length scale:
//!   a ray crosses about as many leaves in an upsampled copy of a grid as in the original.
//!
//! Every node's majorant bounds σ_t over the whole node (it is the max over the cells it
//! contains), so delta tracking and ratio tracking stay unbiased at any leaf size.

use crate::volume::{BRICK, ScalarGrid};
use glam::{IVec3, Vec3};
use rayon::prelude::*;

/// Cost of one traversal step (point location, slab test, callback), the unit.
const C_STEP: f32 = 1.0;
/// Cost of one tentative collision (a trilinear lookup and a random number) in steps.
const C_LOOKUP: f32 = 2.0;
/// The top level has at most this many cells along each axis.
const TOP_CELLS: i32 = 4;
/// Level 0 holds at most this many cells (its cell edge doubles until it does).
const MAX_FINE_CELLS: i64 = 8_000_000;

/// How a tentative-collision callback wants the walk to go on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Walk {
    Continue,
    Stop,
}

/// One octree node: the bounds of σ_t (max over channels) over its box, and its first
/// child (`0` for a leaf; the 8 children are consecutive, octant `x | y<<1 | z<<2`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Node {
    majorant: f32,
    /// The control extinction σ_c of residual ratio tracking: the mean of σ_t (over the
    /// channels and the voxels trilinear interpolation reads in the node), clamped to the
    /// node's bounds.
    control: f32,
    /// The bound μ of the residual: `max(σ_max − σ_c, σ_c − σ_min)`, σ_max and σ_min the
    /// density's bounds of σ_t in the node (over channels and voxels).
    residual: f32,
    child: u32,
}

/// The majorant octree (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct MajorantTree {
    /// Lookup index of level-0 cell (0,0,0)'s low corner.
    base: IVec3,
    /// Edge of a level-0 cell in voxels.
    cell: i32,
    /// Level-0 cells per axis.
    dims: IVec3,
    /// Level of the roots: a root covers `2^top` level-0 cells per axis.
    top: u32,
    /// Roots per axis.
    top_dims: IVec3,
    /// Roots first (x fastest), then children.
    nodes: Vec<Node>,
}

/// The gathered density of one cell of a level.
#[derive(Clone, Copy, Debug)]
struct Stat {
    vmax: f32,
    vmin: f32,
    sum: f32,
    /// Voxel reads covered by bricks and tiles (the rest read the background).
    count: u32,
    emissive: bool,
}

impl Stat {
    const EMPTY: Stat = Stat {
        vmax: f32::NEG_INFINITY,
        vmin: f32::INFINITY,
        sum: 0.0,
        count: 0,
        emissive: false,
    };

    fn merge(&mut self, o: &Stat) {
        self.vmax = self.vmax.max(o.vmax);
        self.vmin = self.vmin.min(o.vmin);
        self.sum += o.sum;
        self.count += o.count;
        self.emissive |= o.emissive;
    }
}

/// `⌊a/b⌋` for `b > 0`.
#[inline]
fn div_floor(a: i32, b: i32) -> i32 {
    a.div_euclid(b)
}

/// The optical coefficients the tree bounds: σ_t = k·max(v, 0) per channel.
pub struct Scales {
    /// Largest, smallest and mean σ_t per unit density over the channels.
    pub k_max: f32,
    pub k_min: f32,
    pub k_mean: f32,
    /// The majorant's floor where the emission grid is non-zero (0 for none).
    pub emission_floor: f32,
}

impl MajorantTree {
    /// An empty tree (no node; every walk visits nothing).
    fn empty() -> Self {
        MajorantTree {
            base: IVec3::ZERO,
            cell: 1,
            dims: IVec3::ZERO,
            top: 0,
            top_dims: IVec3::ZERO,
            nodes: Vec::new(),
        }
    }

    /// Builds the tree of `density` (and of `emission`'s support, raised to
    /// `scales.emission_floor`) over the box where the field can be non-zero: lookup
    /// index `u` in `(lo − 1, hi + 1)` with `lo..=hi` the active index bounds.
    pub fn build(density: &ScalarGrid, emission: Option<&ScalarGrid>, scales: &Scales) -> Self {
        let mut lo = IVec3::splat(i32::MAX);
        let mut hi = IVec3::splat(i32::MIN);
        for (a, b) in [
            density.active_index_bounds(),
            emission.and_then(|e| e.active_index_bounds()),
        ]
        .into_iter()
        .flatten()
        {
            lo = lo.min(a);
            hi = hi.max(b);
        }
        if lo.x > hi.x {
            return Self::empty();
        }
        let base = lo - IVec3::ONE;
        let extent = hi + IVec3::ONE - base;
        let mut cell = 4;
        while {
            let d = (extent + IVec3::splat(cell - 1)) / cell;
            (d.x as i64) * (d.y as i64) * (d.z as i64) > MAX_FINE_CELLS
        } {
            cell *= 2;
        }
        let dims = (extent + IVec3::splat(cell - 1)) / cell;
        let reads = ((cell + 1) as u32).pow(3);
        let mut fine = vec![Stat::EMPTY; (dims.x * dims.y * dims.z) as usize];
        gather(&mut fine, density, base, cell, dims, false);
        if let Some(e) = emission
            && scales.emission_floor > 0.0
        {
            gather(&mut fine, e, base, cell, dims, true);
        }
        // Reads outside every brick and tile see the background.
        let bg = density.background();
        let ebg = emission.map_or(0.0, |e| e.background());
        fine.par_iter_mut().for_each(|s| {
            let rest = reads - s.count.min(reads);
            if rest > 0 {
                s.vmax = s.vmax.max(bg);
                s.vmin = s.vmin.min(bg);
                s.sum += bg.max(0.0) * rest as f32;
            }
            // A positive emission background is emission everywhere in the box.
            s.emissive |= ebg > 0.0 && scales.emission_floor > 0.0;
            s.count = reads;
        });
        // The pyramid: level ℓ + 1 merges 2×2×2 cells of level ℓ.
        let mut levels = vec![(dims, fine)];
        loop {
            let (d, stats) = levels.last().unwrap();
            if d.max_element() <= TOP_CELLS {
                break;
            }
            let nd = (*d + IVec3::ONE) / 2;
            let mut next = vec![Stat::EMPTY; (nd.x * nd.y * nd.z) as usize];
            next.par_chunks_mut((nd.x * nd.y) as usize)
                .enumerate()
                .for_each(|(z, slab)| {
                    let z = z as i32;
                    for y in 0..nd.y {
                        for x in 0..nd.x {
                            let s = &mut slab[(y * nd.x + x) as usize];
                            for n in 0..8 {
                                let c = IVec3::new(
                                    2 * x + (n & 1),
                                    2 * y + (n >> 1 & 1),
                                    2 * z + (n >> 2),
                                );
                                if c.cmplt(*d).all() {
                                    s.merge(&stats[((c.z * d.y + c.y) * d.x + c.x) as usize]);
                                }
                            }
                        }
                    }
                });
            levels.push((nd, next));
        }
        let top = (levels.len() - 1) as u32;
        // Bottom-up costs: C(node) = min(C_leaf, Σ C(child)/4); split where smaller.
        let voxel = density.transform().voxel_size().element_sum() as f32 / 3.0;
        let node_of = |s: &Stat| -> Node {
            if s.count == 0 {
                return Node::default();
            }
            let sigma_max = scales.k_max * s.vmax.max(0.0);
            let sigma_min = (scales.k_min * s.vmin.max(0.0)).min(sigma_max);
            let control = (scales.k_mean * (s.sum / s.count as f32)).clamp(sigma_min, sigma_max);
            let mut majorant = sigma_max;
            if s.emissive {
                majorant = majorant.max(scales.emission_floor);
            }
            Node {
                majorant,
                control,
                residual: (sigma_max - control).max(control - sigma_min),
                child: 0,
            }
        };
        let mut costs: Vec<Vec<f32>> = Vec::with_capacity(levels.len());
        let mut split: Vec<Vec<bool>> = Vec::with_capacity(levels.len());
        for (l, (d, stats)) in levels.iter().enumerate() {
            let a = voxel * (cell << l) as f32;
            let leaf_cost = |s: &Stat| {
                let n = node_of(s);
                C_STEP + C_LOOKUP * (2.0 / 3.0) * a * (n.majorant + n.residual)
            };
            if l == 0 {
                costs.push(stats.par_iter().map(leaf_cost).collect());
                split.push(vec![false; stats.len()]);
                continue;
            }
            let (pd, pc) = (levels[l - 1].0, &costs[l - 1]);
            let (c, s): (Vec<f32>, Vec<bool>) = (0..stats.len())
                .into_par_iter()
                .map(|i| {
                    let i = i as i32;
                    let p = IVec3::new(i % d.x, i / d.x % d.y, i / (d.x * d.y));
                    let mut children = 0.0;
                    for n in 0..8 {
                        let c = 2 * p + IVec3::new(n & 1, n >> 1 & 1, n >> 2);
                        if c.cmplt(pd).all() {
                            children += pc[((c.z * pd.y + c.y) * pd.x + c.x) as usize];
                        }
                    }
                    let children = children / 4.0;
                    let leaf = leaf_cost(&stats[i as usize]);
                    if children < leaf {
                        (children, true)
                    } else {
                        (leaf, false)
                    }
                })
                .unzip();
            costs.push(c);
            split.push(s);
        }
        drop(costs);
        // The octree, breadth first: roots, then each split node's 8 children.
        let (top_dims, top_stats) = &levels[top as usize];
        let mut nodes: Vec<Node> = top_stats.iter().map(node_of).collect();
        // (node index, level, cell at that level)
        let mut queue: std::collections::VecDeque<(usize, u32, IVec3)> = (0..nodes.len())
            .map(|i| {
                let i32i = i as i32;
                let d = *top_dims;
                (
                    i,
                    top,
                    IVec3::new(i32i % d.x, i32i / d.x % d.y, i32i / (d.x * d.y)),
                )
            })
            .collect();
        while let Some((n, l, c)) = queue.pop_front() {
            let d = levels[l as usize].0;
            if l == 0 || !split[l as usize][((c.z * d.y + c.y) * d.x + c.x) as usize] {
                continue;
            }
            let first = nodes.len();
            nodes[n].child = first as u32;
            let (cd, cs) = &levels[l as usize - 1];
            for o in 0..8 {
                let cc = 2 * c + IVec3::new(o & 1, o >> 1 & 1, o >> 2);
                // Children beyond the level's dims lie outside the box no walk enters.
                if cc.cmplt(*cd).all() {
                    nodes.push(node_of(&cs[((cc.z * cd.y + cc.y) * cd.x + cc.x) as usize]));
                    queue.push_back((first + o as usize, l - 1, cc));
                } else {
                    nodes.push(Node::default());
                }
            }
        }
        MajorantTree {
            base,
            cell,
            dims,
            top,
            top_dims: *top_dims,
            nodes,
        }
    }

    /// True when no node has a positive majorant.
    pub fn is_empty(&self) -> bool {
        self.nodes.iter().all(|n| n.majorant <= 0.0)
    }

    /// The lookup index box `[lo, hi]` the tree covers, or `None` when it has no node.
    pub fn index_box(&self) -> Option<(IVec3, IVec3)> {
        if self.nodes.is_empty() {
            return None;
        }
        Some((self.base, self.base + self.dims * self.cell))
    }

    /// The largest majorant of any node: a bound on σ_t over the whole grid (0 when
    /// empty).
    pub fn max_majorant(&self) -> f32 {
        self.nodes.iter().map(|n| n.majorant).fold(0.0, f32::max)
    }

    /// Number of leaves (nodes without children), for diagnostics.
    pub fn leaf_count(&self) -> usize {
        self.nodes.iter().filter(|n| n.child == 0).count()
    }

    /// The leaf holding lookup index `u` (clamped into the tree's box): its majorant,
    /// control and residual, and its lookup index box `[lo, hi)`.
    pub fn leaf_at(&self, u: Vec3) -> Option<(f32, f32, f32, Vec3, Vec3)> {
        if self.nodes.is_empty() {
            return None;
        }
        let g = (u - self.base.as_vec3()) / self.cell as f32;
        let q = g
            .floor()
            .as_ivec3()
            .clamp(IVec3::ZERO, self.dims - IVec3::ONE);
        let (n, l) = self.locate(q);
        let lo = (q >> l) << l;
        let lo_u = self.base.as_vec3() + (lo * self.cell).as_vec3();
        let hi_u = lo_u + Vec3::splat((self.cell << l) as f32);
        Some((n.majorant, n.control, n.residual, lo_u, hi_u))
    }

    /// The leaf holding level-0 cell `q` and its level.
    #[inline]
    fn locate(&self, q: IVec3) -> (&Node, u32) {
        let r = q >> self.top;
        let d = self.top_dims;
        let mut n = &self.nodes[((r.z * d.y + r.y) * d.x + r.x) as usize];
        let mut l = self.top;
        while n.child != 0 {
            l -= 1;
            let b = (q >> l) & IVec3::ONE;
            n = &self.nodes[n.child as usize + (b.x | b.y << 1 | b.z << 2) as usize];
        }
        (n, l)
    }

    /// Visits the leaves crossed by the ray `u(t) = uo + t·ud` (lookup index space) over
    /// `[t0, t1]` in order: `f(t_start, t_end, σ̄, σ_c, μ)`; stops early when `f` returns
    /// [`Walk::Stop`].
    ///
    /// From the leaf holding the current point, the exit is the nearest of the leaf box's
    /// three faces ahead of the ray; the next leaf is the one holding the level-0 cell just
    /// across that face (the other two coordinates of the exit point, clamped into the
    /// box), so the walk moves along every axis only in the ray's direction and ends after
    /// at most `dims.x + dims.y + dims.z` leaves.
    pub fn walk(
        &self,
        uo: Vec3,
        ud: Vec3,
        t0: f32,
        t1: f32,
        mut f: impl FnMut(f32, f32, f32, f32, f32) -> Walk,
    ) {
        if self.nodes.is_empty() || t1 <= t0 {
            return;
        }
        let cell = self.cell as f32;
        let go = (uo - self.base.as_vec3()) / cell;
        let gd = ud / cell;
        let dims = self.dims.as_vec3();
        let mut ta = t0;
        let mut tb = t1;
        let mut inv = Vec3::ZERO;
        for a in 0..3 {
            if gd[a] == 0.0 {
                if go[a] < 0.0 || go[a] >= dims[a] {
                    return;
                }
            } else {
                inv[a] = 1.0 / gd[a];
                let (mut n, mut x) = ((0.0 - go[a]) * inv[a], (dims[a] - go[a]) * inv[a]);
                if n > x {
                    std::mem::swap(&mut n, &mut x);
                }
                ta = ta.max(n);
                tb = tb.min(x);
            }
        }
        if ta >= tb {
            return;
        }
        let mut q = (go + gd * ta)
            .floor()
            .as_ivec3()
            .clamp(IVec3::ZERO, self.dims - IVec3::ONE);
        let mut t = ta;
        let budget = (self.dims.x + self.dims.y + self.dims.z + 3) as usize;
        for _ in 0..budget {
            let (n, l) = self.locate(q);
            let lo = (q >> l) << l;
            let hi = lo + IVec3::splat(1 << l);
            let mut t_exit = f32::INFINITY;
            let mut axis = 0;
            for a in 0..3 {
                let te = if gd[a] > 0.0 {
                    (hi[a] as f32 - go[a]) * inv[a]
                } else if gd[a] < 0.0 {
                    (lo[a] as f32 - go[a]) * inv[a]
                } else {
                    continue;
                };
                if te < t_exit {
                    t_exit = te;
                    axis = a;
                }
            }
            let t_end = t_exit.min(tb);
            if t_end > t && f(t, t_end, n.majorant, n.control, n.residual) == Walk::Stop {
                return;
            }
            if t_exit >= tb {
                return;
            }
            t = t.max(t_exit);
            let p = go + gd * t_exit;
            for b in 0..3 {
                q[b] = if b == axis {
                    if gd[b] > 0.0 { hi[b] } else { lo[b] - 1 }
                } else {
                    (p[b].floor() as i32).clamp(lo[b], hi[b] - 1)
                };
            }
            if q[axis] < 0 || q[axis] >= self.dims[axis] {
                return;
            }
        }
    }
}

/// At most this many level-0 cells along an axis read one brick: cells are at least 4
/// voxels, and a cell reads `F + 1` voxels, so a brick's 8 voxels reach 3 cells at most.
const MAX_SPAN: usize = 3;

/// The [`Stat`] (max, min, sum of `max(v, 0)`, count) of each of a brick's cells: cell
/// `(cx, cy, cz)` (`n` per axis) reads the voxels whose in-brick offsets along axis `a`
/// are `ranges[a][c_a]` (inclusive); result index `(cz·ny + cy)·nx + cx`.
///
/// Separable, as the max, min and sum of a box are those of its rows': rows along z
/// first (the brick transposed, x and z swapped, so that its 64 rows are reduced side by
/// side and the rows of one y are contiguous in x), then along y, then along x, each sum
/// accumulated in increasing coordinate order; the count is the product of the three
/// range lengths.
fn reduce_brick(
    values: &[f32],
    ranges: &[[(usize, usize); MAX_SPAN]; 3],
    n: [usize; 3],
) -> [Stat; MAX_SPAN * MAX_SPAN * MAX_SPAN] {
    debug_assert!(n.iter().all(|&k| (1..=MAX_SPAN).contains(&k)));
    let values: &[f32; 512] = values.try_into().expect("512 values per brick");
    // t[z·64 + r], row r = y·8 + x.
    let mut t = [0f32; 512];
    for x in 0..8 {
        for y in 0..8 {
            for z in 0..8 {
                t[z * 64 + y * 8 + x] = values[x * 64 + y * 8 + z];
            }
        }
    }
    // Along z: per cell cz and row r.
    let mut zmax = [[f32::NEG_INFINITY; 64]; MAX_SPAN];
    let mut zmin = [[f32::INFINITY; 64]; MAX_SPAN];
    let mut zsum = [[0f32; 64]; MAX_SPAN];
    for cz in 0..n[2] {
        let (l, h) = ranges[2][cz];
        for z in l..=h {
            let plane = &t[z * 64..z * 64 + 64];
            let (mx, mn, sm) = (&mut zmax[cz], &mut zmin[cz], &mut zsum[cz]);
            for r in 0..64 {
                let v = plane[r];
                mx[r] = mx[r].max(v);
                mn[r] = mn[r].min(v);
                sm[r] += v.max(0.0);
            }
        }
    }
    // Along y: per cell (cy, cz) and x.
    let mut ymax = [[[f32::NEG_INFINITY; 8]; MAX_SPAN]; MAX_SPAN];
    let mut ymin = [[[f32::INFINITY; 8]; MAX_SPAN]; MAX_SPAN];
    let mut ysum = [[[0f32; 8]; MAX_SPAN]; MAX_SPAN];
    for cy in 0..n[1] {
        let (l, h) = ranges[1][cy];
        for cz in 0..n[2] {
            let (mx, mn, sm) = (&mut ymax[cy][cz], &mut ymin[cy][cz], &mut ysum[cy][cz]);
            for y in l..=h {
                let (zx, zn, zs) = (
                    &zmax[cz][y * 8..y * 8 + 8],
                    &zmin[cz][y * 8..y * 8 + 8],
                    &zsum[cz][y * 8..y * 8 + 8],
                );
                for x in 0..8 {
                    mx[x] = mx[x].max(zx[x]);
                    mn[x] = mn[x].min(zn[x]);
                    sm[x] += zs[x];
                }
            }
        }
    }
    // Along x.
    let mut out = [Stat::EMPTY; MAX_SPAN * MAX_SPAN * MAX_SPAN];
    let len = |(l, h): (usize, usize)| (h - l + 1) as u32;
    for cz in 0..n[2] {
        for cy in 0..n[1] {
            for cx in 0..n[0] {
                let (l, h) = ranges[0][cx];
                let s = &mut out[(cz * n[1] + cy) * n[0] + cx];
                for x in l..=h {
                    s.vmax = s.vmax.max(ymax[cy][cz][x]);
                    s.vmin = s.vmin.min(ymin[cy][cz][x]);
                    s.sum += ysum[cy][cz][x];
                }
                s.count = len(ranges[0][cx]) * len(ranges[1][cy]) * len(ranges[2][cz]);
            }
        }
    }
    out
}

/// The level-0 cells `c_lo..=c_hi` (along one axis, unclamped) that read a brick whose
/// origin is at `o` along it: cell `c` reads voxels `base + c·F ..= base + (c+1)·F`.
fn span(o: i32, base: i32, cell: i32) -> (i32, i32) {
    (
        div_floor(o - base - 1, cell),
        div_floor(o + BRICK - 1 - base, cell),
    )
}

/// The bricks' part of [`gather`] (see there).
fn gather_bricks(
    fine: &mut [Stat],
    grid: &ScalarGrid,
    base: IVec3,
    cell: i32,
    dims: IVec3,
    emissive: bool,
) {
    let bricks = grid.brick_count();
    let span = |o: IVec3, a: usize| span(o[a], base[a], cell);
    // Slabs of bricks by origin z, from the lowest.
    let z0 = (0..bricks)
        .map(|b| grid.brick_origin(b).z)
        .min()
        .expect("bricks");
    let mut slabs: Vec<Vec<u32>> = Vec::new();
    for b in 0..bricks {
        let k = ((grid.brick_origin(b).z - z0) / BRICK) as usize;
        if k >= slabs.len() {
            slabs.resize_with(k + 1, Vec::new);
        }
        slabs[k].push(b as u32);
    }
    let plane = (dims.x * dims.y) as usize;
    let phases = (cell / BRICK + 2) as usize;
    for phase in 0..phases {
        // The planes each slab of this phase reaches, carved out of `fine` in order.
        let mut rest: &mut [Stat] = fine;
        let mut at = 0i32;
        let mut tasks: Vec<(&[u32], i32, &mut [Stat])> = Vec::new();
        for (k, list) in slabs.iter().enumerate().skip(phase).step_by(phases) {
            if list.is_empty() {
                continue;
            }
            let (lo, hi) = span(IVec3::new(0, 0, z0 + k as i32 * BRICK), 2);
            let (lo, hi) = (lo.max(0), hi.min(dims.z - 1));
            if lo > hi {
                continue;
            }
            assert!(lo >= at, "slabs of one phase reach disjoint planes");
            let skip = std::mem::take(&mut rest)
                .split_at_mut((lo - at) as usize * plane)
                .1;
            let (mine, after) = skip.split_at_mut((hi - lo + 1) as usize * plane);
            tasks.push((list, lo, mine));
            rest = after;
            at = hi + 1;
        }
        tasks.into_par_iter().for_each(|(list, lo, planes)| {
            for &b in list {
                let b = b as usize;
                let o = grid.brick_origin(b);
                let (c_lo, c_hi): (IVec3, IVec3) = {
                    let (x, y, z) = (span(o, 0), span(o, 1), span(o, 2));
                    (IVec3::new(x.0, y.0, z.0), IVec3::new(x.1, y.1, z.1))
                };
                let n = c_hi - c_lo + IVec3::ONE;
                let nu = n.as_uvec3();
                let n3 = [nu.x as usize, nu.y as usize, nu.z as usize];
                // Per axis, the voxel offsets `lo..=hi` (within the brick) local cell i reads.
                let mut ranges = [[(0usize, 0usize); MAX_SPAN]; 3];
                for (a, r) in ranges.iter_mut().enumerate() {
                    for (i, slot) in r.iter_mut().enumerate().take(n3[a]) {
                        let r0 = base[a] + (c_lo[a] + i as i32) * cell - o[a];
                        *slot = (r0.max(0) as usize, (r0 + cell).min(BRICK - 1) as usize);
                    }
                }
                let local = reduce_brick(grid.brick_values(b), &ranges, n3);
                let mut stats = local.iter();
                for z in c_lo.z..=c_hi.z {
                    for y in c_lo.y..=c_hi.y {
                        for x in c_lo.x..=c_hi.x {
                            let s = stats.next().expect("n.x·n.y·n.z cells");
                            let c = IVec3::new(x, y, z);
                            if !(c.cmpge(IVec3::ZERO).all() && c.cmplt(dims).all()) {
                                continue;
                            }
                            let i = (z - lo) as usize * plane + (y * dims.x + x) as usize;
                            let target = &mut planes[i];
                            if emissive {
                                target.emissive |= s.count > 0 && s.vmax > 0.0;
                            } else {
                                target.merge(s);
                            }
                        }
                    }
                }
            }
        });
    }
}

/// Adds every brick and tile of `grid` to the level-0 cells that read them: voxel `v` is
/// read by cell `c` (per axis) when `base + c·F ≤ v ≤ base + (c+1)·F`; a brick's part of
/// each cell is reduced separably (rows along z, then y, then x) and merged straight into
/// the cell. With `emissive`, only marks the cells where `grid` is positive.
///
/// Bricks are grouped in slabs of equal origin z (8 voxels thick). A slab's bricks reach
/// the z-planes of cells `c_lo..=c_hi` of [`span`]; slabs `P = F/8 + 2` apart reach
/// disjoint planes (a cell reads `F + 1` voxels, less than the `8P − 7` between them), so
/// the slabs are taken in `P` phases (slab index mod `P`), the slabs of one phase in
/// parallel, each merging its bricks in brick order into the planes it alone holds. A
/// cell thus receives its contributions in (phase, slab, brick) order whatever the thread
/// count, and every brick's values are read once.
fn gather(
    fine: &mut [Stat],
    grid: &ScalarGrid,
    base: IVec3,
    cell: i32,
    dims: IVec3,
    emissive: bool,
) {
    let idx = |c: IVec3| ((c.z * dims.y + c.y) * dims.x + c.x) as usize;
    let bricks = grid.brick_count();
    if bricks > 0 && dims.min_element() > 0 {
        gather_bricks(fine, grid, base, cell, dims, emissive);
    }
    for t in grid.tiles() {
        let tmax = t.min + IVec3::splat(t.size - 1);
        let c_lo = (t.min - base - IVec3::ONE)
            .to_array()
            .map(|r| div_floor(r, cell));
        let c_hi = (tmax - base).to_array().map(|r| div_floor(r, cell));
        let c_lo = IVec3::from_array(c_lo).max(IVec3::ZERO);
        let c_hi = IVec3::from_array(c_hi).min(dims - IVec3::ONE);
        for cz in c_lo.z..=c_hi.z {
            for cy in c_lo.y..=c_hi.y {
                for cx in c_lo.x..=c_hi.x {
                    let c = IVec3::new(cx, cy, cz);
                    let r0 = base + c * cell;
                    let r1 = r0 + IVec3::splat(cell);
                    let overlap = (r1.min(tmax) - r0.max(t.min) + IVec3::ONE).max(IVec3::ZERO);
                    let count = (overlap.x * overlap.y * overlap.z) as u32;
                    if count == 0 {
                        continue;
                    }
                    let s = &mut fine[idx(c)];
                    if emissive {
                        s.emissive |= t.value > 0.0;
                    } else {
                        s.merge(&Stat {
                            vmax: t.value,
                            vmin: t.value,
                            sum: t.value.max(0.0) * count as f32,
                            count,
                            emissive: false,
                        });
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference reduction: each row along z voxel by voxel, rows merged along y, then
    /// along x ([`Stat::merge`]), the count voxel by voxel.
    fn reduce_brick_rows(
        values: &[f32],
        ranges: &[[(usize, usize); MAX_SPAN]; 3],
        n: [usize; 3],
    ) -> Vec<Stat> {
        let [nx, ny, nz] = n;
        let mut az = vec![Stat::EMPTY; 64 * nz];
        for r in 0..64 {
            for cz in 0..nz {
                let (l, h) = ranges[2][cz];
                let s = &mut az[r * nz + cz];
                for &v in &values[r * 8 + l..=r * 8 + h] {
                    s.vmax = s.vmax.max(v);
                    s.vmin = s.vmin.min(v);
                    s.sum += v.max(0.0);
                    s.count += 1;
                }
            }
        }
        let mut ay = vec![Stat::EMPTY; 8 * ny * nz];
        for x in 0..8 {
            for cy in 0..ny {
                let (l, h) = ranges[1][cy];
                for cz in 0..nz {
                    for y in l..=h {
                        ay[(x * ny + cy) * nz + cz].merge(&az[(x * 8 + y) * nz + cz]);
                    }
                }
            }
        }
        let mut out = vec![Stat::EMPTY; nx * ny * nz];
        for cx in 0..nx {
            let (l, h) = ranges[0][cx];
            for cy in 0..ny {
                for cz in 0..nz {
                    for x in l..=h {
                        out[(cz * ny + cy) * nx + cx].merge(&ay[(x * ny + cy) * nz + cz]);
                    }
                }
            }
        }
        out
    }

    fn same(a: &Stat, b: &Stat) -> bool {
        a.vmax.to_bits() == b.vmax.to_bits()
            && a.vmin.to_bits() == b.vmin.to_bits()
            && a.sum.to_bits() == b.sum.to_bits()
            && a.count == b.count
            && a.emissive == b.emissive
    }

    /// The transposed brick reduction gives every cell the bits of the row-by-row one
    /// (same float sums in the same order), for cells of 4, 8 and 16 voxels at every
    /// alignment against the brick, with negative values and NaN among the voxels.
    #[test]
    fn brick_reduction_equals_the_row_by_row_one() {
        let mut rng = crate::sampling::Rng::new(17);
        for cell in [4, 8, 16] {
            for shift in 0..cell {
                let values: Vec<f32> = (0..512)
                    .map(|i| {
                        if i % 97 == 5 {
                            f32::NAN
                        } else {
                            rng.uniform() * 3.0 - 1.0
                        }
                    })
                    .collect();
                let o = 0;
                let base = -shift - 1;
                let c_lo = div_floor(o - base - 1, cell);
                let c_hi = div_floor(o + BRICK - 1 - base, cell);
                let k = (c_hi - c_lo + 1) as usize;
                let mut ranges = [[(0usize, 0usize); MAX_SPAN]; 3];
                for r in ranges.iter_mut() {
                    for (i, slot) in r.iter_mut().enumerate().take(k) {
                        let r0 = base + (c_lo + i as i32) * cell - o;
                        *slot = (r0.max(0) as usize, (r0 + cell).min(BRICK - 1) as usize);
                    }
                }
                let n = [k, k, k];
                let want = reduce_brick_rows(&values, &ranges, n);
                let got = reduce_brick(&values, &ranges, n);
                for (i, w) in want.iter().enumerate() {
                    assert!(
                        same(w, &got[i]),
                        "cell {cell}, shift {shift}, {i}: {w:?} vs {:?}",
                        got[i]
                    );
                }
            }
        }
    }
}
