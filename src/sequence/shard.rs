//! Frame lists, `--frames a-b` and `--shard i/n`.
//!
//! Sharding is round-robin by position: with the frame list `f_0, f_1, …` (after the
//! range, step and `--frames`), shard `i` of `n` renders the frames at positions `k`
//! with `k mod n == i`. Every frame goes to exactly one shard, shards differ in size by
//! at most one frame, and each shard's frames are spread over the whole film (a
//! partly finished array already covers the film evenly). Shards are numbered from 0,
//! as Slurm arrays `--array=0-(n-1)`.
//!
//! `--shard-mode blocks` gives shard `i` the contiguous positions
//! `[⌊i·N/n⌋, ⌊(i+1)·N/n⌋)` instead: the cached method's temporal reuse carries records
//! from one frame to the next *within a shard*, so round-robin (consecutive frames on
//! different jobs) defeats it, while blocks keep it for all but each block's first
//! frame. The trade-off: a partly finished blocks array covers the film in runs, not
//! evenly, and a slow block (heavy frames) is not spread over the jobs.

/// A shard `index` of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl Shard {
    /// The whole list.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/n`, with `0 ≤ i < n`.
    pub fn parse(text: &str) -> Result<Shard, String> {
        let err = || format!("--shard must look like i/n with 0 <= i < n, e.g. 0/4 (got '{text}')");
        let (i, n) = text.split_once('/').ok_or_else(err)?;
        let index: u64 = i.trim().parse().map_err(|_| err())?;
        let count: u64 = n.trim().parse().map_err(|_| err())?;
        if count == 0 || count > 1_000_000 {
            return Err(format!(
                "--shard {text}: the shard count must be in [1, 1000000]"
            ));
        }
        if index >= count {
            return Err(format!(
                "--shard {text}: the index must be below the count (shards are numbered 0..{}; for Slurm use --array=0-{})",
                count - 1,
                count - 1
            ));
        }
        Ok(Shard { index, count })
    }

    /// The frames of `frames` this shard renders as one contiguous block.
    pub fn select_blocks(&self, frames: &[i64]) -> Vec<i64> {
        let n = frames.len() as u64;
        let a = (self.index * n / self.count) as usize;
        let b = ((self.index + 1) * n / self.count) as usize;
        frames[a..b].to_vec()
    }

    /// The frames of `frames` this shard renders (round-robin by position).
    pub fn select(&self, frames: &[i64]) -> Vec<i64> {
        frames
            .iter()
            .enumerate()
            .filter(|(k, _)| *k as u64 % self.count == self.index)
            .map(|(_, f)| *f)
            .collect()
    }
}

/// Largest number of frames of one sequence.
pub const MAX_FRAMES: i64 = 10_000_000;

/// Frames `first, first + step, …` up to `last` inclusive.
pub fn frame_list(first: i64, last: i64, step: i64) -> Result<Vec<i64>, String> {
    if step < 1 {
        return Err(format!("sequence.step must be at least 1 (got {step})"));
    }
    if first < 0 || last < 0 {
        return Err(format!(
            "frame numbers must be non-negative (got {first}-{last})"
        ));
    }
    if last < first {
        return Err(format!(
            "the frame range {first}-{last} is empty (last below first)"
        ));
    }
    if (last - first) / step + 1 > MAX_FRAMES {
        return Err(format!(
            "the frame range {first}-{last} step {step} has more than {MAX_FRAMES} frames"
        ));
    }
    Ok((first..=last).step_by(step as usize).collect())
}

/// Parses `--frames a-b` (or a single frame `a`), inclusive.
pub fn parse_frames(text: &str) -> Result<(i64, i64), String> {
    let err = || format!("--frames must look like a-b or a, e.g. 1-40 (got '{text}')");
    let (a, b) = match text.split_once('-') {
        Some((a, b)) => (a, b),
        None => (text, text),
    };
    let a: i64 = a.trim().parse().map_err(|_| err())?;
    let b: i64 = b.trim().parse().map_err(|_| err())?;
    if b < a {
        return Err(format!(
            "--frames {text}: the range is empty (last below first)"
        ));
    }
    Ok((a, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_cover_every_frame_once_in_order() {
        let frames: Vec<i64> = (1..=40).collect();
        for count in 1..=13 {
            let mut all = Vec::new();
            for index in 0..count {
                let b = Shard { index, count }.select_blocks(&frames);
                assert!(b.windows(2).all(|w| w[1] == w[0] + 1));
                all.extend(b);
            }
            assert_eq!(all, frames);
        }
    }
}
