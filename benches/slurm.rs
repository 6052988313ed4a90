//! `cargo bench --bench slurm`: the batch as the batch guide's Slurm job
//! array on a one-node cluster of Debian's `slurm-wlm` (the tests'
//! harness, `tests/suite/slurm_cluster.rs`; root and `apt-get install
//! slurm-wlm munge` needed, else it says why and stops), against one
//! `exobench batch -j 2` run of the same work, on the tests' facility
//! batch (five submissions, 42 trials of `EXOBENCH_BENCH_SLURM_SECONDS`,
//! 20, s each).
//!
//! - `batch -j 2`: wall time, three runs.
//! - The guide's array (`--array=0-3`, 2 CPUs a task, so one task at a
//!   time here) and its merge; then `-c 1 --array=0-7` (two at a time):
//!   wall time from the first sbatch to the merge's end, and the
//!   scheduler's overhead per task: the array's time to its last task's
//!   end less exobench's own time in the tasks (each log's last line),
//!   per task, over the tasks that can run at once.

mod common;
// The tests' helpers say why they cannot run through this one.
#[allow(dead_code)]
#[path = "../tests/suite/skip.rs"]
mod skip;
#[path = "../tests/suite/slurm_cluster.rs"]
mod slurm_cluster;
#[path = "../tests/suite/submissions.rs"]
mod submissions;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use slurm_cluster::{Cluster, Task};

fn main() {
    let secs: f64 = std::env::var("EXOBENCH_BENCH_SLURM_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20.0);
    println!("{}", common::machine());
    let Some(cluster) = Cluster::start() else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("exobench-bench-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let subs = submissions::facility(&dir, secs);
    let exe = env!("CARGO_BIN_EXE_exobench");

    let mut walls = Vec::new();
    for i in 0..3 {
        let out = dir.join(format!("single_{i}"));
        let t0 = Instant::now();
        let o = Command::new(exe)
            .arg("batch")
            .arg(&subs)
            .arg("--out")
            .arg(&out)
            .args(["-j", "2"])
            .output()
            .unwrap();
        walls.push(t0.elapsed().as_secs_f64());
        assert_eq!(o.status.code(), Some(3));
    }
    walls.sort_by(f64::total_cmp);
    println!(
        "exobench batch -j 2, 42 trials of {secs} s: {:.2} s median (min {:.2}, max {:.2}, 3 runs)",
        walls[1], walls[0], walls[2]
    );

    for (label, extra, tasks, at_once) in [
        ("the guide's --array=0-3 (2 CPUs a task)", "", 4, 1),
        ("-c 1 --array=0-7 (1 CPU a task)", "-c 1", 8, 2),
    ] {
        let out = dir.join(format!("array_{tasks}"));
        let work = dir.join(format!("work_{tasks}"));
        std::fs::create_dir_all(&work).unwrap();
        let deploy = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/batch/deploy");
        let script = format!(
            "jid=$(sbatch --parsable {extra} --array=0-{last} {d}/slurm_batch.sh {subs} {out})
sbatch --parsable --dependency=afterany:$jid {d}/slurm_merge.sh {out}
echo $jid",
            last = tasks - 1,
            d = deploy.display(),
            subs = subs.display(),
            out = out.display()
        );
        let t0 = Instant::now();
        let o = cluster
            .command("bash")
            .args(["-euo", "pipefail", "-c", &script])
            .current_dir(&work)
            .env("EXOBENCH", exe)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let said = String::from_utf8_lossy(&o.stdout).to_string();
        let ids: Vec<&str> = said.split_whitespace().collect();
        let (merge, job) = (ids[0], ids[1]);
        if tasks == 4 {
            println!("\n$ jid=$(sbatch --parsable --array=0-3 …)  # {job}\n$ sbatch --dependency=afterany:$jid …\nSubmitted batch job {merge}");
        }
        let mut last_task = None;
        let mut shown = tasks != 4;
        cluster.wait_job(job, Duration::from_secs(900), |t: &[Task]| {
            if !shown && t.iter().any(|t| t.state() == "RUNNING") {
                shown = true;
                let o = cluster.run("squeue", &[]).unwrap();
                println!("$ squeue\n{}", String::from_utf8_lossy(&o.stdout));
            }
            let done = t.len() == tasks && t.iter().all(Task::ended);
            if done && last_task.is_none() {
                last_task = Some(t0.elapsed().as_secs_f64());
            }
            done
        });
        cluster.wait_job(merge, Duration::from_secs(300), |t| t[0].ended());
        let wall = t0.elapsed().as_secs_f64();
        let tasks_end = last_task.unwrap();
        // exobench's own time, from each task log's last line ("… in 2.31 s").
        let mut own = 0.0;
        for t in 0..tasks {
            let log = std::fs::read_to_string(work.join(format!("exobench-batch-{job}_{t}.log")))
                .unwrap();
            own += log
                .lines()
                .rev()
                .find_map(|l| {
                    l.rsplit_once(" in ")?
                        .1
                        .strip_suffix(" s")?
                        .parse::<f64>()
                        .ok()
                })
                .unwrap_or_else(|| panic!("task {t}'s log has no time: {log}"));
        }
        if tasks == 4 {
            for name in [
                format!("exobench-batch-{job}_0.log"),
                format!("exobench-merge-{merge}.log"),
            ] {
                let log = std::fs::read_to_string(work.join(&name)).unwrap();
                println!("$ cat {name}\n{log}");
            }
        }
        let overhead = (tasks_end - own / at_once as f64) / tasks as f64 * at_once as f64;
        println!(
            "{label}: {wall:.2} s to the merge's end, {tasks_end:.2} s to the last task's end; exobench in the tasks {own:.2} s; scheduler overhead {overhead:.2} s per task"
        );
    }
    drop(cluster);
    let _ = std::fs::remove_dir_all(&dir);
}
