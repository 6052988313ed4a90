//! A recording of messages as they came (a lab's own topics, observed
//! live): each topic a channel of its ROS 2 type, every message's bytes
//! untouched, written to a temporary name and moved to its own at the end.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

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

fn mcap_err(path: &Path, e: mcap::McapError) -> Error {
    Error::io(path, std::io::Error::other(e.to_string()))
}

impl RawRecorder {
    /// Starts a recording at `path` of `topics`, with file-level `metadata`.
    pub fn create(
        path: &Path,
        metadata: BTreeMap<String, String>,
        topics: &[RawTopic],
    ) -> Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        let partial = super::partial_of(path);
        let file = File::create(&partial).map_err(|e| Error::io(&partial, e))?;
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(256 * 1024))
            .compression_level(1)
            .profile("ros2")
            .library(concat!("exobench ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| mcap_err(&partial, e))?;
        w.write_metadata(&mcap::records::Metadata {
            name: "exobench_session".into(),
            metadata,
        })
        .map_err(|e| mcap_err(&partial, e))?;
        let mut schemas: BTreeMap<&str, u16> = BTreeMap::new();
        let mut channels = Vec::with_capacity(topics.len());
        for t in topics {
            let schema = match schemas.get(t.msg_type.as_str()) {
                Some(&id) => id,
                None => {
                    let id = w
                        .add_schema(&t.msg_type, "ros2msg", t.definition.as_bytes())
                        .map_err(|e| mcap_err(&partial, e))?;
                    schemas.insert(&t.msg_type, id);
                    id
                }
            };
            channels.push(
                w.add_channel(schema, &t.topic, "cdr", &BTreeMap::new())
                    .map_err(|e| mcap_err(&partial, e))?,
            );
        }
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
