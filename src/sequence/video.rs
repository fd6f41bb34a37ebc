//! The video of a sequence, assembled from its PNG frames by ffmpeg.

use super::Plan;
use std::path::{Path, PathBuf};

/// Whether `ffmpeg` runs.
pub fn ffmpeg_available() -> bool {
    std::process::Command::new("ffmpeg")
        .arg("-version")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Assembles the PNGs of every frame of the sequence (all shards) into `video` with
/// ffmpeg's concat demuxer; written to a temp name and renamed.
pub(super) fn assemble_video(plan: &Plan, video: &Path) -> Result<usize, String> {
    let pngs: Vec<PathBuf> = plan
        .all_frames
        .iter()
        .map(|&f| plan.output.path_for(f).unwrap().with_extension("png"))
        .collect();
    let missing: Vec<String> = pngs
        .iter()
        .filter(|p| !p.is_file())
        .take(5)
        .map(|p| p.display().to_string())
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "--video: not every frame is rendered yet (e.g. {}); run the other shards first, then rerun with --video",
            missing.join(", ")
        ));
    }
    let dir = video
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = video
        .file_name()
        .ok_or_else(|| format!("--video {}: not a file path", video.display()))?
        .to_string_lossy()
        .into_owned();
    let ext = video
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or("mp4".into());
    let pid = std::process::id();
    let list = dir.join(format!(".{name}.tmp{pid}.txt"));
    let tmp = dir.join(format!(".{name}.tmp{pid}.{ext}"));
    let dur = 1.0 / plan.fps;
    let mut text = String::new();
    for p in &pngs {
        let abs = std::fs::canonicalize(p).map_err(|e| format!("{}: {e}", p.display()))?;
        text.push_str(&format!(
            "file '{}'\nduration {dur}\n",
            abs.display().to_string().replace('\'', "'\\''")
        ));
    }
    std::fs::write(&list, text).map_err(|e| format!("{}: {e}", list.display()))?;
    let out = std::process::Command::new("ffmpeg")
        .args([
            "-y",
            "-loglevel",
            "error",
            "-f",
            "concat",
            "-safe",
            "0",
            "-i",
        ])
        .arg(&list)
        .args([
            "-r",
            &plan.fps.to_string(),
            "-vf",
            "pad=ceil(iw/2)*2:ceil(ih/2)*2",
            "-pix_fmt",
            "yuv420p",
        ])
        .arg(&tmp)
        .output();
    let _ = std::fs::remove_file(&list);
    match out {
        Ok(o) if o.status.success() => {
            std::fs::rename(&tmp, video).map_err(|e| format!("{}: {e}", video.display()))?;
            Ok(pngs.len())
        }
        Ok(o) => {
            let _ = std::fs::remove_file(&tmp);
            Err(format!(
                "ffmpeg failed: {}",
                String::from_utf8_lossy(&o.stderr).trim()
            ))
        }
        Err(e) => Err(format!("cannot run ffmpeg: {e}")),
    }
}
