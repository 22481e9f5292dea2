// Interop check of a drfctl run log with the TypeScript tools Foxglove is built on:
// @mcap/core reads it, every foxglove.* message validates (ajv) against @foxglove/schemas'
// JSON schemas, and the log times are on the run's date.
// cd tests/interop && npm install @mcap/core fzstd @foxglove/schemas ajv
// node check_foxglove.mjs RUN_LOG.mcap   (tests/test_interop.py runs it when node_modules is here)
import { McapIndexedReader } from "@mcap/core";
import { decompress } from "fzstd";
import { open } from "node:fs/promises";
import Ajv from "ajv";
import { createRequire } from "node:module";

const schemas = createRequire(import.meta.url)("@foxglove/schemas/jsonschema");

const handle = await open(process.argv[2], "r");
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
const ajv = new Ajv({ strict: false });
const validators = {};
const counts = {};
const invalid = {};
let first = null;
let last = null;
for await (const msg of reader.readMessages()) {
  const ch = reader.channelsById.get(msg.channelId);
  const name = reader.schemasById.get(ch.schemaId).name;
  counts[ch.topic] = (counts[ch.topic] ?? 0) + 1;
  first = first ?? msg.logTime;
  last = msg.logTime;
  if (name.startsWith("foxglove.")) {
    const key = name.slice("foxglove.".length);
    validators[key] = validators[key] ?? ajv.compile(schemas[key]);
    if (!validators[key](JSON.parse(new TextDecoder().decode(msg.data)))) {
      invalid[ch.topic] = ajv.errorsText(validators[key].errors);
    }
  }
}
const iso = (ns) => new Date(Number(ns / 1000000n)).toISOString();
console.log(JSON.stringify({ counts, invalid, first: iso(first), last: iso(last) }));
await handle.close();
