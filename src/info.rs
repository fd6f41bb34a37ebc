//! `fumee info`: what every grid of a set of `.vdb` files holds.

use crate::vdb::{GridClass, GridTransform, ValueType, VdbFile};
use crate::volume::{self, NonFinitePolicy, NonFiniteReport, VoxelCentre};

/// One grid's line of the report.
#[derive(Debug, Clone, serde::Serialize)]
pub struct GridReport {
    pub name: String,
    pub value_type: ValueType,
    pub tree_type: String,
    pub class: GridClass,
    pub saved_as_half: bool,
    pub voxel_size: [f64; 3],
    /// Row-vector 4×4 index-to-world matrix, or `None` for a non-affine map.
    pub index_to_world: Option<[[f64; 4]; 4]>,
    pub transform_type: Option<String>,
    pub active_voxels: Option<u64>,
    pub bricks: Option<usize>,
    pub tiles: Option<usize>,
    pub bbox_index: Option<([i32; 3], [i32; 3])>,
    /// World box of the active voxels' cells (OpenVDB voxel centres).
    pub world_bounds: Option<([f64; 3], [f64; 3])>,
    /// Min and max of active values (vector magnitudes for vec3 grids).
    pub value_range: Option<(f32, f32)>,
    pub background: Option<f32>,
    pub memory_bytes: Option<usize>,
    pub non_finite: Option<NonFiniteReport>,
    /// Remarks: constant grid, level set, staggered, unreadable type...
    pub notes: Vec<String>,
}

/// One file's report.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FileReport {
    pub path: String,
    pub format_version: u32,
    pub library_version: String,
    pub grids: Vec<GridReport>,
}

/// Reads every grid of `path` (or only grid `only`) and summarises it; with
/// `sanitize`, NaN/inf are zeroed first.
pub fn inspect(
    path: &std::path::Path,
    sanitize: bool,
    only: Option<&str>,
) -> Result<FileReport, volume::LoadError> {
    let file = VdbFile::open(path)?;
    let (format_version, (maj, min)) = file.version();
    let selected: Vec<_> = match only {
        Some(name) => vec![file.find_grid(name)?.clone()],
        None => file.grids().to_vec(),
    };
    let mut grids = Vec::new();
    for d in &selected {
        let mut r = GridReport {
            name: d.unique_name.clone(),
            value_type: d.value_type,
            tree_type: d.tree_type.clone(),
            class: d.grid_class,
            saved_as_half: d.saved_as_half,
            voxel_size: d.voxel_size,
            index_to_world: match &d.transform {
                GridTransform::Affine { index_to_world } => Some(*index_to_world),
                GridTransform::NonAffine { .. } => None,
            },
            transform_type: match &d.transform {
                GridTransform::Affine { .. } => None,
                GridTransform::NonAffine { map_type } => Some(map_type.clone()),
            },
            active_voxels: d.active_voxels,
            bricks: None,
            tiles: None,
            bbox_index: d.bbox_index,
            world_bounds: None,
            value_range: None,
            background: None,
            memory_bytes: None,
            non_finite: None,
            notes: Vec::new(),
        };
        if let GridTransform::NonAffine { map_type } = &d.transform {
            r.notes.push(format!(
                "non-affine transform '{map_type}': cannot be rendered"
            ));
        }
        match d.grid_class {
            GridClass::LevelSet => r
                .notes
                .push("level set (signed distance), not a density".into()),
            GridClass::Staggered => r.notes.push("staggered (MAC) vectors".into()),
            _ => {}
        }
        let policy = if sanitize {
            NonFinitePolicy::Sanitize
        } else {
            NonFinitePolicy::Keep
        };
        if d.value_type.is_scalar() && r.index_to_world.is_some() {
            let g = volume::load_scalar(
                &file,
                &d.unique_name,
                VoxelCentre::OpenVdb,
                NonFinitePolicy::Keep,
            )?;
            let report = NonFiniteReport::of(&g);
            let g = if sanitize && !report.is_clean() {
                volume::load_scalar(&file, &d.unique_name, VoxelCentre::OpenVdb, policy)?
            } else {
                g
            };
            fill_from_grid(&mut r, &g);
            r.background = Some(g.background());
            if !report.is_clean() {
                if sanitize {
                    r.notes.push(format!("sanitized: {report} set to 0"));
                }
                r.non_finite = Some(report);
            }
        } else if d.value_type.is_vec3() && r.index_to_world.is_some() {
            let g = volume::load_vec3(&file, &d.unique_name, VoxelCentre::OpenVdb, policy)?;
            fill_from_grid(&mut r, &g);
            r.background = Some(g.background().length());
        } else if r.index_to_world.is_some() {
            r.notes.push(format!(
                "{} grid: listed, not read (fumee renders float, double and vec3 grids)",
                d.value_type
            ));
        }
        if let (Some((lo, hi)), Some(_)) = (r.value_range, r.active_voxels)
            && lo == hi
            && r.active_voxels.unwrap_or(0) > 0
        {
            r.notes.push(format!("constant {lo}"));
        }
        if r.active_voxels == Some(0) {
            r.notes.push("empty: no active voxels".into());
        }
        grids.push(r);
    }
    Ok(FileReport {
        path: path.display().to_string(),
        format_version,
        library_version: format!("{maj}.{min}"),
        grids,
    })
}

fn fill_from_grid<T: volume::GridValue>(r: &mut GridReport, g: &volume::SparseGrid<T>) {
    r.active_voxels = Some(g.active_voxels());
    r.bricks = Some(g.brick_count());
    r.tiles = Some(g.tiles().len());
    r.bbox_index = g
        .active_index_bounds()
        .map(|(a, b)| (a.to_array(), b.to_array()));
    r.world_bounds = g.world_bounds().map(|(a, b)| (a.to_array(), b.to_array()));
    r.value_range = g.active_range();
    r.memory_bytes = Some(g.memory_bytes());
}

fn human_bytes(b: usize) -> String {
    let b = b as f64;
    if b >= 1024.0 * 1024.0 {
        format!("{:.1} MiB", b / 1024.0 / 1024.0)
    } else if b >= 1024.0 {
        format!("{:.1} KiB", b / 1024.0)
    } else {
        format!("{b} B")
    }
}

/// A value with 4 significant decimals, in scientific notation when small or large.
fn fmt_value(v: f32) -> String {
    let a = v.abs();
    if v == 0.0 || !v.is_finite() || (1e-3..1e5).contains(&a) {
        format!("{v:.4}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        format!("{v:.3e}")
    }
}

fn fmt_vs(v: [f64; 3]) -> String {
    if (v[0] - v[1]).abs() < 1e-12 * v[0].abs() && (v[0] - v[2]).abs() < 1e-12 * v[0].abs() {
        format!("{:.6}", v[0])
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        format!("{:.4}x{:.4}x{:.4}", v[0], v[1], v[2])
    }
}

/// Renders a report as a readable table.
pub fn format_table(report: &FileReport) -> String {
    let mut out = format!(
        "{}  (VDB format {}, written by OpenVDB {}, {} grid{})\n",
        report.path,
        report.format_version,
        report.library_version,
        report.grids.len(),
        if report.grids.len() == 1 { "" } else { "s" }
    );
    if report.grids.is_empty() {
        out.push_str("  (no grids)\n");
        return out;
    }
    let header = [
        "name",
        "type",
        "class",
        "voxel size",
        "active voxels",
        "world bounds (m)",
        "value range",
        "memory",
    ];
    let rows: Vec<[String; 8]> = report
        .grids
        .iter()
        .map(|g| {
            [
                g.name.clone(),
                format!(
                    "{}{}",
                    g.value_type,
                    if g.saved_as_half { " (half)" } else { "" }
                ),
                g.class.to_string(),
                fmt_vs(g.voxel_size),
                g.active_voxels
                    .map(|n| n.to_string())
                    .unwrap_or_else(|| "?".into()),
                g.world_bounds
                    .map(|(a, b)| {
                        format!(
                            "[{:.3}, {:.3}, {:.3}] - [{:.3}, {:.3}, {:.3}]",
                            a[0], a[1], a[2], b[0], b[1], b[2]
                        )
                    })
                    .unwrap_or_else(|| "-".into()),
                g.value_range
                    .map(|(a, b)| format!("{} .. {}", fmt_value(a), fmt_value(b)))
                    .unwrap_or_else(|| "-".into()),
                g.memory_bytes
                    .map(human_bytes)
                    .unwrap_or_else(|| "-".into()),
            ]
        })
        .collect();
    let mut widths = header.map(|h| h.len());
    for r in &rows {
        for (w, c) in widths.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: &[String]| {
        let mut s = String::from("  ");
        for (i, c) in cells.iter().enumerate() {
            s.push_str(&format!("{:<w$}  ", c, w = widths[i]));
        }
        s.trim_end().to_string() + "\n"
    };
    out.push_str(&line(&header.map(String::from)));
    out.push_str(&line(&widths.map(|w| "-".repeat(w))));
    for (r, g) in rows.iter().zip(&report.grids) {
        out.push_str(&line(r));
        for n in &g.notes {
            out.push_str(&format!("      note: {n}\n"));
        }
    }
    out
}
