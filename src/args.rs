//! Command-line values shared by every subcommand's options: finite numbers, image sizes,
//! and the exit code of bad input.

/// Exit code for bad input (missing or invalid files, bad values).
pub const EXIT_BAD_INPUT: u8 = 2;

/// A finite f32 option (clap value parser: NaN and ±inf are refused with exit code 2).
pub fn finite_f32(text: &str) -> Result<f32, String> {
    let v = finite_f64(text)? as f32;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!(
            "must be a finite number (got '{text}', beyond f32)"
        ))
    }
}

/// A finite f64 option (clap value parser: NaN and ±inf are refused with exit code 2).
pub fn finite_f64(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("must be a finite number (got '{text}')")),
        Err(e) => Err(format!("must be a finite number (got '{text}': {e})")),
    }
}

/// `--resolution WxH` (clap value parser: a malformed size is refused with exit code 2).
pub fn resolution_arg(text: &str) -> Result<(u32, u32), String> {
    text.split_once(['x', 'X'])
        .and_then(|(w, h)| Some((w.trim().parse().ok()?, h.trim().parse().ok()?)))
        .ok_or_else(|| format!("must look like 256x256 (got '{text}')"))
}
