//! Closing a chunk: its records compressed in one call (zstd's bulk API or an lz4 frame), the
//! Chunk record, and the chunk's Message Index records, indexed for the summary.

use std::collections::BTreeMap;
use std::io::Write;

use mcap::records::{op, ChunkHeader, ChunkIndex, MessageIndex};

use super::records::{format_err, put_record};
use super::{ChunkCompression, McapWriter};
use crate::sinks::SinkError;

/// lz4 frame compression level (0 = lz4's fast default, as the `mcap` crate uses).
const LZ4_LEVEL: u32 = 0;

impl<W: Write> McapWriter<W> {
    pub(super) fn close_chunk_if_full(&mut self) -> Result<(), SinkError> {
        // Closed once larger than the target, as `mcap::Writer` does (it checks before the next
        // message; closing now gives the same bytes and lets the buffer be reused at once).
        if self.chunk.len() > self.chunk_size {
            self.close_chunk()
        } else {
            Ok(())
        }
    }

    /// Compress and write the open chunk, then its message indexes.
    pub(super) fn close_chunk(&mut self) -> Result<(), SinkError> {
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
}
