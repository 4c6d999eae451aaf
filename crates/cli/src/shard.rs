//! One shard of a bulk run: which part of an ordered list of inputs this process handles, so
//! that a Slurm job array, a Kubernetes Indexed Job or GNU parallel can split a run over many
//! machines and a merge can put the parts back together in order.
//!
//! A shard is written `K/N`: shard `K` (0-based) of `N`, `0 <= K < N`. `auto` takes both from
//! the scheduler's environment:
//!
//! - **Slurm job array** (`sbatch --array=A-B[:S]`): `K = (SLURM_ARRAY_TASK_ID -
//!   SLURM_ARRAY_TASK_MIN) / SLURM_ARRAY_TASK_STEP` (step 1 when unset) and `N =
//!   SLURM_ARRAY_TASK_COUNT`, so an array need not start at 0 (`--array=1-16` is shards 0..16 of
//!   16). The array must be one evenly stepped range (not a list such as `1,5,6`): a task id
//!   that does not map to a shard below `N` is an error. A Slurm job that is not an array job is
//!   an error too, rather than every task silently doing the whole run.
//! - **Kubernetes Indexed Job**: `K = JOB_COMPLETION_INDEX`; the environment does not carry the
//!   number of completions, so it is given as `auto/N` (`N` = the Job's `completions`).
//!
//! `auto/N` also checks a Slurm array's count against `N`.
//!
//! [`Shard::slice`] cuts `0..len` into `N` contiguous blocks in order; the first `len % N`
//! blocks hold one item more than the others, so block sizes differ by at most one.
//!
//! ```
//! use laserprof_cli::shard::Shard;
//! let shard: Shard = "2/4".parse().unwrap();
//! assert_eq!((shard.index(), shard.count()), (2, 4));
//! assert_eq!(shard.slice(10), 6..8); // blocks 0..3, 3..6, 6..8, 8..10
//! assert!("4/4".parse::<Shard>().is_err());
//! ```

use std::fmt;
use std::ops::Range;
use std::str::FromStr;

/// Shard `index` (0-based) of `count` shards of a run; see the [module docs](self).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Shard {
    index: usize,
    count: usize,
}

/// Why a shard could not be made or read from the environment.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShardError {
    /// The text is neither `K/N`, `auto` nor `auto/N`.
    #[error("'{0}': expected K/N (shard K of N, 0 <= K < N), auto or auto/N")]
    Syntax(String),
    /// `N` is 0.
    #[error("shard count 0: expected at least 1 shard")]
    ZeroCount,
    /// `K >= N`.
    #[error("shard index {index} is not below the shard count {count} (expected 0..={max})", max = count.saturating_sub(1))]
    IndexOutOfRange {
        /// The index given.
        index: usize,
        /// The shard count given.
        count: usize,
    },
    /// A scheduler variable is not a non-negative integer.
    #[error("environment variable {name}={value:?} is not a non-negative integer")]
    BadVariable {
        /// The variable's name.
        name: &'static str,
        /// Its value.
        value: String,
    },
    /// A Slurm job (`SLURM_JOB_ID` set) without the array variables.
    #[error(
        "shard auto: this Slurm job is not an array job (SLURM_JOB_ID is set but not {missing}); submit it with sbatch --array=0-N or give --shard K/N"
    )]
    SlurmNotArray {
        /// The first array variable that is missing.
        missing: &'static str,
    },
    /// A Slurm array task id that is not a shard (below the minimum, off the step, or beyond
    /// the count): the array is not one evenly stepped range.
    #[error(
        "shard auto: Slurm array task {id} (min {min}, step {step}, count {count}) is not one of shards 0..{count}; use one evenly stepped range such as --array=0-{last}",
        last = count.saturating_sub(1)
    )]
    SlurmTaskOffRange {
        /// SLURM_ARRAY_TASK_ID.
        id: usize,
        /// SLURM_ARRAY_TASK_MIN.
        min: usize,
        /// SLURM_ARRAY_TASK_STEP (1 when unset).
        step: usize,
        /// SLURM_ARRAY_TASK_COUNT.
        count: usize,
    },
    /// `auto/N` where the Slurm array has another task count.
    #[error("shard auto/{given}: the Slurm array has {env} tasks (SLURM_ARRAY_TASK_COUNT)")]
    CountMismatch {
        /// The `N` of `auto/N`.
        given: usize,
        /// SLURM_ARRAY_TASK_COUNT.
        env: usize,
    },
    /// `JOB_COMPLETION_INDEX` without a count.
    #[error(
        "shard auto: JOB_COMPLETION_INDEX is set but the number of shards is not; give --shard auto/N with N the Job's completions"
    )]
    IndexedJobWithoutCount,
    /// `auto` outside a job array or Indexed Job.
    #[error(
        "shard auto: neither SLURM_ARRAY_TASK_ID (Slurm job array) nor JOB_COMPLETION_INDEX (Kubernetes Indexed Job) is set; give --shard K/N"
    )]
    NoScheduler,
}

impl Shard {
    /// The whole run as one shard (`0/1`).
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Shard `index` of `count`.
    ///
    /// # Errors
    /// [`ShardError::ZeroCount`] when `count` is 0, [`ShardError::IndexOutOfRange`] when
    /// `index >= count`.
    pub fn new(index: usize, count: usize) -> Result<Self, ShardError> {
        if count == 0 {
            Err(ShardError::ZeroCount)
        } else if index >= count {
            Err(ShardError::IndexOutOfRange { index, count })
        } else {
            Ok(Shard { index, count })
        }
    }

    /// The 0-based index of this shard.
    pub fn index(self) -> usize {
        self.index
    }

    /// The number of shards of the run.
    pub fn count(self) -> usize {
        self.count
    }

    /// True for `0/1`, the run that is not split.
    pub fn is_whole(self) -> bool {
        self.count == 1
    }

    /// The items `start..end` of `0..len` that this shard handles: contiguous blocks in shard
    /// order, the first `len % count` of them one item longer. A shard may be empty when there
    /// are fewer items than shards.
    pub fn slice(self, len: usize) -> Range<usize> {
        let base = len / self.count;
        let longer = len % self.count;
        let start = self.index * base + self.index.min(longer);
        let end = start + base + usize::from(self.index < longer);
        start..end
    }

    /// Parses `K/N`, `auto` or `auto/N`, reading `auto` from the process environment.
    ///
    /// # Errors
    /// See [`Shard::parse_with_env`].
    pub fn parse(text: &str) -> Result<Self, ShardError> {
        Self::parse_with_env(text, |name| std::env::var(name).ok())
    }

    /// Parses `K/N`, `auto` or `auto/N`, reading the scheduler's variables through `env`
    /// (a name to its value, `None` when unset).
    ///
    /// # Errors
    /// A [`ShardError`] for text that is not one of the forms, `N = 0`, `K >= N`, or, for
    /// `auto`, an environment that names no shard (see the [module docs](self)).
    pub fn parse_with_env(
        text: &str,
        env: impl Fn(&str) -> Option<String>,
    ) -> Result<Self, ShardError> {
        let syntax = || ShardError::Syntax(text.to_string());
        let text = text.trim();
        let (left, right) = match text.split_once('/') {
            Some((left, right)) => (left.trim(), Some(right.trim())),
            None => (text, None),
        };
        let number = |s: &str| {
            (!s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()))
                .then(|| s.parse::<usize>().ok())
                .flatten()
                .ok_or_else(syntax)
        };
        let count = right.map(number).transpose()?;
        if left == "auto" {
            return Self::from_env(count, &env);
        }
        let count = count.ok_or_else(syntax)?;
        Self::new(number(left)?, count)
    }

    /// `auto` (`count` = `None`) or `auto/N`.
    fn from_env(
        count: Option<usize>,
        env: &impl Fn(&str) -> Option<String>,
    ) -> Result<Self, ShardError> {
        if count == Some(0) {
            return Err(ShardError::ZeroCount);
        }
        let var = |name: &'static str| -> Result<Option<usize>, ShardError> {
            env(name)
                .map(|value| {
                    value
                        .trim()
                        .parse::<usize>()
                        .map_err(|_| ShardError::BadVariable { name, value })
                })
                .transpose()
        };
        if let Some(id) = var("SLURM_ARRAY_TASK_ID")? {
            let required = |name| var(name)?.ok_or(ShardError::SlurmNotArray { missing: name });
            let env_count = required("SLURM_ARRAY_TASK_COUNT")?;
            let min = required("SLURM_ARRAY_TASK_MIN")?;
            let step = var("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
            if let Some(given) = count.filter(|&given| given != env_count) {
                return Err(ShardError::CountMismatch {
                    given,
                    env: env_count,
                });
            }
            let off = || ShardError::SlurmTaskOffRange {
                id,
                min,
                step,
                count: env_count,
            };
            let offset = id.checked_sub(min).ok_or_else(off)?;
            if offset % step != 0 {
                return Err(off());
            }
            return Self::new(offset / step, env_count).map_err(|_| off());
        }
        if env("SLURM_JOB_ID").is_some() {
            return Err(ShardError::SlurmNotArray {
                missing: "SLURM_ARRAY_TASK_ID",
            });
        }
        if let Some(index) = var("JOB_COMPLETION_INDEX")? {
            let count = count.ok_or(ShardError::IndexedJobWithoutCount)?;
            return Self::new(index, count);
        }
        Err(ShardError::NoScheduler)
    }
}

impl FromStr for Shard {
    type Err = ShardError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        Self::parse(text)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::HashMap;

    fn with_env(text: &str, vars: &[(&str, &str)]) -> Result<Shard, ShardError> {
        let vars: HashMap<String, String> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        Shard::parse_with_env(text, |name| vars.get(name).cloned())
    }

    #[test]
    fn k_of_n_parses_and_prints_back() {
        let shard = with_env(" 3/8 ", &[]).unwrap();
        assert_eq!((shard.index(), shard.count()), (3, 8));
        assert_eq!(shard.to_string(), "3/8");
        assert_eq!(with_env("0/1", &[]).unwrap(), Shard::WHOLE);
        assert!(Shard::WHOLE.is_whole());
        assert!(!shard.is_whole());
    }

    #[test]
    fn bad_text_zero_count_and_index_beyond_count_are_refused_with_the_range() {
        for bad in [
            "", "3", "3/", "/3", "-1/3", "1/-3", "a/b", "1/2/3", "1.5/3", "+1/3",
        ] {
            assert!(
                matches!(with_env(bad, &[]), Err(ShardError::Syntax(_))),
                "{bad}"
            );
        }
        assert_eq!(with_env("0/0", &[]), Err(ShardError::ZeroCount));
        let err = with_env("4/4", &[]).unwrap_err();
        assert_eq!(err, ShardError::IndexOutOfRange { index: 4, count: 4 });
        assert!(err.to_string().contains("0..=3"), "{err}");
        assert!(
            with_env("x/4", &[])
                .unwrap_err()
                .to_string()
                .contains("K/N")
        );
    }

    #[test]
    fn slurm_arrays_need_not_start_at_zero() {
        let slurm = |id: &str, min: &str, count: &str| {
            vec![
                ("SLURM_JOB_ID", "77"),
                ("SLURM_ARRAY_TASK_ID", id),
                ("SLURM_ARRAY_TASK_MIN", min),
                ("SLURM_ARRAY_TASK_COUNT", count),
            ]
            .into_iter()
            .map(|(k, v)| (k, v.to_string()))
            .collect::<Vec<_>>()
        };
        let parse = |text: &str, vars: Vec<(&str, String)>| {
            let vars: Vec<(&str, &str)> = vars.iter().map(|(k, v)| (*k, v.as_str())).collect();
            with_env(text, &vars)
        };
        assert_eq!(
            parse("auto", slurm("0", "0", "4")),
            Ok(Shard { index: 0, count: 4 })
        );
        assert_eq!(
            parse("auto", slurm("16", "1", "16")),
            Ok(Shard {
                index: 15,
                count: 16
            })
        );
        assert_eq!(
            parse("auto/16", slurm("1", "1", "16")),
            Ok(Shard {
                index: 0,
                count: 16
            })
        );
        assert_eq!(
            parse("auto/8", slurm("1", "1", "16")),
            Err(ShardError::CountMismatch { given: 8, env: 16 })
        );
        // --array=1,5: count 2, min 1, task 5 is not shard 1.
        assert!(matches!(
            parse("auto", slurm("5", "1", "2")),
            Err(ShardError::SlurmTaskOffRange { id: 5, .. })
        ));
        // --array=0-12:4 is shards 0..4 of 4.
        let mut stepped = slurm("8", "0", "4");
        stepped.push(("SLURM_ARRAY_TASK_STEP", "4".into()));
        assert_eq!(parse("auto", stepped), Ok(Shard { index: 2, count: 4 }));
        let mut off_step = slurm("6", "0", "4");
        off_step.push(("SLURM_ARRAY_TASK_STEP", "4".into()));
        assert!(parse("auto", off_step).is_err());
        let err = parse("auto", slurm("x", "0", "4")).unwrap_err();
        assert!(
            err.to_string().contains("SLURM_ARRAY_TASK_ID=\"x\""),
            "{err}"
        );
    }

    #[test]
    fn a_slurm_job_without_array_variables_is_an_error() {
        let err = with_env("auto", &[("SLURM_JOB_ID", "77")]).unwrap_err();
        assert_eq!(
            err,
            ShardError::SlurmNotArray {
                missing: "SLURM_ARRAY_TASK_ID"
            }
        );
        assert!(err.to_string().contains("--array"), "{err}");
        let err = with_env(
            "auto",
            &[("SLURM_JOB_ID", "77"), ("SLURM_ARRAY_TASK_ID", "3")],
        )
        .unwrap_err();
        assert_eq!(
            err,
            ShardError::SlurmNotArray {
                missing: "SLURM_ARRAY_TASK_COUNT"
            }
        );
    }

    #[test]
    fn kubernetes_indexed_jobs_take_the_count_from_auto_n() {
        let k8s = [("JOB_COMPLETION_INDEX", "5")];
        assert_eq!(with_env("auto/6", &k8s), Ok(Shard { index: 5, count: 6 }));
        assert_eq!(
            with_env("auto", &k8s),
            Err(ShardError::IndexedJobWithoutCount)
        );
        assert_eq!(
            with_env("auto/5", &k8s),
            Err(ShardError::IndexOutOfRange { index: 5, count: 5 })
        );
        assert_eq!(with_env("auto/0", &k8s), Err(ShardError::ZeroCount));
        assert_eq!(with_env("auto", &[]), Err(ShardError::NoScheduler));
        assert_eq!(with_env("auto/4", &[]), Err(ShardError::NoScheduler));
    }

    #[test]
    fn slices_differ_in_length_by_at_most_one_longer_first() {
        let lens: Vec<usize> = (0..4)
            .map(|k| Shard::new(k, 4).unwrap().slice(10).len())
            .collect();
        assert_eq!(lens, [3, 3, 2, 2]);
        assert_eq!(Shard::new(2, 5).unwrap().slice(2), 2..2);
        assert_eq!(Shard::WHOLE.slice(7), 0..7);
    }

    proptest! {
        #[test]
        fn slices_of_every_shard_partition_the_list_in_order(
            count in 1usize..=64,
            len in 0usize..500,
        ) {
            let mut next = 0;
            for index in 0..count {
                let slice = Shard::new(index, count).unwrap().slice(len);
                prop_assert_eq!(slice.start, next);
                prop_assert!(slice.end >= slice.start);
                prop_assert!(slice.len() == len / count || slice.len() == len / count + 1);
                next = slice.end;
            }
            prop_assert_eq!(next, len);
        }
    }
}
