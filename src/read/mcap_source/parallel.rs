//! Chunks decoded on several threads.
//!
//! Used when the summary declares the channels: one thread reads the file in
//! order (records and the data-section CRC checked, chunks passed on still
//! compressed), workers decompress, check and decode whole chunks, and the
//! parts are joined in file order, so the result is the sequential
//! reading's, value for value. A chunk that fails is decoded again in order
//! on the reading thread, so the error is the one a sequential reading
//! reports, naming the same record. Anything the summary did not announce (a
//! channel only inside a chunk, a message outside chunks) hands the file back
//! to the sequential reader.
//!
//! Memory in flight is capped whatever the worker count: a chunk reserves
//! its compressed and decompressed size before it is queued, its decoded
//! samples replace that reservation when it comes back, and the
//! reservation ends when it is joined. The reading thread joins finished
//! chunks before it queues one that would pass the cap
//! ([`Limits::in_flight_bytes`](crate::config::limits::Limits)); a chunk larger
//! than the cap is queued alone. A worker keeps at most 1 MiB of buffer
//! between chunks.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;
use std::sync::mpsc::{channel, sync_channel};
use std::sync::Mutex;

use mcap::records::{op, Record};

use super::{new_reading, Decoding, McapData, Part, Wanted};
use crate::budget::RECORD_BYTES;
use crate::config::ingest_map::IngestMap;
use crate::error::{Error, Place, Result};
use crate::read::mcap::{feed, mcap_error, Fed, Item};

/// Bytes of a Message record before its data: channel id (u16), sequence
/// (u32), log time and publish time (u64), little-endian.
const MESSAGE_HEADER: usize = 2 + 4 + 8 + 8;

/// A chunk record as read: its place in the file and its body.
struct Job {
    seq: usize,
    at: u64,
    body: Vec<u8>,
}

impl Outcome {
    /// Bytes it holds until it is joined.
    fn bytes(&self) -> usize {
        match self {
            Outcome::Part(p) => p.bytes(),
            Outcome::Failed(job) => job.body.len(),
            Outcome::Error(_) | Outcome::Fallback => 0,
        }
    }
}

/// The reservations of the chunks in flight (see the module docs).
struct InFlight {
    cap: usize,
    held: usize,
    peak: usize,
    by_seq: BTreeMap<usize, usize>,
}

impl InFlight {
    fn reserve(&mut self, seq: usize, bytes: usize) {
        self.held += bytes;
        self.peak = self.peak.max(self.held);
        self.by_seq.insert(seq, bytes);
    }

    fn release(&mut self, seq: usize) {
        self.held -= self.by_seq.remove(&seq).unwrap_or(0);
    }

    /// A chunk came back: its decoded samples replace its reservation.
    fn returned(&mut self, seq: usize, o: &Outcome) {
        self.release(seq);
        self.reserve(seq, o.bytes());
    }

    /// Whether `bytes` more may be queued now.
    fn admits(&self, bytes: usize) -> bool {
        self.held == 0 || self.held + bytes <= self.cap
    }
}

/// A chunk's compressed and decompressed size, from its record body
/// (start and end times, then the decompressed size).
fn chunk_bytes(body: &[u8]) -> usize {
    let size = body
        .get(16..24)
        .map_or(0, |b| u64::from_le_bytes(b.try_into().unwrap_or([0; 8])));
    body.len()
        + usize::try_from(size)
            .unwrap_or(usize::MAX)
            .min(RECORD_BYTES)
}

enum Outcome {
    Part(Part),
    /// A message did not decode: redo in order for the sequential error.
    Failed(Job),
    /// The chunk itself is damaged.
    Error(Error),
    /// The chunk holds something the summary did not announce.
    Fallback,
}

/// Per-worker buffers, reused from chunk to chunk.
struct Scratch {
    out: Vec<u8>,
    zstd: Option<zstd::bulk::Decompressor<'static>>,
}

fn damaged(path: &Path, at: u64, what: String) -> Error {
    Error::content(path, Place::Byte(at), "", format!("MCAP: {what} (a chunk)"))
}

/// The decompressed records of a chunk, CRC checked.
fn unpack<'b>(path: &Path, job: &'b Job, scratch: &'b mut Scratch) -> Result<&'b [u8]> {
    let rec = mcap::parse_record(op::CHUNK, &job.body).map_err(|e| mcap_error(path, job.at, &e))?;
    let Record::Chunk { header, data } = rec else {
        return Err(damaged(path, job.at, "not a chunk".into()));
    };
    let size = usize::try_from(header.uncompressed_size)
        .ok()
        .filter(|&n| n <= RECORD_BYTES)
        .ok_or_else(|| {
            damaged(
                path,
                job.at,
                format!("chunk claims {} bytes", header.uncompressed_size),
            )
        })?;
    let raw: &[u8] = match header.compression.as_str() {
        "" => match data {
            std::borrow::Cow::Borrowed(b) => b,
            std::borrow::Cow::Owned(v) => {
                scratch.out = v;
                &scratch.out
            }
        },
        "zstd" => {
            let z = match &mut scratch.zstd {
                Some(z) => z,
                None => scratch.zstd.insert(
                    zstd::bulk::Decompressor::new()
                        .map_err(|e| damaged(path, job.at, format!("zstd: {e}")))?,
                ),
            };
            scratch.out.clear();
            scratch.out.reserve(size);
            z.decompress_to_buffer(&data[..], &mut scratch.out)
                .map_err(|e| damaged(path, job.at, format!("zstd: {e}")))?;
            &scratch.out
        }
        "lz4" => {
            scratch.out.clear();
            scratch.out.reserve(size);
            let mut d = lz4::Decoder::new(&data[..])
                .map_err(|e| damaged(path, job.at, format!("lz4: {e}")))?;
            // One byte more than declared, to notice a chunk that is longer.
            (&mut d)
                .take(size as u64 + 1)
                .read_to_end(&mut scratch.out)
                .map_err(|e| damaged(path, job.at, format!("lz4: {e}")))?;
            &scratch.out
        }
        other => {
            return Err(damaged(
                path,
                job.at,
                format!("unsupported chunk compression `{other}`"),
            ))
        }
    };
    if raw.len() != size {
        return Err(damaged(
            path,
            job.at,
            format!(
                "chunk decompressed to {} bytes, its header says {size}",
                raw.len()
            ),
        ));
    }
    if header.uncompressed_crc != 0 && crc32fast::hash(raw) != header.uncompressed_crc {
        return Err(damaged(path, job.at, "chunk CRC mismatch".into()));
    }
    Ok(raw)
}

/// Decodes the records of a decompressed chunk. `Ok(false)`: something the
/// summary did not announce.
fn decode_records(
    path: &Path,
    at: u64,
    records: &[u8],
    dec: &mut Decoding,
    known: &[bool],
    before: &[u64],
) -> Result<bool> {
    let mut i = 0usize;
    while i < records.len() {
        let head = records
            .get(i..i + 9)
            .ok_or_else(|| damaged(path, at, "a record header is cut short".into()))?;
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().unwrap_or([0; 8]));
        let body = usize::try_from(len)
            .ok()
            .and_then(|n| records.get(i + 9..(i + 9).checked_add(n)?))
            .ok_or_else(|| {
                damaged(
                    path,
                    at,
                    format!("a record claims {len} bytes past the chunk's end"),
                )
            })?;
        i += 9 + body.len();
        match opcode {
            op::MESSAGE if body.len() >= MESSAGE_HEADER => {
                // The fixed header read directly: the generic record parser
                // was a tenth of a worker's time on small messages.
                let le = |a: usize, b: usize| {
                    body[a..b]
                        .iter()
                        .rev()
                        .fold(0u64, |x, &byte| (x << 8) | u64::from(byte))
                };
                let channel_id = le(0, 2) as u16;
                if !known.get(channel_id as usize).copied().unwrap_or(false) {
                    return Ok(false);
                }
                dec.message(path, channel_id, le(6, 14), &body[MESSAGE_HEADER..], before)?;
                continue;
            }
            op::MESSAGE | op::CHANNEL => {}
            _ => continue,
        }
        match mcap::parse_record(opcode, body).map_err(|e| mcap_error(path, at, &e))? {
            Record::Message { header, data } => {
                if !known
                    .get(header.channel_id as usize)
                    .copied()
                    .unwrap_or(false)
                {
                    return Ok(false);
                }
                dec.message(path, header.channel_id, header.log_time, &data, before)?;
            }
            Record::Channel(ch) if !known.get(ch.id as usize).copied().unwrap_or(false) => {
                return Ok(false);
            }
            _ => {}
        }
    }
    Ok(true)
}

fn work(
    path: &Path,
    job: Job,
    dec: &mut Decoding,
    known: &[bool],
    scratch: &mut Scratch,
) -> Outcome {
    dec.part = Part::empty(dec.targets);
    let records = match unpack(path, &job, scratch) {
        Ok(r) => r,
        Err(e) => return Outcome::Error(e),
    };
    let outcome = match decode_records(path, job.at, records, dec, known, &[]) {
        Ok(true) => Outcome::Part(std::mem::take(&mut dec.part)),
        Ok(false) => Outcome::Fallback,
        Err(_) => Outcome::Failed(job),
    };
    // A large chunk's buffer is not kept between chunks: memory held is
    // what the reservations count.
    if scratch.out.capacity() > 1 << 20 {
        scratch.out = Vec::new();
    }
    outcome
}

/// Finished chunks waiting for their turn, and the reservations in flight.
struct Order {
    pending: BTreeMap<usize, Outcome>,
    next: usize,
    flight: InFlight,
}

impl Order {
    /// A chunk came back from a worker.
    fn came_back(&mut self, (seq, o): (usize, Outcome)) {
        self.flight.returned(seq, &o);
        self.pending.insert(seq, o);
    }

    /// Joins finished chunks in file order; `Ok(false)`: fall back.
    fn join(
        &mut self,
        path: &Path,
        r: &mut super::Reading<'_>,
        base: &Decoding,
        known: &[bool],
    ) -> Result<bool> {
        while let Some(o) = self.pending.remove(&self.next) {
            self.flight.release(self.next);
            match o {
                Outcome::Part(p) => r.absorb(p),
                Outcome::Error(e) => return Err(e),
                Outcome::Fallback => return Ok(false),
                Outcome::Failed(job) => {
                    let mut redo = Decoding {
                        part: Part::empty(base.targets),
                        ..base.clone()
                    };
                    let mut scratch = Scratch {
                        out: Vec::new(),
                        zstd: None,
                    };
                    let records = unpack(path, &job, &mut scratch)?;
                    decode_records(path, job.at, records, &mut redo, known, &r.dec.part.counts)?;
                    r.absorb(redo.part);
                }
            }
            self.next += 1;
        }
        Ok(true)
    }
}

/// The reading's catalog and decoders from the summary's schemas and
/// channels, and which channel ids the summary declares.
fn from_summary<'a>(
    path: &'a Path,
    map: &IngestMap,
    wanted: &'a Wanted,
    summary: &mcap::Summary,
    grid: Option<super::Grid>,
) -> Result<(super::Reading<'a>, Vec<bool>)> {
    let mut r = new_reading(path, map, wanted, grid);
    let mut schemas: Vec<_> = summary.schemas.values().collect();
    schemas.sort_by_key(|s| s.id);
    for s in schemas {
        r.catalog.schema(s.id, &s.name, &s.encoding, &s.data);
    }
    let mut channels: Vec<_> = summary.channels.values().collect();
    channels.sort_by_key(|c| c.id);
    let mut known = Vec::new();
    for c in channels {
        let schema_id = c.schema.as_ref().map_or(0, |s| s.id);
        if r.catalog
            .channel(c.id, &c.topic, &c.message_encoding, schema_id)
        {
            r.channel(c.id)?;
        }
        if known.len() <= c.id as usize {
            known.resize(c.id as usize + 1, false);
        }
        known[c.id as usize] = true;
    }
    Ok((r, known))
}

/// Where the reading thread goes on after a record.
enum Flow {
    /// On to the next record.
    Go,
    /// The file needs the sequential reading.
    Fallback,
    /// The workers are gone (an error comes back from them).
    Stop,
}

/// The reading thread's side of the queue: chunks out to the workers,
/// their outcomes joined in file order.
struct Dispatch<'a, 'r> {
    path: &'a Path,
    order: Order,
    sent: usize,
    jobs: std::sync::mpsc::SyncSender<Job>,
    results: std::sync::mpsc::Receiver<(usize, Outcome)>,
    base: &'a Decoding,
    known: &'a [bool],
    r: &'a mut super::Reading<'r>,
}

impl Dispatch<'_, '_> {
    /// Joins what is done, then queues chunk `body` read at byte `at`,
    /// waiting first while it would pass the cap.
    fn chunk(&mut self, body: &[u8], at: u64) -> Result<Flow> {
        let need = chunk_bytes(body);
        loop {
            for o in self.results.try_iter() {
                self.order.came_back(o);
            }
            if !self.order.join(self.path, self.r, self.base, self.known)? {
                return Ok(Flow::Fallback);
            }
            if self.order.flight.admits(need) {
                break;
            }
            match self.results.recv() {
                Ok(o) => self.order.came_back(o),
                Err(_) => return Ok(Flow::Stop),
            }
        }
        self.order.flight.reserve(self.sent, need);
        let job = Job {
            seq: self.sent,
            at,
            body: body.to_vec(),
        };
        self.sent += 1;
        Ok(match self.jobs.send(job) {
            Ok(()) => Flow::Go,
            Err(_) => Flow::Stop,
        })
    }

    /// A record outside chunks: what the summary did not announce (a new
    /// channel, a message) sends the file back to the sequential reader.
    fn record(&mut self, rec: Record<'_>) -> Flow {
        let r = &mut *self.r;
        match rec {
            Record::Schema { header, data } => {
                r.catalog
                    .schema(header.id, &header.name, &header.encoding, &data)
            }
            Record::Channel(ch)
                if r.catalog
                    .channel(ch.id, &ch.topic, &ch.message_encoding, ch.schema_id) =>
            {
                return Flow::Fallback
            }
            Record::Message { .. } => return Flow::Fallback,
            Record::Metadata(m) => r.data.metadata.extend(m.metadata),
            _ => {}
        }
        Flow::Go
    }

    /// Waits for every chunk queued and joins it; `Ok(false)`: fall back.
    /// Earlier chunks' errors come first, as in a sequential reading.
    fn drain(self) -> Result<(bool, usize)> {
        let Dispatch {
            path,
            mut order,
            sent,
            jobs,
            results,
            base,
            known,
            r,
        } = self;
        // No more jobs: the workers end once the queue is empty.
        drop(jobs);
        while order.next < sent {
            match results.recv() {
                Ok(o) => order.came_back(o),
                Err(_) => break,
            }
            if !order.join(path, r, base, known)? {
                return Ok((false, order.flight.peak));
            }
        }
        Ok((true, order.flight.peak))
    }
}

/// Reads with `workers` threads; `None` when the file needs the sequential
/// reader after all.
pub(super) fn read(
    path: &Path,
    input: impl Read,
    map: &IngestMap,
    wanted: &Wanted,
    summary: &mcap::Summary,
    workers: usize,
    grid: Option<super::Grid>,
) -> Result<Option<McapData>> {
    if summary.chunk_indexes.is_empty() || summary.channels.is_empty() {
        return Ok(None);
    }
    let (mut r, known) = from_summary(path, map, wanted, summary, grid)?;
    // The workers' decoders, without the preparation (it stays here).
    let base = r.dec.clone();
    let (job_tx, job_rx) = sync_channel::<Job>(2 * workers);
    let job_rx = Mutex::new(job_rx);
    let outcome = std::thread::scope(|s| -> Result<(bool, usize)> {
        let (res_tx, res_rx) = channel::<(usize, Outcome)>();
        for _ in 0..workers {
            let (job_rx, res_tx, known) = (&job_rx, res_tx.clone(), &known);
            let mut dec = base.clone();
            let mut scratch = Scratch {
                out: Vec::new(),
                zstd: None,
            };
            s.spawn(move || loop {
                let job = match job_rx.lock() {
                    Ok(rx) => rx.recv(),
                    Err(_) => return,
                };
                let Ok(job) = job else { return };
                let seq = job.seq;
                if res_tx
                    .send((seq, work(path, job, &mut dec, known, &mut scratch)))
                    .is_err()
                {
                    return;
                }
            });
        }
        drop(res_tx);
        // Owns the job queue, so every way out of this closure closes it
        // and the workers end.
        let mut d = Dispatch {
            path,
            order: Order {
                pending: BTreeMap::new(),
                next: 0,
                flight: InFlight {
                    cap: map.limits.in_flight_bytes,
                    held: 0,
                    peak: 0,
                    by_seq: BTreeMap::new(),
                },
            },
            sent: 0,
            jobs: job_tx,
            results: res_rx,
            base: &base,
            known: &known,
            r: &mut r,
        };
        let mut fallback = false;
        let end = feed(path, input, true, |item, fed| {
            let flow = match item {
                Item::Chunk(body) => d.chunk(body, fed)?,
                Item::Record(rec) => d.record(rec),
            };
            fallback = matches!(flow, Flow::Fallback);
            Ok(matches!(flow, Flow::Go))
        })?;
        if fallback {
            return Ok((false, 0));
        }
        let failure = match end {
            Fed::Broken(e, fed) => Some(mcap_error(path, fed, &e)),
            Fed::Done => None,
        };
        let (ok, peak) = d.drain()?;
        match failure {
            Some(e) if ok => Err(e),
            _ => Ok((ok, peak)),
        }
    })?;
    let (true, peak) = outcome else {
        return Ok(None);
    };
    let mut data = r.finish(map)?;
    data.in_flight_peak = peak;
    Ok(Some(data))
}
