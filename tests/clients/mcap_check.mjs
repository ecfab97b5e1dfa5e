// Decodes every message of wavestrike MCAP files with Foxglove's own reader library
// (@mcap/core, indexed reader, CRCs validated) and protobufjs built from each schema's embedded
// FileDescriptorSet, as Foxglove's protobuf decoding does. Checks counts against the summary
// statistics, log-time order per channel, in-message timestamps = log times, unit quaternions.
// Exits non-zero on the first violation; on success prints JSON (counts and crossings).
//
// usage: node mcap_check.mjs FILE.mcap...

import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import protobuf from "protobufjs";
import "protobufjs/ext/descriptor/index.js";
import { decompress as zstdDecompress } from "fzstd";

const NS = 1_000_000_000n;

function fail(msg) {
  throw new Error(msg);
}

function toBigInt(v) {
  if (v === undefined || v === null) return 0n;
  if (typeof v === "bigint") return v;
  if (typeof v === "number") return BigInt(v);
  // protobufjs Long
  return BigInt(v.toString());
}

function tsNs(ts, what) {
  if (!ts) fail(`${what}: no timestamp`);
  // google.protobuf.Timestamp {seconds, nanos} or foxglove.Timestamp {sec, nsec}
  const s = ts.seconds !== undefined ? ts.seconds : ts.sec;
  const n = ts.nanos !== undefined ? ts.nanos : ts.nsec;
  return toBigInt(s) * NS + toBigInt(n);
}

function unit(w, x, y, z, what) {
  const n = Math.sqrt((w ?? 0) ** 2 + (x ?? 0) ** 2 + (y ?? 0) ** 2 + (z ?? 0) ** 2);
  if (Math.abs(n - 1) > 1e-9) fail(`${what}: quaternion norm ${n}`);
}

async function checkFile(path) {
  const handle = await open(path, "r");
  const size = BigInt((await handle.stat()).size);
  const readable = {
    size: async () => size,
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      const { bytesRead } = await handle.read(buf, 0, Number(length), Number(offset));
      if (bytesRead !== Number(length)) fail(`${path}: short read at ${offset}`);
      return buf;
    },
  };
  const reader = await McapIndexedReader.Initialize({
    readable,
    decompressHandlers: {
      zstd: (buf, decompressedSize) => {
        const out = zstdDecompress(buf, new Uint8Array(Number(decompressedSize)));
        if (BigInt(out.length) !== decompressedSize) fail(`${path}: zstd size mismatch`);
        return out;
      },
    },
  });
  if (!reader.statistics) fail(`${path}: no statistics in the summary`);
  const types = new Map();
  for (const [id, ch] of reader.channelsById) {
    if (ch.messageEncoding !== "protobuf") fail(`${path}: ${ch.topic} encoding ${ch.messageEncoding}`);
    const schema = reader.schemasById.get(ch.schemaId);
    if (!schema || schema.encoding !== "protobuf") fail(`${path}: ${ch.topic} schema not protobuf`);
    const root = protobuf.Root.fromDescriptor(schema.data);
    types.set(id, { topic: ch.topic, type: root.lookupType(schema.name) });
  }
  const counts = new Map();
  const last = new Map();
  const crossings = [];
  for await (const msg of reader.readMessages({ validateCrcs: true })) {
    const { topic, type } = types.get(msg.channelId);
    const m = type.toObject(type.decode(msg.data), { longs: String, defaults: true });
    counts.set(topic, (counts.get(topic) ?? 0) + 1);
    const prev = last.get(topic);
    if (prev !== undefined && msg.logTime < prev) fail(`${path}: ${topic} log time decreases`);
    last.set(topic, msg.logTime);
    if (msg.publishTime !== msg.logTime) fail(`${path}: ${topic} publish time != log time`);
    if (topic === "/scene") {
      if (m.entities.length === 0) fail(`${path}: empty scene update`);
      for (const e of m.entities) {
        if (tsNs(e.timestamp, `${topic} ${e.id}`) !== msg.logTime) fail(`${path}: ${topic} ${e.id} timestamp != log time`);
        for (const p of [...e.cubes, ...e.cylinders, ...e.lines, ...e.texts]) {
          const o = p.pose.orientation;
          unit(o.w, o.x, o.y, o.z, `${path}: ${topic} ${e.id}`);
        }
      }
      continue;
    }
    if (tsNs(m.timestamp, topic) !== msg.logTime) fail(`${path}: ${topic} timestamp != log time ${msg.logTime}`);
    if (topic === "/tf") unit(m.rotation.w, m.rotation.x, m.rotation.y, m.rotation.z, `${path}: /tf`);
    if (topic === "/body_state" || topic === "/crossings") unit(m.qw, m.qx, m.qy, m.qz, `${path}: ${topic}`);
    if (topic === "/crossings") {
      crossings.push({ case: m.caseName, member: m.member, depth_index: m.depthIndex, r_m: m.rM, t_s: m.tS });
    }
  }
  let total = 0n;
  for (const [id, n] of reader.statistics.channelMessageCounts) {
    const topic = reader.channelsById.get(id).topic;
    if (BigInt(counts.get(topic) ?? 0) !== n) fail(`${path}: ${topic} decoded ${counts.get(topic)}, statistics ${n}`);
    total += n;
  }
  if (total !== reader.statistics.messageCount) fail(`${path}: statistics message count mismatch`);
  await handle.close();
  return { file: path, messages: Number(total), messages_per_topic: Object.fromEntries(counts), crossings };
}

const files = process.argv.slice(2);
if (files.length === 0) fail("usage: node mcap_check.mjs FILE.mcap...");
const out = [];
for (const f of files) out.push(await checkFile(f));
process.stdout.write(JSON.stringify({ files: out }));
