//! A chunked MCAP writer for the trajectory sink's hot path (<https://mcap.dev/spec>).
//!
//! Why ours and not [`mcap::Writer`]: the crate streams every record into a streaming zstd
//! compressor with several tiny writes per message (opcode, length, header fields, data), and at
//! full rate that streaming path (`ZSTD_compressStream2`, its window copies and the `extDict`
//! match search) cost more than twice the integration of the same members. This writer appends
//! each message record, its protobuf encoded in place, to one reused uncompressed chunk buffer
//! and compresses the whole chunk in one call (zstd's bulk API with a context reused across
//! chunks, or an lz4 frame) when the buffer reaches the chunk size.
//!
//! The file is the one [`mcap::Writer`] writes with statistics, message indexes, chunk indexes,
//! attachment and metadata indexes and summary offsets on (all always on here): magic, Header,
//! then in the data section Metadata and Attachment records (written outside chunks; each closes
//! the open chunk) and Chunks holding the Schema and Channel records (in the chunk open when they
//! are added, as the crate does) and the Message records, each chunk followed by its Message
//! Index records; Data End with the CRC of the data section; a summary section with every Schema
//! and Channel, Statistics, Chunk Index, Attachment Index and Metadata Index records and the
//! Summary Offsets of these groups; the Footer with the summary CRC; magic. Chunk records carry
//! the CRC of their uncompressed records, attachments the CRC of their record. Records other
//! than messages are serialized with the `mcap` crate's own record types (binrw), so their byte
//! layout is the crate's; the message record is written by hand (it is the hot path) and every
//! record is read back by the crate's reader in the tests below.
//!
//! I/O errors come back as [`SinkError::Io`] naming the path given at creation; nothing panics on
//! a failing writer. After an I/O error every further call fails.

use std::collections::BTreeMap;
use std::io::{Cursor, Write};
use std::path::{Path, PathBuf};

use binrw::{BinWrite, BinWriterExt};
use mcap::records::{
    op, AttachmentHeader, AttachmentIndex, Channel, ChunkHeader, ChunkIndex, DataEnd, Header,
    MessageHeader, MessageIndex, MessageIndexEntry, Metadata, MetadataIndex, SchemaHeader,
    Statistics, SummaryOffset,
};

use super::SinkError;

const SINK: &str = "mcap";

/// Default target size of a chunk's uncompressed records (bytes).
pub const DEFAULT_CHUNK_SIZE_BYTES: u64 = 4 * 1024 * 1024;
/// Default zstd level of [`ChunkCompression::Zstd`]: the default of `outputs.mcap.zstd_level`.
pub const DEFAULT_ZSTD_LEVEL: i32 = crate::config::DEFAULT_MCAP_ZSTD_LEVEL;
/// lz4 frame compression level (0 = lz4's fast default, as the `mcap` crate uses).
const LZ4_LEVEL: u32 = 0;

/// Opcode, record length, channel id, sequence, log time, publish time.
const MESSAGE_PREFIX_LEN: usize = 1 + 8 + 2 + 4 + 8 + 8;

/// How chunks are compressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChunkCompression {
    /// Stored as is (`compression = ""`).
    None,
    /// One zstd frame per chunk at this level (negative levels are zstd's fast levels).
    Zstd { level: i32 },
    /// One lz4 frame per chunk, without block checksums (the chunk CRC covers the data).
    Lz4,
}

impl ChunkCompression {
    /// The chunk record's compression string.
    pub fn name(self) -> &'static str {
        match self {
            ChunkCompression::None => "",
            ChunkCompression::Zstd { .. } => "zstd",
            ChunkCompression::Lz4 => "lz4",
        }
    }
}

/// Options of a [`McapWriter`]; build with [`McapWriteOptions::new`] and the setters, then
/// [`McapWriteOptions::create`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct McapWriteOptions {
    /// Chunk compression; default zstd at [`DEFAULT_ZSTD_LEVEL`].
    pub compression: ChunkCompression,
    /// A chunk is closed once its uncompressed records exceed this many bytes (the record that
    /// crosses the size stays in the chunk); default [`DEFAULT_CHUNK_SIZE_BYTES`].
    pub chunk_size_bytes: u64,
    /// The Header's profile; default `""` (none).
    pub profile: String,
    /// The Header's library string; default [`mcap::LIBRARY_IDENTIFIER`], what the files said
    /// when the crate wrote them (the records are the crate's).
    pub library: String,
}

impl Default for McapWriteOptions {
    fn default() -> Self {
        McapWriteOptions {
            compression: ChunkCompression::Zstd {
                level: DEFAULT_ZSTD_LEVEL,
            },
            chunk_size_bytes: DEFAULT_CHUNK_SIZE_BYTES,
            profile: String::new(),
            library: mcap::LIBRARY_IDENTIFIER.to_string(),
        }
    }
}

impl McapWriteOptions {
    /// The defaults (see the fields).
    pub fn new() -> Self {
        Self::default()
    }
    pub fn compression(mut self, compression: ChunkCompression) -> Self {
        self.compression = compression;
        self
    }
    pub fn chunk_size(mut self, bytes: u64) -> Self {
        self.chunk_size_bytes = bytes;
        self
    }
    pub fn profile(mut self, profile: impl Into<String>) -> Self {
        self.profile = profile.into();
        self
    }
    pub fn library(mut self, library: impl Into<String>) -> Self {
        self.library = library.into();
        self
    }
    /// Start a file on `w` (magic and Header are written now); `path` names it in errors.
    pub fn create<W: Write>(self, w: W, path: &Path) -> Result<McapWriter<W>, SinkError> {
        McapWriter::with_options(w, path, self)
    }
}

/// The output stream with its position, the running data-section CRC and the failure flag.
struct Output<W> {
    w: W,
    path: PathBuf,
    pos: u64,
    crc: crc32fast::Hasher,
    failed: bool,
}

impl<W: Write> Output<W> {
    fn usable(&self) -> Result<(), SinkError> {
        if self.failed {
            Err(format_err(&self.path, "a write to the file failed earlier"))
        } else {
            Ok(())
        }
    }

    /// Write `bytes` to the data section (they enter its CRC).
    fn emit(&mut self, bytes: &[u8]) -> Result<(), SinkError> {
        self.usable()?;
        if let Err(e) = self.w.write_all(bytes) {
            self.failed = true;
            return Err(SinkError::io(&self.path, e));
        }
        self.crc.update(bytes);
        self.pos += bytes.len() as u64;
        Ok(())
    }
}

fn format_err(path: &Path, message: impl std::fmt::Display) -> SinkError {
    SinkError::format(SINK, format!("{}: {message}", path.display()))
}

/// Append record `op` with body `body` (serialized by the crate's binrw layout) to `buf`.
fn put_record<T>(buf: &mut Vec<u8>, op: u8, body: &T) -> Result<(), binrw::Error>
where
    T: for<'a> BinWrite<Args<'a> = ()>,
{
    let start = buf.len();
    buf.push(op);
    buf.extend_from_slice(&[0; 8]);
    let body_start = buf.len() as u64;
    let mut cursor = Cursor::new(&mut *buf);
    cursor.set_position(body_start);
    cursor.write_le(body)?;
    patch_len(buf, start);
    Ok(())
}

/// Set the length field of the record starting at `start` to the bytes that follow it.
fn patch_len(buf: &mut [u8], start: usize) {
    let len = (buf.len() - start - 9) as u64;
    buf[start + 1..start + 9].copy_from_slice(&len.to_le_bytes());
}

/// A schema as added, for the summary.
struct SchemaEntry {
    header: SchemaHeader,
    data: Vec<u8>,
}

/// Writes one MCAP file; see the module documentation for the layout.
pub struct McapWriter<W: Write> {
    out: Output<W>,
    compression: ChunkCompression,
    chunk_size: usize,
    zstd: Option<zstd::bulk::Compressor<'static>>,
    /// Uncompressed records of the open chunk (empty: no chunk open).
    chunk: Vec<u8>,
    /// Log time bounds of the open chunk's messages.
    chunk_bounds: Option<(u64, u64)>,
    /// Message index entries of the open chunk, by channel id - 1.
    chunk_entries: Vec<Vec<MessageIndexEntry>>,
    /// Compressed chunk (reused).
    packed: Vec<u8>,
    /// Serialization of records other than messages (reused).
    scratch: Vec<u8>,
    /// Schema id i + 1 is `schemas[i]`.
    schemas: Vec<SchemaEntry>,
    /// Channel id i + 1 is `channels[i]`.
    channels: Vec<Channel>,
    /// Messages written, by channel id - 1.
    channel_counts: Vec<u64>,
    message_bounds: Option<(u64, u64)>,
    chunk_indexes: Vec<ChunkIndex>,
    attachment_indexes: Vec<AttachmentIndex>,
    metadata_indexes: Vec<MetadataIndex>,
}

impl<W: Write> McapWriter<W> {
    /// Start a file with `opts` (see [`McapWriteOptions::create`]).
    pub fn with_options(
        w: W,
        path: &Path,
        opts: McapWriteOptions,
    ) -> Result<McapWriter<W>, SinkError> {
        let zstd = match opts.compression {
            ChunkCompression::Zstd { level } => Some(
                zstd::bulk::Compressor::new(level)
                    .map_err(|e| format_err(path, format!("zstd level {level}: {e}")))?,
            ),
            _ => None,
        };
        let chunk_size = usize::try_from(opts.chunk_size_bytes.max(1))
            .map_err(|_| format_err(path, "chunk size does not fit in memory"))?;
        let mut writer = McapWriter {
            out: Output {
                w,
                path: path.to_path_buf(),
                pos: 0,
                crc: crc32fast::Hasher::new(),
                failed: false,
            },
            compression: opts.compression,
            chunk_size,
            zstd,
            // Room for a full chunk and the message that crosses its size (huge chunk sizes
            // grow the buffer as needed instead).
            chunk: Vec::with_capacity(chunk_size.min(64 << 20) + 64 * 1024),
            chunk_bounds: None,
            chunk_entries: Vec::new(),
            packed: Vec::new(),
            scratch: Vec::with_capacity(4096),
            schemas: Vec::new(),
            channels: Vec::new(),
            channel_counts: Vec::new(),
            message_bounds: None,
            chunk_indexes: Vec::new(),
            attachment_indexes: Vec::new(),
            metadata_indexes: Vec::new(),
        };
        writer.scratch.extend_from_slice(mcap::MAGIC);
        let header = Header {
            profile: opts.profile,
            library: opts.library,
        };
        put_record(&mut writer.scratch, op::HEADER, &header).map_err(|e| writer.binrw_err(e))?;
        writer.emit_scratch()?;
        Ok(writer)
    }

    fn binrw_err(&self, e: binrw::Error) -> SinkError {
        format_err(&self.out.path, format!("record serialization: {e}"))
    }

    fn emit_scratch(&mut self) -> Result<(), SinkError> {
        let r = self.out.emit(&self.scratch);
        self.scratch.clear();
        r
    }

    /// Add a schema, returning its id (from 1). Adding the same name, encoding and data again
    /// returns the first id. Its record goes into the open chunk, as with [`mcap::Writer`].
    pub fn add_schema(
        &mut self,
        name: &str,
        encoding: &str,
        data: &[u8],
    ) -> Result<u16, SinkError> {
        self.out.usable()?;
        if let Some(i) = self
            .schemas
            .iter()
            .position(|s| s.header.name == name && s.header.encoding == encoding && s.data == data)
        {
            return Ok(i as u16 + 1);
        }
        let id = u16::try_from(self.schemas.len() + 1)
            .map_err(|_| format_err(&self.out.path, "more than 65535 schemas"))?;
        let data_len = u32::try_from(data.len())
            .map_err(|_| format_err(&self.out.path, format!("schema {name} exceeds 4 GiB")))?;
        let header = SchemaHeader {
            id,
            name: name.to_string(),
            encoding: encoding.to_string(),
        };
        let start = self.chunk.len();
        let r = put_record(&mut self.chunk, op::SCHEMA, &header);
        if let Err(e) = r {
            self.chunk.truncate(start);
            return Err(self.binrw_err(e));
        }
        self.chunk.extend_from_slice(&data_len.to_le_bytes());
        self.chunk.extend_from_slice(data);
        patch_len(&mut self.chunk, start);
        self.schemas.push(SchemaEntry {
            header,
            data: data.to_vec(),
        });
        self.close_chunk_if_full()?;
        Ok(id)
    }

    /// Add a channel on schema `schema_id` (0: no schema), returning its id (from 1). Its record
    /// goes into the open chunk.
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16, SinkError> {
        self.out.usable()?;
        if schema_id as usize > self.schemas.len() {
            return Err(format_err(
                &self.out.path,
                format!("channel {topic}: unknown schema id {schema_id}"),
            ));
        }
        let id = u16::try_from(self.channels.len() + 1)
            .map_err(|_| format_err(&self.out.path, "more than 65535 channels"))?;
        let channel = Channel {
            id,
            schema_id,
            topic: topic.to_string(),
            message_encoding: message_encoding.to_string(),
            metadata: metadata.clone(),
        };
        let start = self.chunk.len();
        if let Err(e) = put_record(&mut self.chunk, op::CHANNEL, &channel) {
            self.chunk.truncate(start);
            return Err(self.binrw_err(e));
        }
        self.channels.push(channel);
        self.channel_counts.push(0);
        self.chunk_entries.push(Vec::new());
        self.close_chunk_if_full()?;
        Ok(id)
    }

    /// Append a message record whose data `encode` appends to the buffer it is given (the open
    /// chunk itself: nothing is copied). `header.channel_id` must come from [`Self::add_channel`].
    pub fn write_with(
        &mut self,
        header: &MessageHeader,
        encode: impl FnOnce(&mut Vec<u8>),
    ) -> Result<(), SinkError> {
        self.out.usable()?;
        let c = header.channel_id as usize;
        if c == 0 || c > self.channels.len() {
            return Err(format_err(
                &self.out.path,
                format!(
                    "message {} on unknown channel id {}",
                    header.sequence, header.channel_id
                ),
            ));
        }
        let start = self.chunk.len();
        let mut prefix = [0u8; MESSAGE_PREFIX_LEN];
        prefix[0] = op::MESSAGE;
        // prefix[1..9]: the record length, filled in below.
        prefix[9..11].copy_from_slice(&header.channel_id.to_le_bytes());
        prefix[11..15].copy_from_slice(&header.sequence.to_le_bytes());
        prefix[15..23].copy_from_slice(&header.log_time.to_le_bytes());
        prefix[23..31].copy_from_slice(&header.publish_time.to_le_bytes());
        self.chunk.extend_from_slice(&prefix);
        encode(&mut self.chunk);
        patch_len(&mut self.chunk, start);

        let t = header.log_time;
        self.chunk_entries[c - 1].push(MessageIndexEntry {
            log_time: t,
            offset: start as u64,
        });
        self.channel_counts[c - 1] += 1;
        self.chunk_bounds = Some(match self.chunk_bounds {
            None => (t, t),
            Some((a, b)) => (a.min(t), b.max(t)),
        });
        self.message_bounds = Some(match self.message_bounds {
            None => (t, t),
            Some((a, b)) => (a.min(t), b.max(t)),
        });
        self.close_chunk_if_full()
    }

    /// Append a protobuf message, encoded straight into the open chunk.
    pub fn write_message(
        &mut self,
        header: &MessageHeader,
        message: &impl prost::Message,
    ) -> Result<(), SinkError> {
        // Encoding into a Vec cannot run out of room, so the infallible form is exact.
        self.write_with(header, |buf| message.encode_raw(buf))
    }

    /// Append a message whose data is already serialized.
    pub fn write_bytes(&mut self, header: &MessageHeader, data: &[u8]) -> Result<(), SinkError> {
        self.write_with(header, |buf| buf.extend_from_slice(data))
    }

    /// Write a Metadata record (outside chunks; closes the open chunk) and index it.
    pub fn write_metadata(&mut self, metadata: &Metadata) -> Result<(), SinkError> {
        self.close_chunk()?;
        put_record(&mut self.scratch, op::METADATA, metadata).map_err(|e| self.binrw_err(e))?;
        let offset = self.out.pos;
        let length = self.scratch.len() as u64;
        self.emit_scratch()?;
        self.metadata_indexes.push(MetadataIndex {
            offset,
            length,
            name: metadata.name.clone(),
        });
        Ok(())
    }

    /// Write an Attachment record (outside chunks; closes the open chunk) with its CRC, and
    /// index it.
    pub fn attach(&mut self, attachment: &mcap::Attachment) -> Result<(), SinkError> {
        self.close_chunk()?;
        let header = AttachmentHeader {
            log_time: attachment.log_time,
            create_time: attachment.create_time,
            name: attachment.name.clone(),
            media_type: attachment.media_type.clone(),
        };
        put_record(&mut self.scratch, op::ATTACHMENT, &header).map_err(|e| self.binrw_err(e))?;
        let data: &[u8] = &attachment.data;
        self.scratch
            .extend_from_slice(&(data.len() as u64).to_le_bytes());
        self.scratch.extend_from_slice(data);
        let crc = crc32fast::hash(&self.scratch[9..]);
        self.scratch.extend_from_slice(&crc.to_le_bytes());
        patch_len(&mut self.scratch, 0);
        let offset = self.out.pos;
        let length = self.scratch.len() as u64;
        self.emit_scratch()?;
        self.attachment_indexes.push(AttachmentIndex {
            offset,
            length,
            log_time: header.log_time,
            create_time: header.create_time,
            data_size: data.len() as u64,
            name: header.name,
            media_type: header.media_type,
        });
        Ok(())
    }

    fn close_chunk_if_full(&mut self) -> Result<(), SinkError> {
        // Closed once larger than the target, as `mcap::Writer` does (it checks before the next
        // message; closing now gives the same bytes and lets the buffer be reused at once).
        if self.chunk.len() > self.chunk_size {
            self.close_chunk()
        } else {
            Ok(())
        }
    }

    /// Compress and write the open chunk, then its message indexes.
    fn close_chunk(&mut self) -> Result<(), SinkError> {
        self.out.usable()?;
        if self.chunk.is_empty() {
            return Ok(());
        }
        let uncompressed_crc = crc32fast::hash(&self.chunk);
        match self.compression {
            ChunkCompression::None => {}
            ChunkCompression::Zstd { level } => {
                self.packed.clear();
                self.packed.reserve(zstd::compress_bound(self.chunk.len()));
                let zstd = self
                    .zstd
                    .as_mut()
                    .expect("a zstd writer holds a compressor");
                zstd.compress_to_buffer(&self.chunk, &mut self.packed)
                    .map_err(|e| format_err(&self.out.path, format!("zstd level {level}: {e}")))?;
            }
            ChunkCompression::Lz4 => {
                let mut packed = std::mem::take(&mut self.packed);
                packed.clear();
                packed.reserve(self.chunk.len() / 2 + 1024);
                let lz4_err = |e: std::io::Error| format_err(&self.out.path, format!("lz4: {e}"));
                let mut encoder = lz4::EncoderBuilder::new()
                    .level(LZ4_LEVEL)
                    .block_checksum(lz4::liblz4::BlockChecksum::NoBlockChecksum)
                    .build(packed)
                    .map_err(lz4_err)?;
                encoder.write_all(&self.chunk).map_err(lz4_err)?;
                let (packed, r) = encoder.finish();
                r.map_err(lz4_err)?;
                self.packed = packed;
            }
        }
        let data: &[u8] = match self.compression {
            ChunkCompression::None => &self.chunk,
            _ => &self.packed,
        };
        let (start_time, end_time) = self.chunk_bounds.unwrap_or((0, 0));
        let header = ChunkHeader {
            message_start_time: start_time,
            message_end_time: end_time,
            uncompressed_size: self.chunk.len() as u64,
            uncompressed_crc,
            compression: self.compression.name().to_string(),
            compressed_size: data.len() as u64,
        };
        self.scratch.clear();
        put_record(&mut self.scratch, op::CHUNK, &header)
            .map_err(|e| format_err(&self.out.path, format!("record serialization: {e}")))?;
        // The record's length covers the data that follows the header.
        let len = (self.scratch.len() - 9 + data.len()) as u64;
        self.scratch[1..9].copy_from_slice(&len.to_le_bytes());
        let chunk_start_offset = self.out.pos;
        let r = self.out.emit(&self.scratch);
        self.scratch.clear();
        r?;
        self.out.emit(data)?;
        let chunk_length = self.out.pos - chunk_start_offset;

        // Message indexes, one record per channel with messages in the chunk, by channel id.
        let index_start = self.out.pos;
        let mut message_index_offsets = BTreeMap::new();
        for (i, entries) in self.chunk_entries.iter_mut().enumerate() {
            if entries.is_empty() {
                continue;
            }
            let channel_id = i as u16 + 1;
            message_index_offsets.insert(channel_id, index_start + self.scratch.len() as u64);
            let index = MessageIndex {
                channel_id,
                records: std::mem::take(entries),
            };
            let r = put_record(&mut self.scratch, op::MESSAGE_INDEX, &index);
            // Keep the entry vector's allocation for the next chunk.
            *entries = index.records;
            entries.clear();
            r.map_err(|e| format_err(&self.out.path, format!("record serialization: {e}")))?;
        }
        let message_index_length = self.scratch.len() as u64;
        self.emit_scratch()?;

        self.chunk_indexes.push(ChunkIndex {
            message_start_time: start_time,
            message_end_time: end_time,
            chunk_start_offset,
            chunk_length,
            message_index_offsets,
            message_index_length,
            compression: header.compression,
            compressed_size: header.compressed_size,
            uncompressed_size: header.uncompressed_size,
        });
        self.chunk.clear();
        self.chunk_bounds = None;
        Ok(())
    }

    /// What the Statistics record says so far (chunks counted once written).
    pub fn statistics(&self) -> Statistics {
        let (message_start_time, message_end_time) = self.message_bounds.unwrap_or((0, 0));
        Statistics {
            message_count: self.channel_counts.iter().sum(),
            schema_count: self.schemas.len() as u16,
            channel_count: self.channels.len() as u32,
            attachment_count: self.attachment_indexes.len() as u32,
            metadata_count: self.metadata_indexes.len() as u32,
            chunk_count: self.chunk_indexes.len() as u32,
            message_start_time,
            message_end_time,
            channel_message_counts: self
                .channel_counts
                .iter()
                .enumerate()
                .filter(|(_, &n)| n > 0)
                .map(|(i, &n)| (i as u16 + 1, n))
                .collect(),
        }
    }

    /// Messages written so far.
    pub fn message_count(&self) -> u64 {
        self.channel_counts.iter().sum()
    }

    /// Close the last chunk, write Data End, the summary section, the Footer and the closing
    /// magic, and flush. Returns the stream and the file's statistics.
    pub fn finish(mut self) -> Result<(W, Statistics), SinkError> {
        self.close_chunk()?;
        let data_end = DataEnd {
            data_section_crc: self.out.crc.clone().finalize(),
        };
        put_record(&mut self.scratch, op::DATA_END, &data_end).map_err(|e| self.binrw_err(e))?;
        self.emit_scratch()?;

        let stats = self.statistics();
        let summary_start = self.out.pos;
        let path = self.out.path.clone();
        let s = &mut self.scratch;
        let ser = |e: binrw::Error| format_err(&path, format!("record serialization: {e}"));
        let mut offsets = Vec::new();
        let mut group = |s: &mut Vec<u8>, opcode: u8, from: usize| {
            if s.len() > from {
                offsets.push(SummaryOffset {
                    group_opcode: opcode,
                    group_start: summary_start + from as u64,
                    group_length: (s.len() - from) as u64,
                });
            }
        };
        let from = s.len();
        for schema in &self.schemas {
            let start = s.len();
            put_record(s, op::SCHEMA, &schema.header).map_err(ser)?;
            s.extend_from_slice(&(schema.data.len() as u32).to_le_bytes());
            s.extend_from_slice(&schema.data);
            patch_len(s, start);
        }
        group(s, op::SCHEMA, from);
        let from = s.len();
        for channel in &self.channels {
            put_record(s, op::CHANNEL, channel).map_err(ser)?;
        }
        group(s, op::CHANNEL, from);
        let from = s.len();
        put_record(s, op::STATISTICS, &stats).map_err(ser)?;
        group(s, op::STATISTICS, from);
        let from = s.len();
        for index in &self.chunk_indexes {
            put_record(s, op::CHUNK_INDEX, index).map_err(ser)?;
        }
        group(s, op::CHUNK_INDEX, from);
        let from = s.len();
        for index in &self.attachment_indexes {
            put_record(s, op::ATTACHMENT_INDEX, index).map_err(ser)?;
        }
        group(s, op::ATTACHMENT_INDEX, from);
        let from = s.len();
        for index in &self.metadata_indexes {
            put_record(s, op::METADATA_INDEX, index).map_err(ser)?;
        }
        group(s, op::METADATA_INDEX, from);
        let summary_offset_start = summary_start + s.len() as u64;
        for offset in &offsets {
            put_record(s, op::SUMMARY_OFFSET, offset).map_err(ser)?;
        }
        // Footer: the summary CRC covers the summary section up to and including the Footer's
        // summary_offset_start field.
        s.push(op::FOOTER);
        s.extend_from_slice(&20u64.to_le_bytes());
        s.extend_from_slice(&summary_start.to_le_bytes());
        s.extend_from_slice(&summary_offset_start.to_le_bytes());
        let summary_crc = crc32fast::hash(s);
        s.extend_from_slice(&summary_crc.to_le_bytes());
        s.extend_from_slice(mcap::MAGIC);
        self.emit_scratch()?;
        let out = &mut self.out;
        if let Err(e) = out.w.flush() {
            out.failed = true;
            return Err(SinkError::io(&out.path, e));
        }
        Ok((self.out.w, stats))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mcap::read::{LinearReader, Options};
    use mcap::records::{Footer, Record};
    use mcap::{MessageStream, Summary};
    use std::borrow::Cow;
    use std::io;

    const PATH: &str = "mcap/test.mcap";

    /// A sink that fails once more than `budget` bytes were written.
    struct FailAfter {
        inner: Vec<u8>,
        budget: usize,
    }
    impl Write for FailAfter {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.inner.len() + buf.len() > self.budget {
                return Err(io::Error::other("device full (test)"));
            }
            self.inner.extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    /// One message as written: channel id, sequence, log time, data.
    type Written = (u16, u32, u64, Vec<u8>);

    fn meta(name: &str, pairs: &[(&str, &str)]) -> Metadata {
        Metadata {
            name: name.into(),
            metadata: pairs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        }
    }

    fn attachment() -> mcap::Attachment<'static> {
        mcap::Attachment {
            log_time: 5,
            create_time: 6,
            name: "pipeline.toml".into(),
            media_type: "application/toml".into(),
            data: Cow::Borrowed(b"name = \"test\"\nseed = 7\n"),
        }
    }

    /// The sink's order: metadata, attachment, schemas and channels, then `n` messages over
    /// three channels (protobuf on two, raw bytes on a schemaless one).
    fn write_sample<W: Write>(
        w: W,
        opts: McapWriteOptions,
        n: u32,
    ) -> Result<(W, Statistics, Vec<Written>), SinkError> {
        let mut mw = opts.create(w, Path::new(PATH))?;
        mw.write_metadata(&meta("run", &[("seed", "7"), ("pipeline", "test")]))?;
        mw.write_metadata(&meta("empty", &[]))?;
        mw.attach(&attachment())?;
        let s1 = mw.add_schema("google.protobuf.Timestamp", "protobuf", b"fds-1")?;
        let s2 = mw.add_schema("google.protobuf.Duration", "protobuf", &[7; 3000])?;
        assert_eq!(
            mw.add_schema("google.protobuf.Timestamp", "protobuf", b"fds-1")?,
            s1
        );
        let none = BTreeMap::new();
        let labelled = BTreeMap::from([("k".to_string(), "v".to_string())]);
        let ch = [
            mw.add_channel(s1, "/time", "protobuf", &none)?,
            mw.add_channel(s2, "/span", "protobuf", &labelled)?,
            mw.add_channel(0, "/raw", "application/octet-stream", &none)?,
        ];
        let mut written = Vec::new();
        let mut seq = [0u32; 3];
        for i in 0..n {
            let c = (i % 7 % 3) as usize;
            let t = 1_000 + u64::from(i) * 10;
            let header = MessageHeader {
                channel_id: ch[c],
                sequence: seq[c],
                log_time: t,
                publish_time: t,
            };
            seq[c] += 1;
            let data = match c {
                0 => {
                    let m = prost_types::Timestamp {
                        seconds: i64::from(i),
                        nanos: i as i32 * 3,
                    };
                    mw.write_message(&header, &m)?;
                    prost::Message::encode_to_vec(&m)
                }
                1 => {
                    let m = prost_types::Duration {
                        seconds: -i64::from(i),
                        nanos: 0,
                    };
                    mw.write_message(&header, &m)?;
                    prost::Message::encode_to_vec(&m)
                }
                _ => {
                    let d: Vec<u8> = (0..(i % 50) as u8).collect();
                    mw.write_bytes(&header, &d)?;
                    d
                }
            };
            written.push((header.channel_id, header.sequence, t, data));
        }
        let (w, stats) = mw.finish()?;
        Ok((w, stats, written))
    }

    fn modes() -> Vec<ChunkCompression> {
        vec![
            ChunkCompression::None,
            ChunkCompression::Zstd { level: 1 },
            ChunkCompression::Zstd { level: -5 },
            ChunkCompression::Zstd { level: 19 },
            ChunkCompression::Lz4,
        ]
    }

    /// Every record of the file in order, with its offset (the reader checks attachment CRCs).
    fn records(bytes: &[u8]) -> Vec<(u64, u8)> {
        let mut out = Vec::new();
        let mut pos = mcap::MAGIC.len() as u64;
        for r in LinearReader::new(bytes).unwrap() {
            let r = r.unwrap();
            let len = match &r {
                Record::Footer(_) => 20,
                _ => {
                    let p = pos as usize;
                    u64::from_le_bytes(bytes[p + 1..p + 9].try_into().unwrap())
                }
            };
            out.push((pos, r.opcode()));
            pos += 9 + len;
        }
        assert_eq!(pos as usize, bytes.len() - mcap::MAGIC.len());
        out
    }

    /// Data-section and summary CRCs, checked independently of the crate's reader.
    fn check_crcs(bytes: &[u8]) -> Footer {
        let footer = mcap::read::footer(bytes).unwrap();
        let s = footer.summary_start as usize;
        assert!(s > 0, "a summary section");
        // Data End (opcode, length 4, CRC) just before the summary.
        let data_end = s - 13;
        assert_eq!(bytes[data_end], op::DATA_END);
        let saved = u32::from_le_bytes(bytes[s - 4..s].try_into().unwrap());
        assert_eq!(
            saved,
            crc32fast::hash(&bytes[..data_end]),
            "data section CRC"
        );
        let crc_end = bytes.len() - mcap::MAGIC.len() - 4;
        assert_eq!(
            footer.summary_crc,
            crc32fast::hash(&bytes[s..crc_end]),
            "summary CRC"
        );
        footer
    }

    #[test]
    fn round_trip_through_the_mcap_reader_in_every_compression_mode() {
        for mode in modes() {
            // Small chunks: several chunks, and index entries reset between them.
            let opts = McapWriteOptions::new().compression(mode).chunk_size(2048);
            let (bytes, stats, written) = write_sample(Vec::new(), opts, 1000).unwrap();

            // Every message, in order, with its channel, schema and data; chunk CRCs checked.
            let read: Vec<_> =
                MessageStream::new_with_options(&bytes, Options::ValidateChunkCrcs.into())
                    .unwrap()
                    .map(|m| m.unwrap())
                    .collect();
            assert_eq!(read.len(), written.len(), "{mode:?}");
            for (m, (c, seq, t, data)) in read.iter().zip(&written) {
                assert_eq!(
                    (m.channel.id, m.sequence, m.log_time, m.publish_time),
                    (*c, *seq, *t, *t)
                );
                assert_eq!(&m.data[..], &data[..]);
            }
            let span = read.iter().find(|m| m.channel.topic == "/span").unwrap();
            let schema = span.channel.schema.as_ref().unwrap();
            assert_eq!(schema.name, "google.protobuf.Duration");
            assert_eq!(&schema.data[..], &[7; 3000][..]);
            assert_eq!(span.channel.metadata["k"], "v");
            assert!(read
                .iter()
                .find(|m| m.channel.topic == "/raw")
                .unwrap()
                .channel
                .schema
                .is_none());

            // The summary: schemas, channels, statistics, indexes.
            let summary = Summary::read(&bytes).unwrap().expect("a summary");
            assert_eq!(summary.schemas.len(), 2);
            assert_eq!(summary.channels.len(), 3);
            let st = summary.stats.clone().unwrap();
            assert_eq!(st, stats);
            assert_eq!(st.message_count, 1000);
            assert_eq!(st.schema_count, 2);
            assert_eq!(st.channel_count, 3);
            assert_eq!(st.attachment_count, 1);
            assert_eq!(st.metadata_count, 2);
            assert_eq!(
                (st.message_start_time, st.message_end_time),
                (1_000, 10_990)
            );
            for (c, n) in &st.channel_message_counts {
                let written_on = written.iter().filter(|w| w.0 == *c).count() as u64;
                assert_eq!(*n, written_on, "channel {c}");
            }
            assert_eq!(st.channel_message_counts.values().sum::<u64>(), 1000);
            assert_eq!(st.chunk_count as usize, summary.chunk_indexes.len());
            assert!(summary.chunk_indexes.len() > 3, "{mode:?}: several chunks");

            // Chunk indexes point at chunks; message indexes at their messages.
            let mut indexed = 0;
            let mut via_chunks = 0;
            for ci in &summary.chunk_indexes {
                assert_eq!(bytes[ci.chunk_start_offset as usize], op::CHUNK);
                assert_eq!(ci.compression, mode.name());
                let end = (ci.chunk_start_offset + ci.chunk_length) as usize;
                let after = bytes[end];
                if ci.message_index_offsets.is_empty() {
                    // A chunk of schema and channel records only (the large schema fills it).
                    assert!(after == op::CHUNK, "{after}");
                    assert_eq!(summary.stream_chunk(&bytes, ci).unwrap().count(), 0);
                    continue;
                }
                assert_eq!(after, op::MESSAGE_INDEX);
                let indexes = summary.read_message_indexes(&bytes, ci).unwrap();
                let mut len = 0;
                for (channel, &offset) in &ci.message_index_offsets {
                    assert_eq!(bytes[offset as usize], op::MESSAGE_INDEX);
                    let o = offset as usize;
                    len += 9 + u64::from_le_bytes(bytes[o + 1..o + 9].try_into().unwrap());
                    let entries = indexes
                        .iter()
                        .find(|(c, _)| c.id == *channel)
                        .map(|(_, e)| e)
                        .unwrap();
                    for e in entries {
                        let m = summary.seek_message(&bytes, ci, e).unwrap();
                        assert_eq!((m.channel.id, m.log_time), (*channel, e.log_time));
                        assert!(e.log_time >= ci.message_start_time);
                        assert!(e.log_time <= ci.message_end_time);
                        indexed += 1;
                    }
                }
                assert_eq!(len, ci.message_index_length);
                via_chunks += summary.stream_chunk(&bytes, ci).unwrap().count();
            }
            assert_eq!(indexed, 1000);
            assert_eq!(via_chunks, 1000);

            // Metadata and attachment through their indexes (the attachment's CRC is checked).
            assert_eq!(summary.metadata_indexes.len(), 2);
            let m = mcap::read::metadata(&bytes, &summary.metadata_indexes[0]).unwrap();
            assert_eq!(m, meta("run", &[("seed", "7"), ("pipeline", "test")]));
            let m = mcap::read::metadata(&bytes, &summary.metadata_indexes[1]).unwrap();
            assert_eq!(m, meta("empty", &[]));
            assert_eq!(summary.attachment_indexes.len(), 1);
            let a = mcap::read::attachment(&bytes, &summary.attachment_indexes[0]).unwrap();
            assert_eq!(a, attachment());

            // Layout: header, metadata and attachment, chunks with their message indexes, data
            // end, then the summary groups named by the summary offsets, footer.
            let recs = records(&bytes);
            let ops: Vec<u8> = recs.iter().map(|r| r.1).collect();
            assert_eq!(
                &ops[..4],
                &[op::HEADER, op::METADATA, op::METADATA, op::ATTACHMENT]
            );
            assert_eq!(ops[4], op::CHUNK);
            let footer = check_crcs(&bytes);
            let summary_ops: Vec<u8> = recs
                .iter()
                .filter(|r| r.0 >= footer.summary_start && r.0 < footer.summary_offset_start)
                .map(|r| r.1)
                .collect();
            let mut groups = summary_ops.clone();
            groups.dedup();
            assert_eq!(
                groups,
                [
                    op::SCHEMA,
                    op::CHANNEL,
                    op::STATISTICS,
                    op::CHUNK_INDEX,
                    op::ATTACHMENT_INDEX,
                    op::METADATA_INDEX
                ]
            );
            let mut offsets = Vec::new();
            for r in LinearReader::sans_magic(
                &bytes[footer.summary_offset_start as usize..bytes.len() - 8],
            ) {
                match r.unwrap() {
                    Record::SummaryOffset(o) => offsets.push(o),
                    Record::Footer(f) => assert_eq!(f, footer),
                    other => panic!("{other:?} among the summary offsets"),
                }
            }
            assert_eq!(
                offsets.iter().map(|o| o.group_opcode).collect::<Vec<_>>(),
                groups
            );
            for o in &offsets {
                let inside: Vec<u8> = recs
                    .iter()
                    .filter(|r| r.0 >= o.group_start && r.0 < o.group_start + o.group_length)
                    .map(|r| r.1)
                    .collect();
                assert!(!inside.is_empty());
                assert!(inside.iter().all(|&op| op == o.group_opcode), "{o:?}");
                let n = summary_ops
                    .iter()
                    .filter(|&&op| op == o.group_opcode)
                    .count();
                assert_eq!(inside.len(), n);
            }
        }
    }

    /// Uncompressed, the file is byte for byte the one `mcap::Writer` writes for the same calls
    /// with the options the sink used with it.
    #[test]
    fn uncompressed_files_equal_the_mcap_crate_writers() {
        let ours = write_sample(
            Vec::new(),
            McapWriteOptions::new()
                .compression(ChunkCompression::None)
                .chunk_size(4096),
            700,
        )
        .unwrap()
        .0;
        let mut crate_writer = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(Some(4096))
            .emit_statistics(true)
            .emit_message_indexes(true)
            .emit_chunk_indexes(true)
            .emit_summary_offsets(true)
            .create(Cursor::new(Vec::new()))
            .unwrap();
        let w = &mut crate_writer;
        w.write_metadata(&meta("run", &[("seed", "7"), ("pipeline", "test")]))
            .unwrap();
        w.write_metadata(&meta("empty", &[])).unwrap();
        w.attach(&attachment()).unwrap();
        let s1 = w
            .add_schema("google.protobuf.Timestamp", "protobuf", b"fds-1")
            .unwrap();
        let s2 = w
            .add_schema("google.protobuf.Duration", "protobuf", &[7; 3000])
            .unwrap();
        let none = BTreeMap::new();
        let labelled = BTreeMap::from([("k".to_string(), "v".to_string())]);
        w.add_channel(s1, "/time", "protobuf", &none).unwrap();
        w.add_channel(s2, "/span", "protobuf", &labelled).unwrap();
        w.add_channel(0, "/raw", "application/octet-stream", &none)
            .unwrap();
        let messages: Vec<_> = MessageStream::new(&ours)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(messages.len(), 700);
        for m in &messages {
            let header = MessageHeader {
                channel_id: m.channel.id,
                sequence: m.sequence,
                log_time: m.log_time,
                publish_time: m.publish_time,
            };
            w.write_to_known_channel(&header, &m.data).unwrap();
        }
        w.finish().unwrap();
        let theirs = crate_writer.into_inner().into_inner();
        assert_eq!(ours.len(), theirs.len());
        assert!(ours == theirs, "the files differ");
    }

    #[test]
    fn files_without_messages_are_valid() {
        for mode in modes() {
            // Nothing at all.
            let w = McapWriteOptions::new()
                .compression(mode)
                .create(Vec::new(), Path::new(PATH))
                .unwrap();
            let (bytes, stats) = w.finish().unwrap();
            assert_eq!(MessageStream::new(&bytes).unwrap().count(), 0);
            let summary = Summary::read(&bytes).unwrap().unwrap();
            assert_eq!(summary.stats.unwrap(), stats);
            assert_eq!(stats, Statistics::default());
            assert!(summary.chunk_indexes.is_empty());
            check_crcs(&bytes);
            let ops: Vec<u8> = records(&bytes).iter().map(|r| r.1).collect();
            assert_eq!(
                ops,
                [
                    op::HEADER,
                    op::DATA_END,
                    op::STATISTICS,
                    op::SUMMARY_OFFSET,
                    op::FOOTER
                ]
            );

            // Schemas and channels but no messages: one chunk holding them.
            let (bytes, stats, _) =
                write_sample(Vec::new(), McapWriteOptions::new().compression(mode), 0).unwrap();
            assert_eq!(MessageStream::new(&bytes).unwrap().count(), 0);
            let summary = Summary::read(&bytes).unwrap().unwrap();
            assert_eq!(summary.channels.len(), 3);
            assert_eq!(summary.chunk_indexes.len(), 1);
            assert!(summary.chunk_indexes[0].message_index_offsets.is_empty());
            assert_eq!((stats.message_count, stats.chunk_count), (0, 1));
            check_crcs(&bytes);
        }
    }

    #[test]
    fn io_errors_at_every_stage_name_the_path_and_stop_the_writer() {
        for mode in [ChunkCompression::Zstd { level: 1 }, ChunkCompression::None] {
            let opts = McapWriteOptions::new().compression(mode).chunk_size(2048);
            let full = write_sample(Vec::new(), opts.clone(), 300).unwrap().0.len();
            // Every budget short of the whole file: the magic, header, metadata, attachment,
            // every chunk and its indexes, data end, summary, footer.
            let mut budgets: Vec<usize> = (0..full).step_by(97).collect();
            budgets.extend(full - 40..full);
            for budget in budgets {
                let w = FailAfter {
                    inner: Vec::new(),
                    budget,
                };
                match write_sample(w, opts.clone(), 300) {
                    Err(SinkError::Io { path, source }) => {
                        assert_eq!(path, Path::new(PATH), "budget {budget}");
                        assert!(source.to_string().contains("device full"), "{source}");
                    }
                    Err(other) => panic!("budget {budget}: unexpected error {other}"),
                    Ok(_) => panic!("budget {budget}: a failing writer reported success"),
                }
            }
        }
        // After a failure every call fails, without writing.
        let w = FailAfter {
            inner: Vec::new(),
            budget: 100,
        };
        let mut mw = McapWriteOptions::new().create(w, Path::new(PATH)).unwrap();
        let big = meta("big", &[("x", &"y".repeat(200))]);
        assert!(matches!(mw.write_metadata(&big), Err(SinkError::Io { .. })));
        assert!(matches!(
            mw.write_metadata(&meta("small", &[])),
            Err(SinkError::Format { .. })
        ));
        assert!(mw.add_schema("a", "protobuf", b"").is_err());
        assert!(mw.finish().is_err());
    }

    #[test]
    fn unknown_ids_are_format_errors() {
        let mut mw = McapWriteOptions::new()
            .create(Vec::new(), Path::new(PATH))
            .unwrap();
        let e = mw
            .add_channel(3, "/x", "protobuf", &BTreeMap::new())
            .unwrap_err();
        assert!(e.to_string().contains("unknown schema id 3"), "{e}");
        let header = MessageHeader {
            channel_id: 1,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        };
        let e = mw.write_bytes(&header, b"x").unwrap_err();
        assert!(matches!(e, SinkError::Format { .. }), "{e}");
        assert!(e.to_string().contains(PATH), "{e}");
        // The writer is still usable after a refused call.
        let c = mw.add_channel(0, "/x", "json", &BTreeMap::new()).unwrap();
        assert_eq!(c, 1);
        mw.write_bytes(&header, b"{}").unwrap();
        let (bytes, stats) = mw.finish().unwrap();
        assert_eq!(stats.message_count, 1);
        assert_eq!(MessageStream::new(&bytes).unwrap().count(), 1);
    }

    #[test]
    fn options_have_the_documented_defaults() {
        let o = McapWriteOptions::new();
        assert_eq!(o.compression, ChunkCompression::Zstd { level: -5 });
        assert_eq!(o.chunk_size_bytes, 4 * 1024 * 1024);
        assert_eq!(o.profile, "");
        assert_eq!(o.library, mcap::LIBRARY_IDENTIFIER);
    }
}
