//! Render farms: deterministic frame shards and job scripts for an existing scheduler
//! (Slurm job arrays). A shard renders with exactly the settings of a local run, and each
//! frame depends only on its own time, so N shards together write the same bytes as one
//! local bake.

/// Shard `k` of `n` (0-based) of a frame list: **contiguous blocks** in list order, the
/// first `len % n` blocks one frame longer. Contiguous blocks keep a shard's frames
/// together (good for caches and for reading logs); every frame is in exactly one shard.
pub fn shard(frames: &[i64], k: usize, n: usize) -> Vec<i64> {
    let (len, n) = (frames.len(), n.max(1));
    let (base, extra) = (len / n, len % n);
    let start = k * base + k.min(extra);
    let size = base + usize::from(k < extra);
    frames.get(start..(start + size).min(len)).map(|s| s.to_vec()).unwrap_or_default()
}

/// A `--shard` that is not `K/N` with 0 <= K < N.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShardError {
    #[error("--shard \"{0}\": expected K/N, e.g. 0/4 (K counts from 0)")]
    Syntax(String),
    #[error("--shard \"{0}\": K is not a number")]
    K(String),
    #[error("--shard \"{0}\": N is not a number")]
    N(String),
    #[error("--shard \"{0}\": need 0 <= K < N")]
    Range(String),
}

/// Parses `K/N` (0 <= K < N).
pub fn parse_shard(s: &str) -> Result<(usize, usize), ShardError> {
    let (k, n) = s.split_once('/').ok_or_else(|| ShardError::Syntax(s.to_string()))?;
    let k: usize = k.trim().parse().map_err(|_| ShardError::K(s.to_string()))?;
    let n: usize = n.trim().parse().map_err(|_| ShardError::N(s.to_string()))?;
    if n == 0 || k >= n {
        return Err(ShardError::Range(s.to_string()));
    }
    Ok((k, n))
}

/// Writes frames compactly in the `--frames` syntax: `0..3,7,9..=12` style (half-open runs).
pub fn format_frames(frames: &[i64]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < frames.len() {
        let mut j = i;
        while j + 1 < frames.len() && frames[j + 1] == frames[j] + 1 {
            j += 1;
        }
        parts.push(if j == i { frames[i].to_string() } else { format!("{}..{}", frames[i], frames[j] + 1) });
        i = j + 1;
    }
    parts.join(",")
}

/// Quotes a word for a POSIX shell.
pub fn shell_quote(s: &str) -> String {
    if !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c)) {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// What a Slurm array script needs.
pub struct SlurmJob<'a> {
    pub name: &'a str,
    pub tasks: usize,
    pub partition: Option<&'a str>,
    pub extra_sbatch: &'a [String],
    pub log_dir: &'a str,
    pub workdir: &'a str,
    /// The bake command for one task, without `--shard` (absolute paths).
    pub bake_args: Vec<String>,
}

/// An `sbatch --array=0-(N-1)` script whose task i runs shard i/N.
pub fn slurm_script(job: &SlurmJob) -> String {
    let mut s = String::from(
        "#!/bin/bash\n# Written by `bake farm slurm`: task i of the array renders shard i/N of the frames.\n",
    );
    s.push_str(&format!("#SBATCH --job-name={}\n", shell_quote(job.name)));
    s.push_str(&format!("#SBATCH --array=0-{}\n", job.tasks - 1));
    s.push_str(&format!("#SBATCH --output={}/%x-%A_%a.out\n", job.log_dir));
    s.push_str(&format!("#SBATCH --error={}/%x-%A_%a.err\n", job.log_dir));
    if let Some(p) = job.partition {
        s.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    for a in job.extra_sbatch {
        s.push_str(&format!("#SBATCH {a}\n"));
    }
    s.push_str("set -euo pipefail\n");
    s.push_str(&format!("cd {}\n", shell_quote(job.workdir)));
    let cmd: Vec<String> = job.bake_args.iter().map(|a| shell_quote(a)).collect();
    s.push_str(&format!("exec {} --shard \"$SLURM_ARRAY_TASK_ID/{}\"\n", cmd.join(" "), job.tasks));
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_frames_in_contiguous_blocks() {
        let frames: Vec<i64> = (0..10).collect();
        let parts: Vec<Vec<i64>> = (0..4).map(|k| shard(&frames, k, 4)).collect();
        assert_eq!(parts, vec![vec![0, 1, 2], vec![3, 4, 5], vec![6, 7], vec![8, 9]]);
        assert_eq!(shard(&frames[..2], 3, 4), Vec::<i64>::new());
        assert_eq!(parse_shard("1/4"), Ok((1, 4)));
        assert!(parse_shard("4/4").is_err() && parse_shard("x").is_err() && parse_shard("0/0").is_err());
    }

    #[test]
    fn frame_lists_are_written_compactly() {
        assert_eq!(format_frames(&[0, 1, 2, 5, 7, 8]), "0..3,5,7..9");
        assert_eq!(crate::frames::parse(&format_frames(&[0, 1, 2, 5, 7, 8]), 1).unwrap(), vec![0, 1, 2, 5, 7, 8]);
        assert_eq!(shell_quote("a b'c"), "'a b'\\''c'");
    }
}
