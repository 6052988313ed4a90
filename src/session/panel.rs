//! The terminal panel of a live session: the live view's line and the
//! safety layer's state, redrawn every half second, and the operator's
//! keys (`a` arms, `s` or space stops), read without waiting for Enter.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use crate::driver::safety::Operator;
use crate::pi::live::LiveView;

/// The terminal panel: the live view's line, redrawn every half second.
pub(crate) struct Panel {
    stop: Arc<AtomicBool>,
    handle: std::thread::JoinHandle<()>,
}

impl Panel {
    pub(crate) fn start(view: Arc<std::sync::Mutex<LiveView>>, operator: Arc<Operator>) -> Panel {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let handle = std::thread::spawn(move || {
            use std::io::Write;
            let keys = Keys::open();
            let mut drawn: Option<std::time::Instant> = None;
            while !s.load(std::sync::atomic::Ordering::Relaxed) {
                // Keys are read every 50 ms: the stop key acts within a
                // tick or few, the line is redrawn every half second.
                match keys.as_ref().and_then(|k| k.next(50)) {
                    Some(b'a') => operator.arm(),
                    Some(b's' | b' ') => operator.stop(),
                    Some(_) => {}
                    None if keys.is_none() => {
                        std::thread::sleep(std::time::Duration::from_millis(50))
                    }
                    None => {}
                }
                if drawn.is_some_and(|t| t.elapsed() < std::time::Duration::from_millis(500)) {
                    continue;
                }
                drawn = Some(std::time::Instant::now());
                let line = view.lock().map(|v| v.headline().line()).unwrap_or_default();
                let mut e = std::io::stderr().lock();
                let _ = write!(e, "\r\x1b[2K{}  {line}", operator.state_line());
                let _ = e.flush();
            }
            drop(keys);
            eprintln!();
        });
        Panel { stop, handle }
    }

    pub(crate) fn stop(self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let _ = self.handle.join();
    }
}

/// The terminal's keys, one at a time: its line discipline off (no
/// echo, no waiting for Enter) while this lives, restored when dropped.
struct Keys {
    saved: libc::termios,
}

impl Keys {
    /// `None` when standard input is not a terminal.
    fn open() -> Option<Keys> {
        // SAFETY: tcgetattr and tcsetattr on fd 0 with a termios value of
        // our own; a failure leaves the terminal as it was.
        unsafe {
            if libc::isatty(0) != 1 {
                return None;
            }
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(0, &mut t) != 0 {
                return None;
            }
            let saved = t;
            t.c_lflag &= !(libc::ICANON | libc::ECHO);
            t.c_cc[libc::VMIN] = 0;
            t.c_cc[libc::VTIME] = 0;
            if libc::tcsetattr(0, libc::TCSANOW, &t) != 0 {
                return None;
            }
            Some(Keys { saved })
        }
    }

    /// The next key within `ms` milliseconds.
    fn next(&self, ms: i32) -> Option<u8> {
        let mut fd = libc::pollfd {
            fd: 0,
            events: libc::POLLIN,
            revents: 0,
        };
        let mut b = 0u8;
        // SAFETY: poll on one pollfd of our own, then a one-byte read into `b`.
        unsafe {
            if libc::poll(&mut fd, 1, ms) != 1 {
                return None;
            }
            (libc::read(0, (&mut b as *mut u8).cast(), 1) == 1).then_some(b)
        }
    }
}

impl Drop for Keys {
    fn drop(&mut self) {
        // SAFETY: restores the settings read in `open`.
        unsafe {
            libc::tcsetattr(0, libc::TCSANOW, &self.saved);
        }
    }
}
