//! Reading MCAP recordings: streamed record by record (memory bounded by a
//! chunk, not the file), channels decoded from the schema the file stores
//! (`ros2msg` with CDR, or `jsonschema` with JSON), mapped onto standardized
//! channels by the testbed's [`IngestMap`].

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek};
use std::path::Path;

use crate::config::ingest_map::{Channel, IngestMap, TimeSource};
use crate::config::limits::Limits;
use crate::error::{Error, Result};
use crate::read::align::{ChannelStats, Series};
use crate::read::mcap::{mcap_error, read_summary, visit, Catalog, Fed, Visitor};
use crate::read::stream::StreamPrep;

pub(crate) mod channel;
pub(crate) mod extract;
mod parallel;

use channel::{channel_state, ChannelState};
use extract::{extract, Raw};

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
    catalog: Catalog,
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
    /// A channel seen for the first time: every topic is counted, a
    /// mapped one is claimed and compiled.
    fn channel(&mut self, id: u16) -> Result<()> {
        let Some(desc) = self.catalog.desc(id) else {
            return Ok(());
        };
        let topic = desc.topic.to_owned();
        self.data
            .topics
            .entry(topic.clone())
            .or_insert_with(|| TopicInfo {
                schema: desc.schema_name.to_owned(),
                encoding: desc.msg_encoding.to_owned(),
                messages: 0,
            });
        let wanted = self.wanted;
        let Some(mapped) = wanted.channels.get(&topic) else {
            return Ok(());
        };
        self.catalog.claim(self.path, id)?;
        let Some(desc) = self.catalog.desc(id) else {
            return Ok(());
        };
        let state = channel_state(
            self.path,
            &desc,
            mapped,
            &wanted.names[&topic],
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
        Ok(())
    }

    /// Checks the mapped topics exist and turns the samples into series.
    fn finish(mut self, map: &IngestMap) -> Result<McapData> {
        let counts = &self.dec.part.counts;
        for (id, topic) in self.catalog.topics() {
            if let (Some(n), Some(info)) =
                (counts.get(id as usize), self.data.topics.get_mut(topic))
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
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    read_mcap_from(path, file, map, map_file, salvage, mode, grid)
}

/// [`read_mcap_with`] from any seekable input (a file, or a recording in
/// memory as `std::io::Cursor`), named `name` in errors.
pub fn read_mcap_from(
    name: &Path,
    mut input: impl Read + Seek,
    map: &IngestMap,
    map_file: &Path,
    salvage: bool,
    mode: ReadMode,
    grid: Option<Grid>,
) -> Result<McapData> {
    let wanted = Wanted::new(map, map_file)?;
    let workers = match mode {
        ReadMode::Auto => crate::work::cores().min(8),
        ReadMode::Parallel(n) => n.max(1),
        ReadMode::Sequential => 0,
    };
    // One core: the reading thread and one worker would only take turns.
    let parallel = workers > 1 || mode == ReadMode::Parallel(1);
    if parallel && !salvage {
        if let Some(summary) = read_summary(&mut input) {
            rewind(name, &mut input)?;
            let read = parallel::read(name, &mut input, map, &wanted, &summary, workers, grid)?;
            if let Some(data) = read {
                return Ok(data);
            }
        }
        rewind(name, &mut input)?;
    }
    read_sequential(name, input, map, &wanted, salvage, grid)
}

fn rewind(name: &Path, input: &mut impl Seek) -> Result<()> {
    input
        .seek(std::io::SeekFrom::Start(0))
        .map(|_| ())
        .map_err(|e| Error::io(name, e))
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
        catalog: Catalog::default(),
        dec: Decoding::default(),
        data: McapData::default(),
    }
}

fn read_sequential(
    path: &Path,
    input: impl Read,
    map: &IngestMap,
    wanted: &Wanted,
    salvage: bool,
    grid: Option<Grid>,
) -> Result<McapData> {
    let mut r = new_reading(path, map, wanted, grid);
    let end = visit(path, input, &mut r)?;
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

impl Visitor for Reading<'_> {
    fn catalog(&mut self) -> &mut Catalog {
        &mut self.catalog
    }

    fn channel(&mut self, id: u16) -> Result<()> {
        Reading::channel(self, id)
    }

    fn metadata(&mut self, m: BTreeMap<String, String>) {
        self.data.metadata.extend(m);
    }

    fn message(&mut self, channel: u16, log_time: u64, data: &[u8]) -> Result<()> {
        self.dec.message(self.path, channel, log_time, data, &[])?;
        self.flush(false);
        Ok(())
    }
}
