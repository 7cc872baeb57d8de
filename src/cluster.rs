//! What a cluster scheduler tells a task: which shard of the sequence it renders
//! (`render --shard-from-env`), so the same binary runs under Slurm and Kubernetes unwrapped.
//!
//! - Slurm job arrays: index `(SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN) / SLURM_ARRAY_TASK_STEP`
//!   of `SLURM_ARRAY_TASK_COUNT` (0-based ids; `--array=0-N%K`). A rerun of some tasks
//!   (`sbatch --array=3`) makes Slurm report a count of 1 and a minimum of 3, so when
//!   `REGOLITH_SHARDS` is set it pins the count and the array ids are the shard indices
//!   themselves, 0 to N-1; the shipped batch script always sets it.
//! - Kubernetes Indexed Jobs: index `JOB_COMPLETION_INDEX` of `REGOLITH_SHARDS` (set it to the
//!   Job's `completions`).
//!
//! Index k (0-based) is `--shard k+1/N`: rows k, k+N, k+2N, ... of the trajectory.

use crate::error::{Error, Result};

pub const SLURM_ID: &str = "SLURM_ARRAY_TASK_ID";
pub const SLURM_COUNT: &str = "SLURM_ARRAY_TASK_COUNT";
pub const SLURM_MIN: &str = "SLURM_ARRAY_TASK_MIN";
pub const SLURM_MAX: &str = "SLURM_ARRAY_TASK_MAX";
pub const SLURM_STEP: &str = "SLURM_ARRAY_TASK_STEP";
pub const K8S_INDEX: &str = "JOB_COMPLETION_INDEX";
pub const SHARDS: &str = "REGOLITH_SHARDS";

const OPTION: &str = "--shard-from-env";

/// The shard (1-based I, N) from the environment, read through `var`.
pub fn shard_from_env(var: impl Fn(&str) -> Option<String>) -> Result<(u32, u32)> {
    let bad = |m: String| Error::input(OPTION, m);
    let number = |name: &str| -> Result<Option<u64>> {
        match var(name) {
            None => Ok(None),
            Some(v) => v
                .trim()
                .parse::<u64>()
                .map(Some)
                .map_err(|_| bad(format!("{name}=`{v}`: expected a non-negative integer"))),
        }
    };
    let shards = number(SHARDS)?;
    if shards == Some(0) {
        return Err(bad(format!("{SHARDS}=0: expected at least 1 shard")));
    }
    let (index, count) = match (number(SLURM_ID)?, number(K8S_INDEX)?) {
        (Some(_), Some(_)) => {
            return Err(bad(format!(
                "both {SLURM_ID} (Slurm) and {K8S_INDEX} (Kubernetes) are set; expected the variables of one scheduler"
            )));
        }
        (None, None) => {
            return Err(bad(format!(
                "neither {SLURM_ID} (a Slurm job array, sbatch --array) nor {K8S_INDEX} (a Kubernetes Indexed Job, with {SHARDS}) is set"
            )));
        }
        (None, Some(index)) => {
            let n = shards.ok_or_else(|| {
                bad(format!("{K8S_INDEX}={index} is set but {SHARDS} is not; set it to the Job's spec.completions"))
            })?;
            if index >= n {
                return Err(bad(format!("{K8S_INDEX}={index} is not below {SHARDS}={n}; expected 0 to {}", n - 1)));
            }
            (index, n)
        }
        (Some(id), None) => match shards {
            Some(n) => {
                if id >= n {
                    return Err(bad(format!(
                        "{SLURM_ID}={id} is not below {SHARDS}={n}: with {SHARDS} set, the array ids are the shard indices 0 to {}",
                        n - 1
                    )));
                }
                (id, n)
            }
            None => {
                let count = number(SLURM_COUNT)?.ok_or_else(|| {
                    bad(format!(
                        "{SLURM_ID}={id} is set but {SLURM_COUNT} is not; set {SHARDS} to the number of shards"
                    ))
                })?;
                let min = number(SLURM_MIN)?.unwrap_or(0);
                let step = number(SLURM_STEP)?.unwrap_or(1).max(1);
                if id < min || (id - min) % step != 0 {
                    return Err(bad(format!(
                        "{SLURM_ID}={id} is not on the array's range ({SLURM_MIN}={min}, {SLURM_STEP}={step})"
                    )));
                }
                if let Some(max) = number(SLURM_MAX)?
                    && (max < min || (max - min) / step + 1 != count)
                {
                    return Err(bad(format!(
                        "the array ids are not one range: {SLURM_MIN}={min}, {SLURM_MAX}={max}, {SLURM_STEP}={step} but {SLURM_COUNT}={count}; submit --array=0-{}, or set {SHARDS} and use the shard indices as ids",
                        count.saturating_sub(1)
                    )));
                }
                let index = (id - min) / step;
                if index >= count {
                    return Err(bad(format!("{SLURM_ID}={id} gives index {index}, not below {SLURM_COUNT}={count}")));
                }
                (index, count)
            }
        },
    };
    let n = u32::try_from(count).map_err(|_| bad(format!("{count} shards: expected at most {}", u32::MAX)))?;
    Ok((index as u32 + 1, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let v: Vec<(String, String)> = pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        move |name| v.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone())
    }

    fn err(pairs: &[(&str, &str)]) -> String {
        let e = shard_from_env(env(pairs)).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        e.to_string()
    }

    #[test]
    fn slurm_arrays_map_to_shards() {
        let full = |id: &str| {
            shard_from_env(env(&[
                (SLURM_ID, id),
                (SLURM_COUNT, "6"),
                (SLURM_MIN, "0"),
                (SLURM_MAX, "5"),
                (SLURM_STEP, "1"),
            ]))
            .unwrap()
        };
        assert_eq!(full("0"), (1, 6));
        assert_eq!(full("5"), (6, 6));
        // An array from 1: MIN is subtracted.
        let from_one = env(&[(SLURM_ID, "3"), (SLURM_COUNT, "4"), (SLURM_MIN, "1"), (SLURM_MAX, "4")]);
        assert_eq!(shard_from_env(from_one).unwrap(), (3, 4));
        // A stepped array: 0, 2, 4.
        let stepped =
            env(&[(SLURM_ID, "4"), (SLURM_COUNT, "3"), (SLURM_MIN, "0"), (SLURM_MAX, "4"), (SLURM_STEP, "2")]);
        assert_eq!(shard_from_env(stepped).unwrap(), (3, 3));
        // A rerun of task 3 alone, with the count pinned: the id is the index.
        let rerun = env(&[(SLURM_ID, "3"), (SLURM_COUNT, "1"), (SLURM_MIN, "3"), (SLURM_MAX, "3"), (SHARDS, "6")]);
        assert_eq!(shard_from_env(rerun).unwrap(), (4, 6));
    }

    #[test]
    fn kubernetes_indexed_jobs_map_to_shards() {
        assert_eq!(shard_from_env(env(&[(K8S_INDEX, "0"), (SHARDS, "4")])).unwrap(), (1, 4));
        assert_eq!(shard_from_env(env(&[(K8S_INDEX, "3"), (SHARDS, "4")])).unwrap(), (4, 4));
    }

    #[test]
    fn missing_or_inconsistent_variables_are_named() {
        assert!(err(&[]).contains(SLURM_ID) && err(&[]).contains(K8S_INDEX));
        assert!(err(&[(K8S_INDEX, "1")]).contains(SHARDS));
        assert!(err(&[(K8S_INDEX, "4"), (SHARDS, "4")]).contains("not below REGOLITH_SHARDS=4"));
        assert!(err(&[(K8S_INDEX, "x"), (SHARDS, "4")]).contains("JOB_COMPLETION_INDEX=`x`"));
        assert!(err(&[(SLURM_ID, "1"), (K8S_INDEX, "1")]).contains("both"));
        assert!(err(&[(SLURM_ID, "1")]).contains(SLURM_COUNT));
        assert!(
            err(&[(SLURM_ID, "3"), (SLURM_COUNT, "1"), (SLURM_MIN, "3"), (SHARDS, "3")])
                .contains("shard indices 0 to 2")
        );
        // A rerun without the pinned count: Slurm says one task from 3 to 3, which is consistent
        // (index 0 of 1), so only a list of ids that is not a range can be caught.
        assert!(
            err(&[(SLURM_ID, "7"), (SLURM_COUNT, "3"), (SLURM_MIN, "1"), (SLURM_MAX, "7")]).contains("not one range")
        );
        assert!(err(&[(SLURM_ID, "0"), (SLURM_COUNT, "2"), (SLURM_MIN, "1")]).contains("not on the array"));
        assert!(err(&[(SHARDS, "0"), (K8S_INDEX, "0")]).contains("at least 1"));
    }
}
