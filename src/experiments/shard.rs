//! Sharding a batch of runs over machines (issue 14 item 7): `--shard i/n` runs the i-th of
//! n contiguous blocks of a plan's runs (i from 1, as a Slurm array task or a Kubernetes
//! Indexed Job numbers them after +1). Every run keeps its global index, its settings and its
//! seed, which depend on the run and never on the shard, and only shard 1 writes the CSV
//! header, so `cat` of the shards' CSVs in shard order is byte for byte the unsharded CSV.
//!
//! Must not: run anything, or make a run's result depend on the shard.

use super::ExperimentError;
use std::ops::Range;
use std::str::FromStr;

/// The i-th of n shards (1 ≤ i ≤ n).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, from 1.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole batch (shard 1 of 1).
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// The runs of `total` this shard runs: block i of n, the first `total % n` blocks one
    /// run longer.
    pub fn range(&self, total: usize) -> Range<usize> {
        let (i, n) = (self.index - 1, self.count);
        let (base, extra) = (total / n, total % n);
        let start = i * base + i.min(extra);
        let len = base + usize::from(i < extra);
        start..start + len
    }

    /// Whether this shard writes the CSV header (the first does).
    pub fn writes_header(&self) -> bool {
        self.index == 1
    }
}

impl FromStr for Shard {
    type Err = ExperimentError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = |why: &str| ExperimentError::Spec(format!("shard `{s}`: {why}"));
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| bad("expected i/n, e.g. 2/4"))?;
        let i: usize = i
            .trim()
            .parse()
            .map_err(|_| bad("i is not a whole number"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| bad("n is not a whole number"))?;
        if n == 0 || i == 0 || i > n {
            return Err(bad("need 1 ≤ i ≤ n"));
        }
        Ok(Self { index: i, count: n })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_blocks_cover_every_run_once_in_order() {
        for total in [0, 1, 5, 10, 11, 100] {
            for n in 1..=7 {
                let mut next = 0;
                for i in 1..=n {
                    let r = Shard { index: i, count: n }.range(total);
                    assert_eq!(r.start, next, "total {total}, shard {i}/{n}");
                    next = r.end;
                }
                assert_eq!(next, total);
            }
        }
    }

    #[test]
    fn bad_shards_say_why() {
        assert_eq!(
            "2/4".parse::<Shard>().expect("ok"),
            Shard { index: 2, count: 4 }
        );
        for (s, why) in [
            ("0/3", "need 1 ≤ i ≤ n"),
            ("4/3", "need 1 ≤ i ≤ n"),
            ("1/0", "need 1 ≤ i ≤ n"),
            ("x/3", "i is not a whole number"),
            ("3", "expected i/n"),
        ] {
            let e = s.parse::<Shard>().expect_err(s).to_string();
            assert!(e.starts_with(&format!("shard `{s}`: {why}")), "{e}");
        }
    }
}
