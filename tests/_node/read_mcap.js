// Independent reader for the bench's MCAP files: the TypeScript @mcap/core readers under node.
// Prints one JSON object: what the indexed reader (summary, chunk and message indexes) and the
// stream reader (every record front to back, CRCs checked) see.
"use strict";
const fs = require("node:fs/promises");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const { FileHandleReadable } = require("@mcap/nodejs");
const { loadDecompressHandlers } = require("@mcap/support");

const big = (v) => (typeof v === "bigint" ? Number(v) : v);
const text = new TextDecoder();

async function main() {
  const path = process.argv[2];
  const decompressHandlers = await loadDecompressHandlers();
  const handle = await fs.open(path, "r");
  const reader = await McapIndexedReader.Initialize({
    readable: new FileHandleReadable(handle),
    decompressHandlers,
  });
  const channels = [...reader.channelsById.values()].map((c) => ({
    id: c.id, topic: c.topic, messageEncoding: c.messageEncoding, schemaId: c.schemaId,
    metadata: Object.fromEntries(c.metadata),
  }));
  const schemas = [...reader.schemasById.values()].map((s) => ({
    id: s.id, name: s.name, encoding: s.encoding,
    // JSON schemas decoded; other encodings (protobuf descriptors) by size only
    data: s.encoding === "jsonschema" ? JSON.parse(text.decode(s.data)) : { bytes: s.data.length },
  }));
  const counts = {};
  const first = {};
  const last = {};
  let previous = -1n;
  let ordered = true;
  for await (const msg of reader.readMessages()) {
    const channel = reader.channelsById.get(msg.channelId);
    const topic = channel.topic;
    counts[topic] = (counts[topic] ?? 0) + 1;
    const decoded = channel.messageEncoding === "json" ? JSON.parse(text.decode(msg.data))
      : { bytes: msg.data.length };
    if (!(topic in first)) first[topic] = { logTime: big(msg.logTime), message: decoded };
    last[topic] = { logTime: big(msg.logTime), message: decoded };
    if (msg.logTime < previous) ordered = false;
    previous = msg.logTime;
  }
  const metadata = [];
  for await (const m of reader.readMetadata()) metadata.push({ name: m.name, metadata: Object.fromEntries(m.metadata) });
  const attachments = [];
  for await (const a of reader.readAttachments()) attachments.push({ name: a.name, mediaType: a.mediaType, size: a.data.length });
  const stats = reader.statistics;
  await handle.close();

  const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  stream.append(await fs.readFile(path));
  const streamCounts = {};
  const kinds = {};
  for (let rec; (rec = stream.nextRecord()); ) {
    kinds[rec.type] = (kinds[rec.type] ?? 0) + 1;
    if (rec.type === "Message") streamCounts[rec.channelId] = (streamCounts[rec.channelId] ?? 0) + 1;
  }
  console.log(JSON.stringify({
    channels, schemas, counts, first, last, ordered, metadata, attachments,
    statistics: {
      messageCount: big(stats.messageCount), chunkCount: stats.chunkCount,
      channelMessageCounts: Object.fromEntries([...stats.channelMessageCounts].map(([k, v]) => [k, big(v)])),
    },
    stream: { done: stream.done(), counts: streamCounts, kinds },
  }));
}

main().catch((err) => { console.error(String(err && err.stack || err)); process.exit(1); });
