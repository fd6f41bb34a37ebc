//! Progress bars for long work on a terminal.

/// A bar of `len` steps drawn with the indicatif `template` when `show`, else a hidden
/// bar (nothing is drawn, calls on it cost nothing).
pub fn bar(show: bool, len: u64, template: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(len);
    b.set_style(
        indicatif::ProgressStyle::with_template(template)
            .expect("valid template")
            .progress_chars("=> "),
    );
    b
}
