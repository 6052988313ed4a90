//! Reading MCAP recordings: streamed record by record (memory bounded by a
//! chunk, not the file), channels decoded from the schema the file stores
//! (`ros2msg` with CDR, or `jsonschema` with JSON), mapped onto standardized
//! channels by the testbed's [`IngestMap`].

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read;
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::budget::RECORD_BYTES;
use crate::config::ingest_map::{Channel, IngestMap, Pick, TimeSource};
use crate::config::limits::Limits;
use crate::error::{Error, Place, Result};
use crate::read::align::{ChannelStats, Series};
use crate::read::cdr::{Decoded, Plan};
use crate::read::ros2msg::{Registry, SchemaError};
use crate::read::stream::StreamPrep;

/// Samples as decoded: absolute times in ns (exact) and values.
#[derive(Debug, Clone, Default, PartialEq)]
struct Raw {
    ns: Vec<u64>,
    v: Vec<f64>,
}

/// Seconds from the earliest mapped sample; differences are taken in integer
/// nanoseconds, as f64 cannot hold epoch nanoseconds exactly.
fn to_series(raw: Vec<Raw>) -> (Vec<Series>, Option<u64>) {
    let t0 = raw.iter().filter_map(|r| r.ns.iter().min()).min().copied();
    let base = t0.unwrap_or(0) as i128;
    let series = raw
        .into_iter()
        .map(|r| Series {
            t: r.ns
                .iter()
                .map(|&n| (n as i128 - base) as f64 * 1e-9)
                .collect(),
            v: r.v,
        })
        .collect();
    (series, t0)
}

/// What a recording's topic held.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TopicInfo {
    /// Schema name.
    pub schema: String,
    /// Message encoding.
    pub encoding: String,
    /// Messages read.
    pub messages: u64,
}

/// Everything read from one recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct McapData {
    /// One series per mapped channel, in the order of `channels`.
    pub series: Vec<Series>,
    /// The mapped channels.
    pub channels: Vec<Channel>,
    /// Every topic in the file.
    pub topics: BTreeMap<String, TopicInfo>,
    /// File metadata records, merged.
    pub metadata: BTreeMap<String, String>,
    /// Absolute time of the first mapped message, ns.
    pub start_ns: Option<u64>,
    /// Where a salvaged file was cut, in words.
    pub cut: Option<String>,
    /// Messages in the file.
    pub messages: u64,
    /// With a grid given: the channels' statistics, gathered while reading
    /// (the series are then thinned to what the grid needs).
    pub stats: Option<Vec<ChannelStats>>,
    /// With a grid given: the recording could not be prepared while read
    /// (samples out of order); read it again without a grid.
    pub needs_full_read: bool,
    /// A parallel reading's most bytes of chunks and their decoded samples
    /// held at once ([`crate::budget::IN_FLIGHT_BYTES`] caps it, but for
    /// one chunk larger than the budget read alone); 0 for a sequential one.
    pub in_flight_peak: usize,
}

/// The time base to prepare while reading (see [`crate::read::stream`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// Grid rate, Hz.
    pub rate_hz: f64,
    /// Largest step interpolated across, s.
    pub max_gap_s: f64,
}

#[derive(Clone)]
enum Decoder {
    Cdr { plan: Plan, buf: Decoded },
    Json,
}

/// How one of a channel's mapped values is found.
#[derive(Clone)]
struct Target {
    channel: usize,
    field: String,
    slot: Option<usize>,
    pick: Pick,
    factor: f64,
    /// Resolved element index for `Pick::Name`, cached per name layout.
    index: Option<usize>,
}

#[derive(Clone)]
struct ChannelState {
    topic: String,
    decoder: Decoder,
    targets: Vec<Target>,
    names_field: String,
    names_slot: Option<usize>,
    last_names: Vec<Vec<u8>>,
    stamp: Option<(usize, usize)>,
}

pub(crate) fn mcap_error(path: &Path, at: u64, e: &mcap::McapError) -> Error {
    Error::content(path, Place::Byte(at), "", format!("MCAP: {e}"))
}

/// How the recording is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ReadMode {
    /// Chunks decoded in parallel when the file's summary declares every
    /// channel; otherwise (no summary, salvage) one pass in file order.
    #[default]
    Auto,
    /// As `Auto`, with this many decoding threads (at least 1).
    Parallel(usize),
    /// One pass in file order on this thread.
    Sequential,
}

/// What the map asks for, per topic.
struct Wanted {
    channels: BTreeMap<String, Vec<Channel>>,
    names: BTreeMap<String, String>,
}

impl Wanted {
    fn new(map: &IngestMap, map_file: &Path) -> Result<Self> {
        let mut w = Wanted {
            channels: BTreeMap::new(),
            names: BTreeMap::new(),
        };
        for (i, t) in map.mcap.iter().enumerate() {
            let parsed = t.parsed(map_file, &format!("ingest.mcap[{i}]"))?;
            w.channels
                .entry(t.topic.clone())
                .or_default()
                .extend(parsed);
            w.names.insert(
                t.topic.clone(),
                t.names.clone().unwrap_or_else(|| "name".into()),
            );
        }
        Ok(w)
    }
}

/// Messages decoded from one stretch of the file, in file order.
#[derive(Clone, Default)]
struct Part {
    /// Messages per channel id (all channels, mapped or not).
    counts: Vec<u64>,
    /// One series per mapped target.
    raw: Vec<Raw>,
    messages: u64,
}

impl Part {
    /// Bytes its samples hold.
    fn bytes(&self) -> usize {
        let raw: usize = self
            .raw
            .iter()
            .map(|r| 8 * (r.ns.capacity() + r.v.capacity()))
            .sum();
        raw + 8 * self.counts.capacity()
    }

    fn empty(targets: usize) -> Self {
        Part {
            raw: vec![Raw::default(); targets],
            ..Part::default()
        }
    }

    /// Appends a stretch that came after this one in the file.
    fn append(&mut self, later: Part) {
        if self.counts.len() < later.counts.len() {
            self.counts.resize(later.counts.len(), 0);
        }
        for (c, n) in self.counts.iter_mut().zip(&later.counts) {
            *c += n;
        }
        for (r, l) in self.raw.iter_mut().zip(later.raw) {
            r.ns.extend_from_slice(&l.ns);
            r.v.extend_from_slice(&l.v);
        }
        self.messages += later.messages;
    }
}

/// The decoders of the mapped channels, and what they produced.
#[derive(Clone, Default)]
struct Decoding {
    /// Indexed by channel id: per-message lookups must be cheap.
    states: Vec<Option<ChannelState>>,
    targets: usize,
    part: Part,
    json_buf: Vec<f64>,
}

impl Decoding {
    /// Decodes one message. `before` holds the counts of the file's earlier
    /// stretches, so that an error names the record within its channel.
    fn message(
        &mut self,
        path: &Path,
        channel_id: u16,
        log_time: u64,
        msg: &[u8],
        before: &[u64],
    ) -> Result<()> {
        self.part.messages += 1;
        let id = channel_id as usize;
        let counts = &mut self.part.counts;
        if counts.len() <= id {
            counts.resize(id + 1, 0);
        }
        let record = before.get(id).copied().unwrap_or(0) + counts[id];
        counts[id] += 1;
        let Some(Some(st)) = self.states.get_mut(id) else {
            return Ok(());
        };
        extract(
            path,
            st,
            record as usize,
            log_time,
            msg,
            &mut self.part.raw,
            &mut self.json_buf,
        )
    }

    fn add(&mut self, id: u16, state: ChannelState) {
        let id = id as usize;
        self.targets += state.targets.len();
        for _ in 0..state.targets.len() {
            self.part.raw.push(Raw::default());
        }
        if self.states.len() <= id {
            self.states.resize_with(id + 1, || None);
        }
        self.states[id] = Some(state);
    }
}

/// Schemas and channels seen so far, and what the reading has gathered.
struct Reading<'a> {
    path: &'a Path,
    time: TimeSource,
    limits: Limits,
    wanted: &'a Wanted,
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    topic_of: BTreeMap<u16, String>,
    /// The channel of each mapped topic.
    mapped_ids: BTreeMap<String, u16>,
    dec: Decoding,
    data: McapData,
    /// With a grid: samples go here as they are decoded instead of `dec.part.raw`.
    prep: Option<StreamPrep>,
}

/// Messages decoded before their samples are handed to the preparation.
const FLUSH_MESSAGES: u64 = 1 << 13;

impl Reading<'_> {
    /// Takes in a later stretch of the file.
    fn absorb(&mut self, later: Part) {
        match &mut self.prep {
            None => self.dec.part.append(later),
            Some(prep) => {
                let part = &mut self.dec.part;
                if part.counts.len() < later.counts.len() {
                    part.counts.resize(later.counts.len(), 0);
                }
                for (c, n) in part.counts.iter_mut().zip(&later.counts) {
                    *c += n;
                }
                part.messages += later.messages;
                let cols: Vec<(&[u64], &[f64])> =
                    later.raw.iter().map(|r| (&r.ns[..], &r.v[..])).collect();
                prep.push_columns(&cols);
            }
        }
    }

    /// Hands decoded samples to the preparation once enough are held.
    fn flush(&mut self, force: bool) {
        let Some(prep) = &mut self.prep else { return };
        if !force && !self.dec.part.messages.is_multiple_of(FLUSH_MESSAGES) {
            return;
        }
        let raw = &mut self.dec.part.raw;
        let cols: Vec<(&[u64], &[f64])> = raw.iter().map(|r| (&r.ns[..], &r.v[..])).collect();
        prep.push_columns(&cols);
        for r in raw.iter_mut() {
            r.ns.clear();
            r.v.clear();
        }
    }
    fn schema(&mut self, id: u16, name: &str, encoding: &str, body: &[u8]) {
        self.schemas
            .insert(id, (name.to_owned(), encoding.to_owned(), body.to_vec()));
    }

    /// Registers a channel; returns whether it was new.
    fn channel(
        &mut self,
        id: u16,
        topic: &str,
        msg_encoding: &str,
        schema_id: u16,
    ) -> Result<bool> {
        let (schema, enc) = self
            .schemas
            .get(&schema_id)
            .map(|s| (s.0.clone(), s.1.clone()))
            .unwrap_or_default();
        let new = self.topic_of.insert(id, topic.to_owned()).is_none();
        // Channels may be repeated (in chunks, in the summary): keep the counts.
        self.data
            .topics
            .entry(topic.to_owned())
            .or_insert_with(|| TopicInfo {
                schema: schema.clone(),
                encoding: msg_encoding.to_owned(),
                messages: 0,
            });
        let Some(mapped) = self.wanted.channels.get(topic) else {
            return Ok(new);
        };
        if self
            .dec
            .states
            .get(id as usize)
            .is_some_and(Option::is_some)
        {
            return Ok(new);
        }
        // A mapped topic on two channels is ambiguous, and each would
        // compile its decoder again: refused.
        if let Some(first) = self.mapped_ids.insert(topic.to_owned(), id) {
            return Err(Error::in_field(
                self.path,
                topic,
                format!("the topic is on channels {first} and {id}: which one the testbed maps is ambiguous"),
            ));
        }
        let desc = ChannelDesc {
            topic,
            msg_encoding,
            schema_encoding: &enc,
            schema_name: &schema,
            schema: self.schemas.get(&schema_id).map(|s| s.2.as_slice()),
        };
        let state = channel_state(
            self.path,
            &desc,
            mapped,
            &self.wanted.names[topic],
            self.time,
            &self.limits,
            &mut self.data.channels,
        )?;
        let group = state
            .targets
            .first()
            .map(|t| (t.channel, state.targets.len()));
        self.dec.add(id, state);
        if let Some(prep) = &mut self.prep {
            prep.grow(self.dec.targets);
            if let Some((lead, n)) = group {
                prep.group(lead, n);
            }
        }
        Ok(new)
    }

    /// Checks the mapped topics exist and turns the samples into series.
    fn finish(mut self, map: &IngestMap) -> Result<McapData> {
        let counts = &self.dec.part.counts;
        for (id, topic) in &self.topic_of {
            if let (Some(n), Some(info)) =
                (counts.get(*id as usize), self.data.topics.get_mut(topic))
            {
                info.messages += n;
            }
        }
        for topic in self.wanted.channels.keys() {
            let optional = map
                .mcap
                .iter()
                .filter(|t| &t.topic == topic)
                .all(|t| t.optional);
            if !self.data.topics.contains_key(topic) && !optional {
                let have: Vec<&String> = self.data.topics.keys().collect();
                return Err(Error::in_field(
                    self.path,
                    topic.as_str(),
                    format!(
                        "the testbed maps this topic, but the recording has none (it has {have:?})"
                    ),
                ));
            }
        }
        self.data.messages = self.dec.part.messages;
        self.flush(true);
        match self.prep.take() {
            None => {
                (self.data.series, self.data.start_ns) =
                    to_series(std::mem::take(&mut self.dec.part.raw));
            }
            Some(prep) => match prep.finish() {
                Some((series, stats, t0)) => {
                    self.data.series = series;
                    self.data.stats = Some(stats);
                    self.data.start_ns = t0;
                }
                None => self.data.needs_full_read = true,
            },
        }
        Ok(self.data)
    }
}

/// The MCAP reader every exobench reading uses: CRCs checked and record
/// lengths bounded.
fn linear_reader(emit_chunks: bool) -> LinearReader {
    // CRCs are checked (a damaged chunk is an error, not garbage), and no
    // record may claim more than RECORD_BYTES bytes, so a corrupt length
    // cannot make the reader allocate without bound.
    LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(RECORD_BYTES)
            .with_emit_chunks(emit_chunks),
    )
}

/// What the feed loop hands its caller.
pub(crate) enum Item<'a> {
    /// A record, parsed.
    Record(Record<'a>),
    /// A chunk's record body, unparsed (only when chunks are asked for).
    Chunk(&'a [u8]),
}

/// How a feed ended: at the end of the file (or where the caller stopped
/// it), or at a structural error of the file.
pub(crate) enum Fed {
    /// The end, or the caller's stop.
    Done,
    /// A bad CRC, a cut, a record that does not parse: what, and the
    /// bytes read by then. What came before it was fed.
    Broken(mcap::McapError, u64),
}

/// The one loop over an MCAP file's records, every reading's (ingest,
/// its parallel reader, replay): the reader of [`linear_reader`] fed from
/// `path`, `on(item, bytes read so far)` for each record, which returns
/// whether to go on. The file's own structural errors end it with
/// [`Fed::Broken`] (a caller may keep what came before); errors reading the
/// file or from `on` are errors.
pub(crate) fn feed(
    path: &Path,
    chunks: bool,
    mut on: impl FnMut(Item<'_>, u64) -> Result<bool>,
) -> Result<Fed> {
    let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = linear_reader(chunks);
    let mut fed: u64 = 0;
    while let Some(ev) = reader.next_event() {
        let ev = match ev {
            Ok(e) => e,
            Err(e) => return Ok(Fed::Broken(e, fed)),
        };
        match ev {
            LinearReadEvent::ReadRequest(n) => {
                let got = file
                    .read(reader.insert(n))
                    .map_err(|e| Error::io(path, e))?;
                fed += got as u64;
                reader.notify_read(got);
            }
            LinearReadEvent::Record { data, opcode } => {
                let item = if chunks && opcode == mcap::records::op::CHUNK {
                    Item::Chunk(data)
                } else {
                    match mcap::parse_record(opcode, data) {
                        Ok(r) => Item::Record(r),
                        Err(e) => return Ok(Fed::Broken(e, fed)),
                    }
                };
                if !on(item, fed)? {
                    return Ok(Fed::Done);
                }
            }
        }
    }
    Ok(Fed::Done)
}

/// Reads a recording. With `salvage`, a structural error (a cut, a bad CRC)
/// ends the reading, keeps everything before it and says where it was.
pub fn read_mcap(path: &Path, map: &IngestMap, map_file: &Path, salvage: bool) -> Result<McapData> {
    read_mcap_with(path, map, map_file, salvage, ReadMode::Auto, None)
}

/// [`read_mcap`] with a choice of how (both modes give the same result)
/// and, with `grid`, the time base prepared while reading: memory is then
/// bounded by the chunks in flight and the thinned series.
pub fn read_mcap_with(
    path: &Path,
    map: &IngestMap,
    map_file: &Path,
    salvage: bool,
    mode: ReadMode,
    grid: Option<Grid>,
) -> Result<McapData> {
    let wanted = Wanted::new(map, map_file)?;
    let workers = match mode {
        ReadMode::Auto => std::thread::available_parallelism().map_or(1, |n| n.get().min(8)),
        ReadMode::Parallel(n) => n.max(1),
        ReadMode::Sequential => 0,
    };
    // One core: the reading thread and one worker would only take turns.
    let parallel = workers > 1 || mode == ReadMode::Parallel(1);
    if parallel && !salvage {
        if let Some(summary) = read_summary(path) {
            if let Some(data) = parallel::read(path, map, &wanted, &summary, workers, grid)? {
                return Ok(data);
            }
        }
    }
    read_sequential(path, map, &wanted, salvage, grid)
}

fn new_reading<'a>(
    path: &'a Path,
    map: &IngestMap,
    wanted: &'a Wanted,
    grid: Option<Grid>,
) -> Reading<'a> {
    Reading {
        prep: grid.map(|g| StreamPrep::new(0, g.rate_hz, g.max_gap_s)),
        path,
        time: map.time,
        limits: map.limits,
        wanted,
        schemas: BTreeMap::new(),
        topic_of: BTreeMap::new(),
        mapped_ids: BTreeMap::new(),
        dec: Decoding::default(),
        data: McapData::default(),
    }
}

fn read_sequential(
    path: &Path,
    map: &IngestMap,
    wanted: &Wanted,
    salvage: bool,
    grid: Option<Grid>,
) -> Result<McapData> {
    let mut r = new_reading(path, map, wanted, grid);
    let end = feed(path, false, |item, _| {
        let Item::Record(rec) = item else {
            return Ok(true);
        };
        match rec {
            Record::Schema { header, data: sd } => {
                r.schema(header.id, &header.name, &header.encoding, &sd)
            }
            Record::Channel(ch) => {
                r.channel(ch.id, &ch.topic, &ch.message_encoding, ch.schema_id)?;
            }
            Record::Metadata(m) => r.data.metadata.extend(m.metadata),
            Record::Message { header, data: msg } => {
                r.dec
                    .message(path, header.channel_id, header.log_time, &msg, &[])?;
                r.flush(false);
            }
            _ => {}
        }
        Ok(true)
    })?;
    if let Fed::Broken(e, fed) = end {
        if !salvage {
            return Err(mcap_error(path, fed, &e));
        }
        r.data.cut = Some(format!(
            "{e} near byte {fed}; {} messages kept",
            r.dec.part.messages
        ));
    }
    r.finish(map)
}

/// The file's summary section, if it has a readable one.
fn read_summary(path: &Path) -> Option<mcap::Summary> {
    use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    use std::io::Seek;
    let mut file = File::open(path).ok()?;
    let size = file.metadata().ok()?.len();
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(size)
            .with_record_length_limit(RECORD_BYTES),
    );
    while let Some(ev) = reader.next_event() {
        match ev.ok()? {
            SummaryReadEvent::ReadRequest(n) => {
                let got = file.read(reader.insert(n)).ok()?;
                reader.notify_read(got);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let at = file.seek(to).ok()?;
                reader.notify_seeked(at);
            }
        }
    }
    reader.finish()
}

mod parallel;

/// A channel as the recording declares it.
struct ChannelDesc<'a> {
    topic: &'a str,
    msg_encoding: &'a str,
    schema_encoding: &'a str,
    schema_name: &'a str,
    schema: Option<&'a [u8]>,
}

fn channel_state(
    path: &Path,
    desc: &ChannelDesc<'_>,
    mapped: &[Channel],
    names_field: &str,
    time: TimeSource,
    limits: &Limits,
    all: &mut Vec<Channel>,
) -> Result<ChannelState> {
    let ChannelDesc {
        topic,
        msg_encoding,
        schema_encoding,
        schema_name,
        schema,
    } = *desc;
    let base = all.len();
    all.extend(mapped.iter().cloned());
    let mut fields: Vec<&str> = mapped.iter().map(|c| c.field.as_str()).collect();
    fields.push(names_field);
    fields.push("header.stamp.sec");
    fields.push("header.stamp.nanosec");
    let decoder = match (msg_encoding, schema_encoding) {
        ("cdr", "ros2msg") => {
            let text = std::str::from_utf8(schema.unwrap_or(&[]))
                .map_err(|_| Error::in_field(path, topic, "the ros2msg schema is not UTF-8 text"))?;
            let plan = Registry::parse(schema_name, text, limits)
                .and_then(|reg| Plan::new(&reg, &fields, limits))
                .map_err(|e| schema_error(path, topic, schema_name, &e))?;
            for c in mapped {
                if plan.num_slot(&c.field).is_none() {
                    return Err(Error::in_field(
                        path,
                        format!("{topic}.{}", c.field),
                        format!("the message type `{schema_name}` has no numeric field `{}`", c.field),
                    ));
                }
            }
            Decoder::Cdr { plan, buf: Decoded::default() }
        }
        ("json", _) => Decoder::Json,
        (m, s) => {
            return Err(Error::in_field(
                path,
                topic,
                format!("message encoding `{m}` with schema encoding `{s}` is not supported (cdr with ros2msg, or json)"),
            ))
        }
    };
    let (targets, names_slot, stamp) = match &decoder {
        Decoder::Cdr { plan, .. } => (
            mapped
                .iter()
                .enumerate()
                .map(|(i, c)| Target {
                    channel: base + i,
                    field: c.field.clone(),
                    slot: plan.num_slot(&c.field),
                    pick: c.pick.clone(),
                    factor: c.factor,
                    index: None,
                })
                .collect(),
            plan.str_slot(names_field),
            match (
                time,
                plan.num_slot("header.stamp.sec"),
                plan.num_slot("header.stamp.nanosec"),
            ) {
                (TimeSource::Header, Some(a), Some(b)) => Some((a, b)),
                (TimeSource::Header, _, _) => return Err(Error::in_field(
                    path,
                    topic,
                    "the testbed times samples by `header`, but this message has no header.stamp",
                )),
                _ => None,
            },
        ),
        Decoder::Json => (
            mapped
                .iter()
                .enumerate()
                .map(|(i, c)| Target {
                    channel: base + i,
                    field: c.field.clone(),
                    slot: None,
                    pick: c.pick.clone(),
                    factor: c.factor,
                    index: None,
                })
                .collect(),
            None,
            None,
        ),
    };
    Ok(ChannelState {
        topic: topic.to_owned(),
        decoder,
        targets,
        names_field: names_field.to_owned(),
        names_slot,
        last_names: Vec::new(),
        stamp,
    })
}

/// A schema that does not parse or is over a budget: the file, the topic
/// and field, the schema and the line.
pub(crate) fn schema_error(path: &Path, topic: &str, schema: &str, e: &SchemaError) -> Error {
    let field = if e.field.is_empty() {
        topic.to_owned()
    } else {
        format!("{topic}.{}", e.field)
    };
    let line = if e.line > 0 {
        format!(", line {}", e.line)
    } else {
        String::new()
    };
    let message = format!("schema `{schema}`{line}: {}", e.message);
    match e.budget {
        Some(key) => Error::limit(path, crate::error::Place::File, field, key, message),
        None => Error::in_field(path, field, message),
    }
}

fn json_path<'a>(v: &'a serde_json::Value, path: &str) -> Option<&'a serde_json::Value> {
    path.split('.').try_fold(v, |v, k| v.get(k))
}

fn extract(
    path: &Path,
    st: &mut ChannelState,
    record: usize,
    log_time: u64,
    msg: &[u8],
    series: &mut [Raw],
    json_buf: &mut Vec<f64>,
) -> Result<()> {
    let topic = st.topic.as_str();
    let fail = |field: &str, m: String| {
        Error::content(path, Place::Record(record), format!("{topic}.{field}"), m)
    };
    let mut ns = log_time;
    match &mut st.decoder {
        Decoder::Cdr { plan, buf } => {
            plan.decode(msg, buf).map_err(|e| {
                fail(
                    &e.field,
                    format!(
                        "the message bytes do not match its schema at byte {}: {}",
                        e.offset, e.message
                    ),
                )
            })?;
            if let Some((a, b)) = st.stamp {
                let (s, n) = (
                    buf.nums[a].first().copied().unwrap_or(0.0),
                    buf.nums[b].first().copied().unwrap_or(0.0),
                );
                ns = stamp_ns(s, n).map_err(|(field, m)| fail(field, m))?;
            }
            // Names changed since the last message: resolve `path[name]` again.
            if let Some(ns_slot) = st.names_slot {
                let names = &buf.strs[ns_slot];
                let same = names.len() == st.last_names.len()
                    && names
                        .iter()
                        .zip(&st.last_names)
                        .all(|(r, n)| &msg[r.0..r.1] == n.as_slice());
                if !same {
                    st.last_names = names.iter().map(|r| msg[r.0..r.1].to_vec()).collect();
                    for t in &mut st.targets {
                        if let Pick::Name(n) = &t.pick {
                            t.index = st.last_names.iter().position(|x| x == n.as_bytes());
                        }
                    }
                }
            }
            let names = || {
                let n: Vec<String> = st
                    .last_names
                    .iter()
                    .map(|n| String::from_utf8_lossy(n).into_owned())
                    .collect();
                format!("`{}` ({})", st.names_field, n.join(", "))
            };
            for (i, t) in st.targets.iter().enumerate() {
                let vals = &buf.nums[t.slot.unwrap_or(0)];
                store(series, t, vals, t.index, ns, &names, &fail)
                    .inspect_err(|_| unstore(series, &st.targets[..i]))?;
            }
        }
        Decoder::Json => {
            let v: serde_json::Value = serde_json::from_slice(msg)
                .map_err(|e| fail("", format!("not valid JSON: {e}")))?;
            let names: Vec<String> = json_path(&v, &st.names_field)
                .and_then(|n| n.as_array())
                .map(|a| {
                    a.iter()
                        .filter_map(|s| s.as_str().map(str::to_owned))
                        .collect()
                })
                .unwrap_or_default();
            for (i, t) in st.targets.iter().enumerate() {
                json_buf.clear();
                let found = match json_path(&v, &t.field) {
                    Some(serde_json::Value::Number(n)) => {
                        json_buf.push(n.as_f64().unwrap_or(f64::NAN));
                        Ok(())
                    }
                    Some(serde_json::Value::Array(a)) => {
                        json_buf.extend(a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)));
                        Ok(())
                    }
                    Some(serde_json::Value::Null) => {
                        json_buf.push(f64::NAN);
                        Ok(())
                    }
                    _ => Err(fail(
                        &t.field,
                        "no such numeric field in the JSON message".into(),
                    )),
                };
                let idx = match &t.pick {
                    Pick::Name(n) => names.iter().position(|x| x == n),
                    _ => None,
                };
                found
                    .and_then(|()| {
                        store(
                            series,
                            t,
                            json_buf,
                            idx,
                            ns,
                            &|| format!("`{}` ({})", st.names_field, names.join(", ")),
                            &fail,
                        )
                    })
                    .inspect_err(|_| unstore(series, &st.targets[..i]))?;
            }
        }
    }
    Ok(())
}

/// A header stamp in ns, checked: whole seconds from 0 on, nanoseconds
/// below 1e9, and a sum that fits in u64 (a lab's schema may declare the
/// fields wider than ROS 2's int32 / uint32). Errors name the field.
fn stamp_ns(sec: f64, nanosec: f64) -> std::result::Result<u64, (&'static str, String)> {
    if !(sec >= 0.0 && sec.fract() == 0.0 && sec < u64::MAX as f64) {
        return Err((
            "header.stamp.sec",
            format!("{sec} is not a time in whole seconds from 0"),
        ));
    }
    if !(nanosec >= 0.0 && nanosec.fract() == 0.0 && nanosec < 1e9) {
        return Err((
            "header.stamp.nanosec",
            format!("{nanosec} is not in 0..1e9"),
        ));
    }
    (sec as u64)
        .checked_mul(1_000_000_000)
        .and_then(|s| s.checked_add(nanosec as u64))
        .ok_or_else(|| {
            (
                "header.stamp.sec",
                format!("{sec} s does not fit in 64-bit nanoseconds"),
            )
        })
}

/// Picks a target's value out of its field's values and stores it, scaled;
/// a missing element or a non-finite value is an error naming the field.
#[inline]
fn store(
    series: &mut [Raw],
    t: &Target,
    vals: &[f64],
    index: Option<usize>,
    ns: u64,
    names: &dyn Fn() -> String,
    fail: &dyn Fn(&str, String) -> Error,
) -> Result<()> {
    let v = pick(vals, &t.pick, index)
        .ok_or_else(|| fail(&t.field, missing_message(&t.pick, vals.len(), names)))?;
    push(series, t.channel, ns, v * t.factor, &|m| fail(&t.field, m))
}

/// Takes back the samples one message stored before a later target of it
/// failed: a message's targets are stored all or none, so they keep the
/// same timestamps (the streaming preparation relies on it).
fn unstore(series: &mut [Raw], done: &[Target]) {
    for t in done {
        let s = &mut series[t.channel];
        s.ns.pop();
        s.v.pop();
    }
}

/// Why a selector found no value; `names` describes the names array (only
/// built when a name was missing).
fn missing_message(p: &Pick, n: usize, names: &dyn Fn() -> String) -> String {
    match p {
        Pick::Scalar => format!("expected one value, found {n}"),
        Pick::Index(i) => format!("no element {i}: the field has {n}"),
        Pick::Name(name) => format!("no element named `{name}` in {}", names()),
    }
}

fn pick(vals: &[f64], p: &Pick, index: Option<usize>) -> Option<f64> {
    match p {
        Pick::Scalar => (vals.len() == 1).then(|| vals[0]),
        Pick::Index(i) => vals.get(*i).copied(),
        Pick::Name(_) => index.and_then(|i| vals.get(i).copied()),
    }
}

#[inline]
fn push(
    series: &mut [Raw],
    channel: usize,
    t: u64,
    v: f64,
    fail: &dyn Fn(String) -> Error,
) -> Result<()> {
    if !v.is_finite() {
        return Err(fail(format!("value {v} is not a finite number")));
    }
    let s = &mut series[channel];
    s.ns.push(t);
    s.v.push(v);
    Ok(())
}
