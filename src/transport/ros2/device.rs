//! A lab's ROS 2 exoskeleton as a [`Device`]: its state topics (the
//! testbed's ingest map) read as sensor frames on the testbed's grid, and
//! exobench's torques published on its command topic (the testbed's
//! `device.ros2.command`, a `std_msgs/msg/Float64MultiArray` as a
//! `ros2_control` forward command controller takes it).
//!
//! DDS allocates and takes locks, so it runs on a thread of its own: the
//! tick hands commands to it and takes frames from it through bounded
//! queues, never waiting and never allocating. Nothing is published before
//! the session's first torque command (the operator's arm); from then on
//! every command is, and a command of the motors off is published as zero
//! torque. When the thread ends it publishes zero once more.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use super::guardian::{Guardian, Pipe};
use crate::device::{Command, Device, Mode, SensorFrame, ACTUATED};
use crate::error::{Error, Result};
use crate::transport::ros2::command::{CommandEncoder, Stamper};
use crate::transport::ros2::dds::{Graph, RawMessage, Writer};
use crate::transport::ros2::topics::Topics;

/// What the DDS thread counts, read by the tick's side.
#[derive(Debug, Default)]
struct Counters {
    state_messages: AtomicU64,
    bad_state_messages: AtomicU64,
    grid_points: AtomicU64,
    grid_skipped: AtomicU64,
    frames_dropped: AtomicU64,
    published: AtomicU64,
    zeros_published: AtomicU64,
    held_before_arm: AtomicU64,
    publish_failed: AtomicU64,
}

/// The ROS 2 device.
pub struct Ros2Device {
    frames: Receiver<SensorFrame>,
    commands: SyncSender<Command>,
    stop: Arc<AtomicBool>,
    io: Option<JoinHandle<()>>,
    counters: Arc<Counters>,
    superseded: u64,
    commands_dropped: u64,
    thread: std::os::unix::thread::RawPthread,
    /// The frame `start` waited for, for the first read.
    first: Option<SensorFrame>,
    start_wait: Duration,
    /// Publishes zero torque should this process die; dismissed after the
    /// session's own last zero.
    guardian: Option<Guardian>,
}

/// Where each actuated joint's torque goes in the command's `data`.
pub type JointOrder = [usize; ACTUATED];

/// How commands go out: the writer, the message encoder, and each
/// actuated joint's place in the message.
pub struct Commander {
    /// The command topic's writer.
    pub writer: Writer,
    /// The command type's encoder, with the controller's joints in order.
    pub encoder: CommandEncoder,
    /// Each actuated joint's place.
    pub order: JointOrder,
}

impl Ros2Device {
    /// Starts the DDS thread: `topics` subscribed in `graph`, commands
    /// published by `out`, each joint's torque at `out.order[joint]`.
    /// `start_wait` bounds how long [`Device::start`] waits for the lab's
    /// first state. `guardian` publishes zero torque should this process
    /// die; its pipe goes to the DDS thread, which tells it when torque is
    /// first commanded.
    pub fn start(
        graph: Graph,
        topics: Topics,
        out: Commander,
        start_wait: Duration,
        mut guardian: Option<Guardian>,
    ) -> Result<Self> {
        let pipe = guardian.as_mut().and_then(Guardian::pipe);
        let (frame_tx, frames) = sync_channel::<SensorFrame>(64);
        let (commands, cmd_rx) = sync_channel::<Command>(64);
        let stop = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(Counters::default());
        let io = {
            let (stop, counters) = (stop.clone(), counters.clone());
            std::thread::Builder::new()
                .name("ros2-io".into())
                .spawn(move || {
                    io_loop(graph, topics, out, frame_tx, cmd_rx, &stop, &counters, pipe)
                })
                .map_err(|e| Error::io(std::path::Path::new("ros2"), e))?
        };
        use std::os::unix::thread::JoinHandleExt;
        let thread = io.as_pthread_t();
        Ok(Ros2Device {
            frames,
            commands,
            stop,
            io: Some(io),
            counters,
            superseded: 0,
            commands_dropped: 0,
            thread,
            first: None,
            start_wait,
            guardian,
        })
    }

    /// The DDS thread, which takes the tick's real-time provisions.
    pub fn thread(&self) -> std::os::unix::thread::RawPthread {
        self.thread
    }
}

#[allow(clippy::too_many_arguments)]
fn io_loop(
    graph: Graph,
    mut topics: Topics,
    out: Commander,
    frames: SyncSender<SensorFrame>,
    commands: Receiver<Command>,
    stop: &AtomicBool,
    c: &Counters,
    mut guardian: Option<Pipe>,
) {
    let Commander {
        writer,
        mut encoder,
        order,
    } = out;
    let mut stamper = Stamper::default();
    let mut live = false;
    let mut last_zero = true;
    let mut data = [0.0; ACTUATED];
    // The last command's session time, and when it came: the closing
    // zero's stamp follows on from it.
    let mut sent_at = (0.0, std::time::Instant::now());
    let mut publish = |torque: &[f64; ACTUATED], t: f64| {
        for (j, x) in torque.iter().enumerate() {
            data[order[j]] = *x;
        }
        let msg = RawMessage(encoder.encode(stamper.stamp(t), &data).to_vec());
        match writer.write(msg, None) {
            Ok(()) => c.published.fetch_add(1, Ordering::Relaxed),
            Err(_) => c.publish_failed.fetch_add(1, Ordering::Relaxed),
        };
    };
    while !stop.load(Ordering::Relaxed) {
        let took = topics.poll(|_, _, _, _| Ok(())).unwrap_or(false);
        while let Some(g) = topics.next_frame() {
            if let Err(TrySendError::Full(_)) = frames.try_send(g.frame) {
                c.frames_dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
        let [messages, bad, points, skipped] = topics.totals();
        c.state_messages.store(messages, Ordering::Relaxed);
        c.bad_state_messages.store(bad, Ordering::Relaxed);
        c.grid_points.store(points, Ordering::Relaxed);
        c.grid_skipped.store(skipped, Ordering::Relaxed);
        let mut commanded = false;
        loop {
            match commands.try_recv() {
                Ok(cmd) => {
                    commanded = true;
                    live |= cmd.mode == Mode::Torque;
                    if live {
                        if let Some(g) = guardian.as_mut() {
                            g.live();
                        }
                    }
                    if !live {
                        c.held_before_arm.fetch_add(1, Ordering::Relaxed);
                        continue;
                    }
                    let zero = cmd.mode != Mode::Torque;
                    let t = if zero { [0.0; ACTUATED] } else { cmd.torque };
                    sent_at = (cmd.time, std::time::Instant::now());
                    publish(&t, cmd.time);
                    if zero {
                        c.zeros_published.fetch_add(1, Ordering::Relaxed);
                    }
                    last_zero = zero || t.iter().all(|x| *x == 0.0);
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    stop.store(true, Ordering::Relaxed);
                    break;
                }
            }
        }
        topics.look_for_other_types(&graph, false);
        if !took && !commanded {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    // Whatever ended the session, the last word is zero torque.
    if live && !last_zero {
        publish(
            &[0.0; ACTUATED],
            sent_at.0 + sent_at.1.elapsed().as_secs_f64(),
        );
        c.zeros_published.fetch_add(1, Ordering::Relaxed);
    }
    // A reliable writer's last samples need a moment to reach the readers.
    std::thread::sleep(Duration::from_millis(50));
    // Then the guardian's zeros, as after any end.
    drop(guardian);
}

impl Device for Ros2Device {
    /// Waits for the lab's first state on the grid: the session's
    /// watchdog counts from its first tick, and a robot's topics take
    /// discovery's time to arrive.
    fn start(&mut self) -> Result<()> {
        match self.frames.recv_timeout(self.start_wait) {
            Ok(f) => {
                self.first = Some(f);
                Ok(())
            }
            Err(_) => Err(Error::io(
                std::path::Path::new("ros2"),
                std::io::Error::new(
                    std::io::ErrorKind::TimedOut,
                    format!(
                        "no state on the testbed's topics within {:.0} s: is the exoskeleton's \
                         ROS 2 graph up, on this domain, with every mapped topic published?",
                        self.start_wait.as_secs_f64()
                    ),
                ),
            )),
        }
    }

    fn read(&mut self) -> Result<Option<SensorFrame>> {
        let mut newest = self.first.take();
        while let Ok(f) = self.frames.try_recv() {
            if newest.is_some() {
                self.superseded += 1;
            }
            newest = Some(f);
        }
        Ok(newest)
    }

    fn write(&mut self, cmd: &Command) -> Result<()> {
        if self.commands.try_send(*cmd).is_err() {
            self.commands_dropped += 1;
        }
        Ok(())
    }

    fn finished(&self) -> bool {
        false
    }

    fn link_report(&self) -> Vec<(&'static str, u64)> {
        let c = &self.counters;
        let l = |a: &AtomicU64| a.load(Ordering::Relaxed);
        vec![
            ("state messages", l(&c.state_messages)),
            ("bad state messages", l(&c.bad_state_messages)),
            ("grid points", l(&c.grid_points)),
            ("grid points skipped", l(&c.grid_skipped)),
            ("frames superseded", self.superseded),
            ("frames dropped", l(&c.frames_dropped)),
            ("commands published", l(&c.published)),
            ("zero commands published", l(&c.zeros_published)),
            ("commands held before the arm", l(&c.held_before_arm)),
            ("commands not published", l(&c.publish_failed)),
            ("commands dropped", self.commands_dropped),
        ]
    }
}

impl Drop for Ros2Device {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.io.take() {
            let _ = h.join();
        }
        // After the session's own last zero.
        drop(self.guardian.take());
    }
}
