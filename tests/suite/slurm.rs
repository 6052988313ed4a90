//! The batch on a real scheduler: the batch guide's Slurm commands, run as
//! given on a one-node cluster of the test's own (`slurm_cluster.rs`),
//! while one task is killed and another cancelled, both requeued; the
//! merge equals one `exobench batch` run byte for byte.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use super::batch::{root, tree};
use super::common::tmp;
use super::slurm_cluster::{task_processes, Cluster, Task, CLUSTER};
use super::submissions::facility;

/// The shards of the guide's array (`--array=0-3`).
const SHARDS: u32 = 4;

/// The batch guide's Slurm block, as a user copies it.
fn guide_commands() -> String {
    let guide = std::fs::read_to_string(root().join("src/guide/batch.md")).unwrap();
    let start = guide
        .find("```sh\nexport EXOBENCH=")
        .expect("the batch guide has the Slurm block");
    let block = &guide[start + "```sh\n".len()..];
    block[..block.find("```").unwrap()].to_string()
}

/// How many results each shard has written so far. The tasks are writing
/// as this walks: what vanishes or is half there meanwhile is skipped.
fn results_by_shard(out: &Path) -> BTreeMap<u32, usize> {
    fn walk(d: &Path, n: &mut BTreeMap<u32, usize>) {
        for e in std::fs::read_dir(d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, n);
            } else if p.ends_with(exobench::batch::RESULT) {
                let bytes = std::fs::read(&p).unwrap_or_default();
                if let Ok(r) = serde_json::from_slice::<exobench::batch::TrialResult>(&bytes) {
                    *n.entry(exobench::batch::shard_of(&r.id, SHARDS))
                        .or_default() += 1;
                }
            }
        }
    }
    let mut n = BTreeMap::new();
    walk(&out.join("submissions"), &mut n);
    n
}

/// Waits until array task `task` is running and has written at least one
/// of its trials' results (it is mid-run), then returns its exobench.
fn mid_run(cluster: &Cluster, job: &str, task: u32, out: &Path) -> libc::pid_t {
    let exe = PathBuf::from(env!("CARGO_BIN_EXE_exobench"));
    let end = Instant::now() + Duration::from_secs(120);
    loop {
        let pids = task_processes(&exe, "batch", job, task);
        let done = results_by_shard(out).get(&task).copied().unwrap_or(0);
        if let [pid] = pids[..] {
            if done >= 1 {
                return pid;
            }
        }
        assert!(
            Instant::now() < end,
            "task {task} never seen mid-run: {:?}{}",
            cluster
                .tasks(job)
                .iter()
                .map(Task::summary)
                .collect::<Vec<_>>(),
            cluster.logs_tail()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn the_guide_s_slurm_array_and_merge_survive_a_killed_and_a_cancelled_task_and_equal_one_run() {
    let _one = CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    let Some(cluster) = Cluster::start() else {
        return;
    };
    let dir = tmp();
    let subs = facility(dir.path(), 60.0);
    let exe = env!("CARGO_BIN_EXE_exobench");
    let single = dir.path().join("single");
    let o = Command::new(exe)
        .arg("batch")
        .arg(&subs)
        .arg("--out")
        .arg(&single)
        .args(["-j", "2"])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    // The guide's commands, word for word but for the two folders and the
    // binary, from a working folder (where the logs go) with the checkout's
    // deploy scripts at the path the guide gives.
    let commands = guide_commands();
    // The README has no copy of them: it sends a user to the guide.
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    assert!(
        readme.contains("Slurm") && readme.contains("`exobench::guide`"),
        "the README points to the guide's Slurm commands"
    );
    assert!(commands.lines().filter(|l| l.contains("sbatch")).count() >= 2);
    let work = dir.path().join("work");
    std::fs::create_dir_all(work.join("src/batch")).unwrap();
    std::os::unix::fs::symlink(
        root().join("src/batch/deploy"),
        work.join("src/batch/deploy"),
    )
    .unwrap();
    let out = dir.path().join("out");
    let script = commands
        .replace("/opt/exobench/bin/exobench", exe)
        .replace(" SUBMISSIONS", &format!(" {}", subs.display()))
        .replace(" OUT", &format!(" {}", out.display()))
        + "echo \"array $jid\"\n";
    let o = cluster
        .command("bash")
        .args(["-euo", "pipefail", "-c", &script])
        .current_dir(&work)
        // Not on PATH: the tasks find exobench through EXOBENCH alone.
        .env("PATH", "/usr/local/bin:/usr/bin:/bin")
        // A facility's memory, through sbatch's own variable, over the
        // scripts' default (2G).
        .env("SBATCH_MEM_PER_NODE", "1536M")
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success(),
        "{said}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let job = said
        .lines()
        .find_map(|l| l.strip_prefix("array "))
        .unwrap()
        .trim()
        .to_string();
    let merge_job = said
        .lines()
        .find_map(|l| l.strip_prefix("Submitted batch job "))
        .expect("sbatch said the merge's job")
        .trim()
        .to_string();

    // Task 0, mid-run: its exobench killed, so the task fails.
    let pid = mid_run(&cluster, &job, 0, &out);
    unsafe { libc::kill(pid, libc::SIGKILL) };
    let t0 = format!("{job}_0");
    cluster.wait_job(&t0, Duration::from_secs(60), |t| t[0].state() == "FAILED");
    // Its output is partial now: a merge refuses it, naming the shard,
    // and writes nothing.
    let o = Command::new(exe)
        .args(["merge"])
        .arg(&out)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    // Task 1 may have begun by now (the killed task freed the CPUs): then
    // it is named as started too.
    let alone = err.contains("shard 0 of 4 started and has not finished")
        && err.contains("shard 1, 2, 3 of 4 has not started");
    let with_1 = err.contains("shard 0, 1 of 4 started and has not finished")
        && err.contains("shard 2, 3 of 4 has not started");
    assert!(
        (alone || with_1) && err.contains("no shard_0_of_4.json"),
        "{err}"
    );
    assert!(!out.join("leaderboard").exists() && !out.join("failures.csv").exists());
    let o = cluster.run("scontrol", &["requeue", &t0]).unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // Task 1, mid-run: cancelled, then requeued.
    mid_run(&cluster, &job, 1, &out);
    let t1 = format!("{job}_1");
    let o = cluster.run("scancel", &[&t1]).unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    cluster.wait_job(&t1, Duration::from_secs(60), |t| {
        t[0].state() == "CANCELLED"
    });
    let o = cluster.run("scontrol", &["requeue", &t1]).unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // A chain after the merge, as a facility's publishing step would be.
    let o = cluster
        .run(
            "sbatch",
            &[
                "--parsable",
                &format!("--dependency=afterok:{merge_job}"),
                "--output=/dev/null",
                "--wrap=true",
            ],
        )
        .unwrap();
    let after = String::from_utf8_lossy(&o.stdout).trim().to_string();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let tasks = cluster.wait_job(&job, Duration::from_secs(240), |t| {
        t.len() == SHARDS as usize && t.iter().all(Task::ended)
    });
    let merged = cluster.wait_job(&merge_job, Duration::from_secs(120), |t| t[0].ended());
    cluster.wait_job(&after, Duration::from_secs(60), |t| t[0].ended());
    let states: Vec<String> = tasks.iter().map(Task::summary).collect();
    // Every task completed, the two requeued once each; failed trials are
    // not a failed task, so the merge's afterok chain ran.
    for t in &tasks {
        assert_eq!(
            (t.state(), t.field("ExitCode")),
            ("COMPLETED", Some("0:0")),
            "{states:?}"
        );
        // The scripts' CPUs, the variable's memory.
        assert_eq!(t.field("MinCPUsNode"), Some("2"), "{}", t.line);
        assert_eq!(t.field("MinMemoryNode"), Some("1.50G"), "{}", t.line);
        let restarts = if t.index() < Some(2) { "1" } else { "0" };
        assert_eq!(t.field("Restarts"), Some(restarts), "{states:?}");
    }
    assert_eq!(merged[0].state(), "COMPLETED", "{}", merged[0].line);
    assert_eq!(cluster.tasks(&after)[0].state(), "COMPLETED");

    // The merge gives what one run gives, byte for byte, but for the
    // shards' own summaries; no temporary file is left.
    let mut got = tree(&out);
    let summaries: Vec<PathBuf> = got
        .keys()
        .filter(|p| p.to_string_lossy().starts_with("shard_"))
        .cloned()
        .collect();
    assert_eq!(summaries.len(), SHARDS as usize, "{summaries:?}");
    for p in &summaries {
        got.remove(p);
    }
    let want = tree(&single);
    let temps: Vec<&PathBuf> = got
        .keys()
        .filter(|p| p.to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(temps.is_empty(), "{temps:?}");
    assert!(!got
        .keys()
        .any(|p| p.to_string_lossy().ends_with(".started")));
    let differ: Vec<&PathBuf> = want
        .keys()
        .chain(got.keys())
        .filter(|p| want.get(*p) != got.get(*p))
        .collect();
    assert!(differ.is_empty(), "differ from one run: {differ:?}");
    assert!(want.keys().any(|p| p.starts_with("leaderboard")));
    let failures = String::from_utf8_lossy(&want[Path::new("failures.csv")]).to_string();
    assert_eq!(failures.lines().count(), 1 + 3, "{failures}");

    // The logs, where the scripts say: each task's and the merge's.
    for t in 0..SHARDS {
        let log = std::fs::read_to_string(work.join(format!("exobench-batch-{job}_{t}.log")))
            .unwrap_or_else(|e| panic!("task {t}'s log: {e}"));
        assert!(log.contains(&format!("shard {t}/4")), "{log}");
    }
    let log =
        std::fs::read_to_string(work.join(format!("exobench-merge-{merge_job}.log"))).unwrap();
    assert!(
        log.contains("3 failures") && log.contains("failed: lab_e/typo"),
        "{log}"
    );
}
