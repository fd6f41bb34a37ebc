//! `fumee info`: the table (or JSON) of every grid of one or more `.vdb` files.

use std::path::PathBuf;

/// Options of `fumee info`.
#[derive(Clone, Debug, clap::Args)]
pub struct InfoArgs {
    /// The .vdb files.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Replace NaN and infinite voxels by 0 instead of reporting an error.
    #[arg(long)]
    pub sanitize: bool,
    /// Only this grid (`name[k]` picks the k-th of several grids with one name).
    #[arg(long)]
    pub grid: Option<String>,
}

/// `fumee info`: prints each file's grids (a table each, or one JSON array) and every
/// file that cannot be read or has non-finite voxels (without `--sanitize`) as an error
/// on stderr; returns whether every file was read cleanly.
pub fn info(a: &InfoArgs) -> bool {
    let mut failed = false;
    let mut reports = Vec::new();
    for f in &a.files {
        match crate::info::inspect(f, a.sanitize, a.grid.as_deref()) {
            Ok(r) => {
                for g in &r.grids {
                    if let Some(nf) = &g.non_finite
                        && !a.sanitize
                    {
                        eprintln!(
                            "error: {}: grid '{}' has {nf}; pass --sanitize to replace them with 0",
                            r.path, g.name
                        );
                        failed = true;
                    }
                }
                if a.json {
                    reports.push(r);
                } else {
                    crate::out!("{}", crate::info::format_table(&r));
                }
            }
            Err(e) => {
                eprintln!("error: {e}");
                failed = true;
            }
        }
    }
    if a.json {
        crate::outln!(
            "{}",
            serde_json::to_string_pretty(&reports).expect("reports serialise")
        );
    }
    !failed
}
