// Manual interop check, not run by CI: read a drfctl MCAP file with the TypeScript reader.
// cd tests/interop && npm install @mcap/core fzstd && node read_with_mcap_core.mjs FILE.mcap
// Read a drfctl MCAP file with the TypeScript reader (@mcap/core), decompressing zstd chunks
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { decompress } from "fzstd";
import { open } from "node:fs/promises";
import { readFileSync } from "node:fs";

const path = process.argv[2];
const handle = await open(path, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    await handle.read(buf, 0, Number(length), Number(offset));
    return buf;
  },
};
const decompressHandlers = { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) };
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
const counts = {};
let first = {};
for await (const msg of reader.readMessages()) {
  const ch = reader.channelsById.get(msg.channelId);
  counts[ch.topic] = (counts[ch.topic] ?? 0) + 1;
  if (!(ch.topic in first)) first[ch.topic] = JSON.parse(new TextDecoder().decode(msg.data));
}
const schemas = [...reader.channelsById.values()].map((c) => `${c.topic}:${reader.schemasById.get(c.schemaId).name}/${reader.schemasById.get(c.schemaId).encoding}/${c.messageEncoding}`);
console.log(JSON.stringify({ profile: reader.header.profile, schemas, counts, metadata: [...reader.metadataIndexes].map((m) => m.name), attachments: [...reader.attachmentIndexes].map((a) => a.name) }));
console.log("first /drf/cycle or /rp1/setpoint keys:", Object.keys(first["/drf/cycle"] ?? first["/rp1/setpoint"]).join(","));
