//! A recording of messages as they came (a lab's own topics, observed
//! live): each topic a channel of its ROS 2 type, every message's bytes
//! untouched, written to a temporary name and moved to its own at the end.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::mcap_err;
use crate::error::{Error, Result};

/// One topic of a raw recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RawTopic {
    /// The topic.
    pub topic: String,
    /// Its ROS 2 type (the schema's name).
    pub msg_type: String,
    /// Its `ros2msg` definition (the schema).
    pub definition: String,
}

/// Records CDR messages on their topics to MCAP.
pub struct RawRecorder {
    w: Option<mcap::Writer<BufWriter<File>>>,
    channels: Vec<u16>,
    partial: PathBuf,
    path: PathBuf,
    seq: u32,
    messages: u64,
    flushed: std::time::Instant,
}

impl RawRecorder {
    /// Starts a recording at `path` of `topics`, with file-level `metadata`.
    pub fn create(
        path: &Path,
        metadata: BTreeMap<String, String>,
        topics: &[RawTopic],
    ) -> Result<Self> {
        let (partial, mut w) = super::open_session_file(path, metadata)?;
        let channels = super::add_ros2_channels(
            &mut w,
            topics
                .iter()
                .map(|t| (t.topic.as_str(), t.msg_type.as_str(), t.definition.as_str())),
        )
        .map_err(|e| mcap_err(&partial, e))?;
        Ok(RawRecorder {
            w: Some(w),
            channels,
            partial,
            path: path.to_path_buf(),
            seq: 0,
            messages: 0,
            flushed: std::time::Instant::now(),
        })
    }

    /// Writes one message of topic `topic` (an index of the topics given).
    pub fn write(&mut self, topic: usize, log_ns: u64, publish_ns: u64, data: &[u8]) -> Result<()> {
        let Some(w) = self.w.as_mut() else {
            return Ok(());
        };
        self.seq = self.seq.wrapping_add(1);
        self.messages += 1;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: self.channels[topic],
                sequence: self.seq,
                log_time: log_ns,
                publish_time: publish_ns,
            },
            data,
        )
        .map_err(|e| mcap_err(&self.partial, e))?;
        // Observed live: end the chunk twice a second, so that a process
        // killed outright loses half a second, not a whole chunk.
        if self.flushed.elapsed().as_secs_f64() >= 0.5 {
            w.flush().map_err(|e| mcap_err(&self.partial, e))?;
            self.flushed = std::time::Instant::now();
        }
        Ok(())
    }

    /// Messages written.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Ends the file and moves it to its name.
    pub fn finish(mut self) -> Result<PathBuf> {
        self.close()
    }

    fn close(&mut self) -> Result<PathBuf> {
        if let Some(mut w) = self.w.take() {
            w.finish().map_err(|e| mcap_err(&self.partial, e))?;
            drop(w);
            std::fs::rename(&self.partial, &self.path).map_err(|e| Error::io(&self.path, e))?;
        }
        Ok(self.path.clone())
    }
}

impl Drop for RawRecorder {
    fn drop(&mut self) {
        // An error left it unfinished: what was observed is kept.
        let _ = self.close();
    }
}
