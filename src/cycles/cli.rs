//! The `fumee cycles` and `fumee compare` commands, their options and bodies; they return
//! the process exit code: 0 success, 1 the Cycles render failed, 2 bad input.

use super::compare::{CompareOptions, Selection, compare_files, format_report, parse_roi};
use super::{
    BPY_INSTALL_HINT, CyclesError, Runner, ScriptOptions, find_bpy_runner, find_runner, generate,
    run, voxel_centre_note,
};
use crate::args::finite_f32;
use std::path::PathBuf;

/// Exit code for bad input.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code when Blender ran but failed.
pub const EXIT_RENDER_FAILED: u8 = 1;

/// Arguments of `fumee cycles`.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct CyclesArgs {
    /// Scene file (.toml) or a .vdb file.
    pub scene: PathBuf,
    /// The script to write (default <stem>_cycles.py).
    #[arg(short = 'o', long = "script")]
    pub script: Option<PathBuf>,
    /// Run the script (with `blender` on PATH, else a Python with bpy).
    #[arg(long)]
    pub run: bool,
    /// Blender executable to run the script with.
    #[arg(long, value_name = "PATH")]
    pub blender: Option<PathBuf>,
    /// Run with the bpy module (Blender 5.0): $FUMEE_BPY_PYTHON, else the venv of
    /// `scripts/install-deps --bpy`, else python3.
    #[arg(long)]
    pub bpy: bool,
    /// Denoise the image with Cycles' OpenImageDenoise (albedo and normal passes): a
    /// biased estimate; needs a Blender built with it (bpy 5.0, not Debian's 3.4).
    #[arg(long)]
    pub denoise: bool,
    /// Samples per pixel (overrides the scene).
    #[arg(long)]
    pub spp: Option<u32>,
    /// Cycles seed (overrides the scene's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// The EXR Cycles writes (default <stem>_cycles.exr).
    #[arg(long)]
    pub output: Option<PathBuf>,
}

/// `fumee cycles`.
pub fn cycles_command(a: &CyclesArgs) -> u8 {
    let fail = |e: &dyn std::fmt::Display| {
        eprintln!("error: {e}");
        EXIT_BAD_INPUT
    };
    if a.blender.is_some() && a.bpy {
        return fail(&"give --blender PATH or --bpy, not both");
    }
    let opts = ScriptOptions {
        spp: a.spp,
        seed: a.seed,
        output: a.output.clone(),
        denoise: a.denoise,
    };
    let script = match generate(&a.scene, &opts) {
        Ok(s) => s,
        Err(e) => return fail(&e),
    };
    let stem = a
        .scene
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scene".into());
    let path = a
        .script
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{stem}_cycles.py")));
    let outputs = [
        ("-o".to_string(), path.clone()),
        ("--output".to_string(), script.output.clone()),
    ];
    if let Err(e) = crate::film::check_outputs(&outputs, &script.inputs) {
        return fail(&e);
    }
    if let Err(e) = crate::film::write_atomic(&path, |w| {
        w.write_all(script.text.as_bytes())
            .map_err(|e| crate::film::FilmError::io(&path, "write", e))
    }) {
        return fail(&e);
    }
    for w in &script.warnings {
        eprintln!("warning: {w}");
    }
    eprintln!("note: {}", voxel_centre_note(script.voxel_centre));
    crate::outln!("wrote {}", path.display());
    if !a.run {
        eprintln!(
            "run it with: {}blender -b --factory-startup --python-exit-code 2 -P {} (or python3 {} with bpy); it writes {}",
            if a.denoise {
                "a Blender built with OpenImageDenoise (bpy 5.0): "
            } else {
                ""
            },
            path.display(),
            path.display(),
            script.output.display()
        );
        return 0;
    }
    let runner = if let Some(b) = &a.blender {
        let found = b.is_file()
            || (b.components().count() == 1 && super::on_path(&b.to_string_lossy()).is_some());
        if !found {
            return fail(&format!("--blender {}: no such file", b.display()));
        }
        Runner::Blender(b.clone())
    } else if a.bpy {
        match find_bpy_runner() {
            Ok(b) => {
                eprintln!(
                    "note: running with bpy {} ({}, {})",
                    b.version,
                    b.python.display(),
                    b.origin
                );
                Runner::Bpy(b.python)
            }
            Err(e) => return fail(&format!("--bpy: {e}")),
        }
    } else {
        match find_runner() {
            Some(r) => r,
            None => {
                return fail(&format!(
                    "--run: no Blender found: install it (apt-get install -y --no-install-recommends blender), or give --blender PATH, or {BPY_INSTALL_HINT} and use --bpy"
                ));
            }
        }
    };
    match run(&path, &runner, &[]) {
        Ok(rep) => {
            for m in &rep.messages {
                eprintln!("{m}");
            }
            let needed = rep.result["voxel_centre_needed"].as_str().unwrap_or("?");
            let version = rep.result["blender"].as_str().unwrap_or("?");
            if let Some(vc) = script.voxel_centre {
                let have = super::vc_name(vc);
                if have != needed {
                    eprintln!(
                        "warning: Blender {version} places voxel centres as fumee's voxel_centre = \"{needed}\", but the scene uses \"{have}\": the comparison is off by half a voxel"
                    );
                } else {
                    eprintln!(
                        "note: Blender {version} matches the scene's voxel_centre = \"{have}\""
                    );
                }
            }
            let denoised = rep.result["denoised"].as_bool() == Some(true);
            if denoised != a.denoise {
                eprintln!(
                    "error: Blender {version} reports denoised = {denoised}, but --denoise was {}",
                    if a.denoise { "given" } else { "not given" }
                );
                return EXIT_RENDER_FAILED;
            }
            crate::outln!(
                "wrote {} ({:.1} s, Blender {version}{})",
                script.output.display(),
                rep.wall_seconds,
                if denoised {
                    ", denoised with OpenImageDenoise"
                } else {
                    ""
                }
            );
            0
        }
        Err(CyclesError::Run(m)) => {
            eprintln!("error: {m}");
            EXIT_RENDER_FAILED
        }
        Err(CyclesError::Unsupported(m)) => {
            // The options ask for what this Blender cannot do: a usage error.
            eprintln!("error: {m}");
            EXIT_BAD_INPUT
        }
        Err(e) => fail(&e),
    }
}

/// Arguments of `fumee compare`.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct CompareArgs {
    /// Test image.
    pub a: PathBuf,
    /// Reference image.
    pub b: PathBuf,
    /// Only the smoke pixels: transmittance AOV (of B, else A) below T.
    #[arg(value_parser = finite_f32, long, value_name = "T", conflicts_with_all = ["roi", "mask_transmittance_above"])]
    pub mask_transmittance_below: Option<f32>,
    /// Only the pixels seen past little smoke: transmittance AOV (of B, else A) at least T.
    #[arg(value_parser = finite_f32, long, value_name = "T", conflicts_with = "roi")]
    pub mask_transmittance_above: Option<f32>,
    /// Only the region x,y,w,h (row 0 at the top).
    #[arg(long, value_name = "X,Y,W,H")]
    pub roi: Option<String>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Write a false-colour relative-difference PNG with a legend.
    #[arg(long, value_name = "PNG")]
    pub diff: Option<PathBuf>,
    /// Write an A | B | difference PNG.
    #[arg(long, value_name = "PNG")]
    pub side_by_side: Option<PathBuf>,
    /// Relative difference (%) at the top of the colour scale.
    #[arg(value_parser = finite_f32, long, default_value_t = 8.0)]
    pub max_pct: f32,
    /// Exposure (stops) of A and B in the side-by-side PNG.
    #[arg(value_parser = finite_f32, long, default_value_t = 0.0)]
    pub exposure: f32,
    /// Leave out the pixels that are NaN or infinite in A or B (counted) instead of refusing.
    #[arg(long)]
    pub skip_non_finite: bool,
    /// Also report the relative RMSE of K×K block means (blotches at that scale).
    #[arg(long, value_name = "K")]
    pub block: Option<usize>,
}

/// `fumee compare`.
pub fn compare_command(a: &CompareArgs) -> u8 {
    let fail = |e: &dyn std::fmt::Display| {
        eprintln!("error: {e}");
        EXIT_BAD_INPUT
    };
    let selection = match (
        a.mask_transmittance_below,
        a.mask_transmittance_above,
        &a.roi,
    ) {
        (Some(_), Some(_), _) | (Some(_), _, Some(_)) | (_, Some(_), Some(_)) => {
            return fail(
                &"give one of --mask-transmittance-below, --mask-transmittance-above and --roi",
            );
        }
        (Some(t), None, None) => Selection::TransmittanceBelow(t),
        (None, Some(t), None) => Selection::TransmittanceAtLeast(t),
        (None, None, Some(r)) => match parse_roi(r) {
            Some(s) => s,
            None => return fail(&format!("--roi must be x,y,w,h with w, h > 0 (got '{r}')")),
        },
        (None, None, None) => Selection::All,
    };
    let opts = CompareOptions {
        selection,
        diff: a.diff.clone(),
        side_by_side: a.side_by_side.clone(),
        max_pct: a.max_pct,
        exposure: a.exposure,
        skip_non_finite: a.skip_non_finite,
        block: a.block,
    };
    match compare_files(&a.a, &a.b, &opts) {
        Ok(r) => {
            if a.json {
                crate::outln!(
                    "{}",
                    serde_json::to_string_pretty(&r).expect("report serialises")
                );
            } else {
                crate::out!("{}", format_report(&r));
                for p in &r.written {
                    crate::outln!("wrote {p}");
                }
            }
            0
        }
        Err(e) => fail(&e),
    }
}
