//! The one MCAP reader, every reading's (ingest's [`super::mcap_source`],
//! its parallel reader, and the replay of a session): the record loop
//! ([`feed`]) over any [`Read`], the summary over any [`Read`] + [`Seek`],
//! the schemas and channels seen so far ([`Catalog`]) and the loop that
//! hands a [`Visitor`] each new channel, the metadata and the messages
//! ([`visit`]). A ros2msg channel's decoding plan is compiled here too
//! ([`ros2_plan`]), so ingest and replay refuse a bad schema alike.
//!
//! A recording in memory reads as a file does: `std::io::Cursor` over its
//! bytes.

use std::collections::BTreeMap;
use std::io::{Read, Seek};
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::budget::RECORD_BYTES;
use crate::config::limits::Limits;
use crate::error::{Error, Place, Result};
use crate::read::cdr::{DecodeError, Plan};
use crate::read::ros2msg::{Registry, SchemaError};

/// A structural error of the file at byte `at`: the file and the byte.
pub(crate) fn mcap_error(path: &Path, at: u64, e: &mcap::McapError) -> Error {
    Error::content(path, Place::Byte(at), "", format!("MCAP: {e}"))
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

/// The one loop over an MCAP file's records: the reader of
/// [`linear_reader`] fed from `input` (named `path` in errors), `on(item,
/// bytes read so far)` for each record, which returns whether to go on.
/// The file's own structural errors end it with [`Fed::Broken`] (a caller
/// may keep what came before); errors reading `input` or from `on` are
/// errors.
pub(crate) fn feed(
    path: &Path,
    mut input: impl Read,
    chunks: bool,
    mut on: impl FnMut(Item<'_>, u64) -> Result<bool>,
) -> Result<Fed> {
    let mut reader = linear_reader(chunks);
    let mut fed: u64 = 0;
    while let Some(ev) = reader.next_event() {
        let ev = match ev {
            Ok(e) => e,
            Err(e) => return Ok(Fed::Broken(e, fed)),
        };
        match ev {
            LinearReadEvent::ReadRequest(n) => {
                let got = input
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

/// The file's summary section, if it has a readable one. Leaves `input`
/// anywhere: seek before reading on.
pub(crate) fn read_summary(input: &mut (impl Read + Seek)) -> Option<mcap::Summary> {
    use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    let size = input.seek(std::io::SeekFrom::End(0)).ok()?;
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(size)
            .with_record_length_limit(RECORD_BYTES),
    );
    while let Some(ev) = reader.next_event() {
        match ev.ok()? {
            SummaryReadEvent::ReadRequest(n) => {
                let got = input.read(reader.insert(n)).ok()?;
                reader.notify_read(got);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let at = input.seek(to).ok()?;
                reader.notify_seeked(at);
            }
        }
    }
    reader.finish()
}

/// A channel as the recording declares it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ChannelDesc<'a> {
    /// Its topic.
    pub topic: &'a str,
    /// Its message encoding (`cdr`, `json`, …).
    pub msg_encoding: &'a str,
    /// Its schema's encoding (`ros2msg`, `jsonschema`, …; empty without one).
    pub schema_encoding: &'a str,
    /// Its schema's name.
    pub schema_name: &'a str,
    /// Its schema's text, where the file has it.
    pub schema: Option<&'a [u8]>,
}

impl ChannelDesc<'_> {
    /// Whether its messages are CDR described by a ros2msg schema.
    pub fn is_ros2(&self) -> bool {
        self.msg_encoding == "cdr" && self.schema_encoding == "ros2msg"
    }
}

#[derive(Debug, Clone, Default)]
struct Schema {
    name: String,
    encoding: String,
    body: Vec<u8>,
}

#[derive(Debug, Clone)]
struct ChannelRec {
    topic: String,
    encoding: String,
    schema_id: u16,
}

/// The schemas and channels a reading has seen, and which topics it reads:
/// a topic read on two channels is ambiguous and refused.
#[derive(Debug, Clone, Default)]
pub(crate) struct Catalog {
    schemas: BTreeMap<u16, Schema>,
    channels: BTreeMap<u16, ChannelRec>,
    claimed: BTreeMap<String, u16>,
}

impl Catalog {
    /// A schema record.
    pub fn schema(&mut self, id: u16, name: &str, encoding: &str, body: &[u8]) {
        let s = Schema {
            name: name.to_owned(),
            encoding: encoding.to_owned(),
            body: body.to_vec(),
        };
        self.schemas.insert(id, s);
    }

    /// A channel record; whether its id is new (channels repeat: in every
    /// chunk, in the summary).
    pub fn channel(&mut self, id: u16, topic: &str, encoding: &str, schema_id: u16) -> bool {
        if self.channels.contains_key(&id) {
            return false;
        }
        let c = ChannelRec {
            topic: topic.to_owned(),
            encoding: encoding.to_owned(),
            schema_id,
        };
        self.channels.insert(id, c);
        true
    }

    /// A channel seen, with its schema.
    pub fn desc(&self, id: u16) -> Option<ChannelDesc<'_>> {
        let c = self.channels.get(&id)?;
        let s = self.schemas.get(&c.schema_id);
        Some(ChannelDesc {
            topic: &c.topic,
            msg_encoding: &c.encoding,
            schema_encoding: s.map_or("", |s| s.encoding.as_str()),
            schema_name: s.map_or("", |s| s.name.as_str()),
            schema: s.map(|s| s.body.as_slice()),
        })
    }

    /// The channels seen: id and topic.
    pub fn topics(&self) -> impl Iterator<Item = (u16, &str)> {
        self.channels.iter().map(|(id, c)| (*id, c.topic.as_str()))
    }

    /// The reading takes channel `id`'s messages: refused when another
    /// channel already carries its topic, as which one to read would be
    /// ambiguous (and each would compile its decoder again).
    pub fn claim(&mut self, path: &Path, id: u16) -> Result<()> {
        let Some(c) = self.channels.get(&id) else {
            return Ok(());
        };
        match self.claimed.get(&c.topic) {
            Some(&first) if first != id => Err(Error::in_field(
                path,
                &c.topic,
                format!(
                    "the topic is on channels {first} and {id}: which one to read is ambiguous"
                ),
            )),
            _ => {
                self.claimed.insert(c.topic.clone(), id);
                Ok(())
            }
        }
    }
}

/// What a reading does with a recording's contents, in file order.
pub(crate) trait Visitor {
    /// Its catalog, which [`visit`] keeps up to date.
    fn catalog(&mut self) -> &mut Catalog;
    /// A channel seen for the first time (its description is in the catalog).
    fn channel(&mut self, id: u16) -> Result<()>;
    /// A metadata record.
    fn metadata(&mut self, m: BTreeMap<String, String>);
    /// A message.
    fn message(&mut self, channel: u16, log_time: u64, data: &[u8]) -> Result<()>;
}

/// Reads `input` (named `path` in errors) in file order into `v`.
pub(crate) fn visit(path: &Path, input: impl Read, v: &mut impl Visitor) -> Result<Fed> {
    feed(path, input, false, |item, _| {
        let Item::Record(rec) = item else {
            return Ok(true);
        };
        match rec {
            Record::Schema { header, data } => {
                v.catalog()
                    .schema(header.id, &header.name, &header.encoding, &data)
            }
            Record::Channel(ch)
                if v.catalog()
                    .channel(ch.id, &ch.topic, &ch.message_encoding, ch.schema_id) =>
            {
                v.channel(ch.id)?
            }
            Record::Metadata(m) => v.metadata(m.metadata),
            Record::Message { header, data } => {
                v.message(header.channel_id, header.log_time, &data)?
            }
            _ => {}
        }
        Ok(true)
    })
}

/// The decoding plan of a ros2msg channel for `fields`, of which `numeric`
/// must be numbers. Budgets are `limits`': a recording is as hostile as any
/// input.
pub(crate) fn ros2_plan(
    path: &Path,
    desc: &ChannelDesc<'_>,
    fields: &[&str],
    numeric: &[&str],
    limits: &Limits,
) -> Result<Plan> {
    let (topic, name) = (desc.topic, desc.schema_name);
    let text = std::str::from_utf8(desc.schema.unwrap_or(&[]))
        .map_err(|_| Error::in_field(path, topic, "the ros2msg schema is not UTF-8 text"))?;
    let plan = Registry::parse(name, text, limits)
        .and_then(|reg| Plan::new(&reg, fields, limits))
        .map_err(|e| schema_error(path, topic, name, &e))?;
    if let Some(f) = numeric.iter().find(|f| plan.num_slot(f).is_none()) {
        return Err(Error::in_field(
            path,
            format!("{topic}.{f}"),
            format!("the message type `{name}` has no numeric field `{f}`"),
        ));
    }
    Ok(plan)
}

/// A schema that does not parse or is over a budget: the file, the topic
/// and field, the schema and the line.
fn schema_error(path: &Path, topic: &str, schema: &str, e: &SchemaError) -> Error {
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
        Some(key) => Error::limit(path, Place::File, field, key, message),
        None => Error::in_field(path, field, message),
    }
}

/// A message whose bytes do not match its schema: the file, the record,
/// the topic and field, the byte.
pub(crate) fn decode_error(path: &Path, record: usize, topic: &str, e: &DecodeError) -> Error {
    Error::content(
        path,
        Place::Record(record),
        format!("{topic}.{}", e.field),
        format!(
            "the message bytes do not match its schema at byte {}: {}",
            e.offset, e.message
        ),
    )
}
