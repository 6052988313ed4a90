//! The Slurm tests' harness (the benches include it too): a one-node
//! cluster of Debian's `slurm-wlm` and `munge`, all of it in a temporary
//! folder of its own: a MUNGE key and socket, a `slurm.conf` whose node is
//! this machine (its CPUs and memory as `slurmd -C` reads them), and
//! `munged`, `slurmctld` and `slurmd` as child processes, on loopback
//! ports picked free. Dropped, it cancels its jobs and stops the daemons
//! by their PIDs, however the test ends.
#![allow(dead_code)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// One cluster at a time: each takes the machine's CPUs whole.
pub static CLUSTER: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A requeued task waits this long (`cred_expire`, 120 s by default) to
/// start again.
pub const CRED_EXPIRE_S: u32 = 5;

/// What the cluster runs: its daemons and the client commands.
const PROGRAMS: [&str; 8] = [
    "munged",
    "slurmctld",
    "slurmd",
    "sbatch",
    "sinfo",
    "squeue",
    "scontrol",
    "scancel",
];

/// A running one-node cluster.
pub struct Cluster {
    /// Its folder: key, socket, configuration, state, logs.
    pub dir: PathBuf,
    pub conf: PathBuf,
    /// The node's name (this host's) and CPUs.
    pub node: String,
    pub cpus: u32,
    daemons: Vec<(&'static str, Child)>,
}

impl Cluster {
    /// The cluster, or `None` after printing why not.
    pub fn start() -> Option<Cluster> {
        if unsafe { libc::geteuid() } != 0 {
            super::skip::skip(
                "root (slurmd starts each job as its user)",
                "run the tests as root",
            );
            return None;
        }
        if let Some(missing) = PROGRAMS.iter().find(|p| which(p).is_none()) {
            super::skip::skip(&format!("`{missing}`"), "apt-get install slurm-wlm munge");
            return None;
        }
        match Cluster::try_start() {
            Ok(c) => Some(c),
            Err(why) => {
                super::skip::skip(
                    &format!("a one-node Slurm cluster (it did not start: {why})"),
                    "apt-get install slurm-wlm munge",
                );
                None
            }
        }
    }

    fn try_start() -> Result<Cluster, String> {
        let d = std::env::temp_dir().join(format!("exobench-slurm-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir(&d).map_err(|e| format!("{}: {e}", d.display()))?;
        // munged wants every folder above its socket searchable by all.
        set_mode(&d, 0o711)?;
        for sub in ["state", "spool", "munge"] {
            std::fs::create_dir(d.join(sub)).map_err(|e| e.to_string())?;
        }
        set_mode(&d.join("munge"), 0o755)?;
        let key = d.join("munge.key");
        let mut bytes = [0u8; 128];
        std::fs::File::open("/dev/urandom")
            .and_then(|mut f| f.read_exact(&mut bytes))
            .map_err(|e| format!("/dev/urandom: {e}"))?;
        std::fs::write(&key, bytes).map_err(|e| e.to_string())?;
        set_mode(&key, 0o600)?;
        let socket = d.join("munge/munge.socket");

        let node = std::fs::read_to_string("/proc/sys/kernel/hostname")
            .map_err(|e| e.to_string())?
            .trim()
            .split('.')
            .next()
            .unwrap_or("localhost")
            .to_string();
        // The node as slurmd finds it: `NodeName=x CPUs=2 Boards=1 ...`.
        let probe = Command::new(which("slurmd").unwrap())
            .arg("-C")
            .output()
            .map_err(|e| e.to_string())?;
        let found = String::from_utf8_lossy(&probe.stdout);
        let hardware: Vec<&str> = found
            .lines()
            .next()
            .unwrap_or("")
            .split_whitespace()
            .filter(|w| !w.starts_with("NodeName="))
            .collect();
        let cpus: u32 = hardware
            .iter()
            .find_map(|w| w.strip_prefix("CPUs=")?.parse().ok())
            .ok_or_else(|| format!("`slurmd -C` gave no CPUs: {found}"))?;
        let (ctld_port, node_port) = (free_port()?, free_port()?);
        let s = d.display();
        let conf = d.join("slurm.conf");
        let text = format!(
            "# exobench's test cluster: one node, this machine, on loopback.
ClusterName=exobench
SlurmctldHost={node}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={node_port}
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={s}/munge/munge.socket,cred_expire={CRED_EXPIRE_S}
SlurmUser=root
SlurmdUser=root
StateSaveLocation={s}/state
SlurmdSpoolDir={s}/spool
SlurmctldPidFile={s}/slurmctld.pid
SlurmdPidFile={s}/slurmd.pid
SlurmctldLogFile={s}/slurmctld.log
SlurmdLogFile={s}/slurmd.log
# No cgroups here: processes tracked by their parents, tasks unbound.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
MpiDefault=none
ReturnToService=2
# Finished jobs stay in scontrol's view for the test's checks.
MinJobAge=3600
NodeName={node} NodeAddr=127.0.0.1 {hw} State=UNKNOWN
PartitionName=main Nodes=ALL Default=YES MaxTime=INFINITE State=UP
",
            hw = hardware.join(" ")
        );
        std::fs::write(&conf, text).map_err(|e| e.to_string())?;
        let mut c = Cluster {
            dir: d.clone(),
            conf,
            node: node.clone(),
            cpus,
            daemons: Vec::new(),
        };
        // A daemon in the foreground, its output in the folder, its PID kept.
        let start = |c: &mut Cluster, name: &'static str, args: &[String]| -> Result<(), String> {
            let log = |suffix: &str| {
                std::fs::File::create(d.join(format!("{name}{suffix}.out")))
                    .map(Stdio::from)
                    .map_err(|e| e.to_string())
            };
            let child = Command::new(which(name).unwrap())
                .args(args)
                .stdout(log("")?)
                .stderr(log(".err")?)
                .spawn()
                .map_err(|e| format!("{name}: {e}"))?;
            c.daemons.push((name, child));
            Ok(())
        };
        let munged = [
            "--foreground".to_string(),
            format!("--socket={}", socket.display()),
            format!("--key-file={}", key.display()),
            format!("--pid-file={s}/munged.pid"),
            format!("--log-file={s}/munged.log"),
            format!("--seed-file={s}/munged.seed"),
        ];
        start(&mut c, "munged", &munged)?;
        c.wait_for(Duration::from_secs(10), "munged's socket", |_| {
            socket.exists()
        })?;
        let conf = c.conf.display().to_string();
        start(
            &mut c,
            "slurmctld",
            &["-D".into(), "-f".into(), conf.clone()],
        )?;
        let slurmd = ["-D".into(), "-f".into(), conf, "-N".into(), node.clone()];
        start(&mut c, "slurmd", &slurmd)?;
        c.wait_for(Duration::from_secs(30), "the node idle in sinfo", |c| {
            c.run("sinfo", &["-h", "-o", "%t"])
                .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
        })?;
        Ok(c)
    }

    /// Polls `ready` every 100 ms for up to `within`; an error naming
    /// `what` and every daemon's log tail if it never holds or a daemon ends.
    pub fn wait_for(
        &mut self,
        within: Duration,
        what: &str,
        mut ready: impl FnMut(&Cluster) -> bool,
    ) -> Result<(), String> {
        let end = Instant::now() + within;
        loop {
            if ready(self) {
                return Ok(());
            }
            let ended = self
                .daemons
                .iter_mut()
                .find_map(|(name, child)| Some((*name, child.try_wait().ok()??)));
            if let Some((name, status)) = ended {
                return Err(format!("{name} ended ({status}): {}", self.logs_tail()));
            }
            if Instant::now() > end {
                return Err(format!("no {what} within {within:?}: {}", self.logs_tail()));
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// The last lines of each daemon's log, for a failure's message.
    pub fn logs_tail(&self) -> String {
        let mut out = String::new();
        for name in [
            "munged.log",
            "munged.err.out",
            "slurmctld.log",
            "slurmd.log",
        ] {
            let text = std::fs::read_to_string(self.dir.join(name)).unwrap_or_default();
            let lines: Vec<&str> = text.lines().collect();
            let tail = lines[lines.len().saturating_sub(5)..].join("\n  ");
            out.push_str(&format!("\n{name}:\n  {tail}"));
        }
        out
    }

    /// A Slurm client command against this cluster.
    pub fn command(&self, program: &str) -> Command {
        let mut c = Command::new(which(program).unwrap_or(program.into()));
        c.env("SLURM_CONF", &self.conf);
        c
    }

    /// [`Cluster::command`] run to its end.
    pub fn run(&self, program: &str, args: &[&str]) -> std::io::Result<Output> {
        self.command(program).args(args).output()
    }

    /// Each task of job `id` (an array's, or the job alone) as scontrol
    /// shows it: task id (`None` for a job that is not an array) and its
    /// fields.
    pub fn tasks(&self, id: &str) -> Vec<Task> {
        let o = self
            .run("scontrol", &["show", "job", "-o", id])
            .expect("scontrol runs");
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter(|l| l.starts_with("JobId="))
            .map(|l| Task {
                line: l.to_string(),
            })
            .collect()
    }

    /// Waits (on scontrol's states, polled every 200 ms) until `done`
    /// holds for job `id`'s tasks; panics with them after `within`.
    pub fn wait_job(
        &self,
        id: &str,
        within: Duration,
        mut done: impl FnMut(&[Task]) -> bool,
    ) -> Vec<Task> {
        let end = Instant::now() + within;
        loop {
            let tasks = self.tasks(id);
            if !tasks.is_empty() && done(&tasks) {
                return tasks;
            }
            if Instant::now() > end {
                let states: Vec<String> = tasks.iter().map(Task::summary).collect();
                panic!(
                    "job {id} not done within {within:?}: {states:?}{}",
                    self.logs_tail()
                );
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }
}

/// One job (or array task) as `scontrol show job -o` gives it.
pub struct Task {
    pub line: String,
}

impl Task {
    /// A field's value: `JobState`, `ExitCode`, `ArrayTaskId`, `Restarts`.
    pub fn field(&self, name: &str) -> Option<&str> {
        let key = format!("{name}=");
        self.line
            .split_whitespace()
            .find_map(|w| w.strip_prefix(key.as_str()))
    }

    pub fn state(&self) -> &str {
        self.field("JobState").unwrap_or("")
    }

    /// The array task id, where the job is one task of an array.
    pub fn index(&self) -> Option<u32> {
        self.field("ArrayTaskId")?.parse().ok()
    }

    /// Finished, however: nothing more will happen to it unless requeued.
    pub fn ended(&self) -> bool {
        matches!(
            self.state(),
            "COMPLETED" | "FAILED" | "CANCELLED" | "TIMEOUT" | "NODE_FAIL" | "OUT_OF_MEMORY"
        )
    }

    pub fn summary(&self) -> String {
        format!(
            "{}:{} exit {} restarts {}",
            self.field("ArrayTaskId")
                .or(self.field("JobId"))
                .unwrap_or("?"),
            self.state(),
            self.field("ExitCode").unwrap_or("?"),
            self.field("Restarts").unwrap_or("?")
        )
    }
}

impl Drop for Cluster {
    /// Jobs cancelled (their processes are slurmstepd's, not ours), then
    /// each daemon stopped by its PID: SIGTERM, SIGKILL after 10 s.
    fn drop(&mut self) {
        if !self.daemons.is_empty() {
            let _ = self.run("scancel", &["--user=root"]);
            let end = Instant::now() + Duration::from_secs(15);
            while Instant::now() < end {
                let left = self
                    .run("squeue", &["-h", "-t", "R,CG,PD", "-o", "%i"])
                    .map(|o| o.stdout.is_empty())
                    .unwrap_or(true);
                if left {
                    break;
                }
                std::thread::sleep(Duration::from_millis(200));
            }
        }
        // The reverse of their start: slurmd, slurmctld, munged.
        while let Some((_, mut child)) = self.daemons.pop() {
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
            let end = Instant::now() + Duration::from_secs(10);
            while Instant::now() < end {
                if let Ok(Some(_)) = child.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
            if let Ok(None) = child.try_wait() {
                let _ = child.kill();
            }
            let _ = child.wait();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The processes of `program` (its path) with first argument `arg` run by
/// array task `task` of job `job`, by their environment.
pub fn task_processes(program: &Path, arg: &str, job: &str, task: u32) -> Vec<libc::pid_t> {
    let want_job = format!("SLURM_ARRAY_JOB_ID={job}");
    let want_task = format!("SLURM_ARRAY_TASK_ID={task}");
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    let program = std::fs::canonicalize(program).unwrap_or(program.to_path_buf());
    entries
        .filter_map(|e| {
            let pid: libc::pid_t = e.ok()?.file_name().to_str()?.parse().ok()?;
            let exe = std::fs::read_link(format!("/proc/{pid}/exe")).ok()?;
            let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
            if exe != program || cmdline.split(|b| *b == 0).nth(1) != Some(arg.as_bytes()) {
                return None;
            }
            let env = std::fs::read(format!("/proc/{pid}/environ")).ok()?;
            let vars: Vec<&[u8]> = env.split(|b| *b == 0).collect();
            let has = |w: &str| vars.contains(&w.as_bytes());
            (has(&want_job) && has(&want_task)).then_some(pid)
        })
        .collect()
}

fn which(program: &str) -> Option<PathBuf> {
    std::env::var_os("PATH")
        .into_iter()
        .flat_map(|p| std::env::split_paths(&p).collect::<Vec<_>>())
        .chain(["/usr/sbin".into(), "/sbin".into()])
        .map(|d| d.join(program))
        .find(|p| p.is_file())
}

fn set_mode(p: &Path, mode: u32) -> Result<(), String> {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode))
        .map_err(|e| format!("{}: {e}", p.display()))
}

/// A loopback TCP port no one listens on now.
fn free_port() -> Result<u16, String> {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .map_err(|e| format!("no free port: {e}"))
}
