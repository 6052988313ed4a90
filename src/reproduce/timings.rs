//! Where a reproduction's time goes: per stage, the wall time the workers
//! spent in it and the CPU time of the threads that ran it, each summed
//! over the workers (two workers in one stage for 10 s make 20 s). Not in
//! `summary.json` or the report, whose bytes depend on the seed only.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::Instant;

/// One stage's time.
#[derive(Debug, Clone, PartialEq)]
pub struct StageTime {
    /// The stage: `calibration: simulate`, `cross-validation: mlp`, ….
    pub stage: String,
    /// Times it ran (subjects, trials, sessions).
    pub runs: usize,
    /// Wall time in it, summed over the workers, s.
    pub wall_s: f64,
    /// CPU time of the threads that ran it, s: a training on threads of
    /// its own (one subject, or one worker) counts only its calling thread.
    pub cpu_s: f64,
}

/// The stages' times as they run, on any worker.
#[derive(Debug, Default)]
pub(crate) struct Timings {
    stages: Mutex<BTreeMap<String, StageTime>>,
}

/// This thread's CPU time, s.
fn thread_cpu_s() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given, which lives
    // through the call.
    let ok = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0;
    if ok {
        ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
    } else {
        0.0
    }
}

impl Timings {
    /// Runs `f` as (part of) `stage`.
    pub(crate) fn time<T>(&self, stage: &str, f: impl FnOnce() -> T) -> T {
        let (wall, cpu) = (Instant::now(), thread_cpu_s());
        let out = f();
        let (wall_s, cpu_s) = (wall.elapsed().as_secs_f64(), thread_cpu_s() - cpu);
        let mut stages = self.stages.lock().unwrap_or_else(|e| e.into_inner());
        let s = stages.entry(stage.to_owned()).or_insert_with(|| StageTime {
            stage: stage.to_owned(),
            runs: 0,
            wall_s: 0.0,
            cpu_s: 0.0,
        });
        s.runs += 1;
        s.wall_s += wall_s;
        s.cpu_s += cpu_s;
        out
    }

    /// Every stage's time, in the order of the stage names.
    pub(crate) fn into_stages(self) -> Vec<StageTime> {
        self.stages
            .into_inner()
            .unwrap_or_else(|e| e.into_inner())
            .into_values()
            .collect()
    }
}
