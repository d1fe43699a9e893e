// Open an rfnoc log with the TypeScript MCAP reader (an independent implementation).
import { McapIndexedReader } from "@mcap/core";
import { decompress } from "fzstd";
import { open } from "node:fs/promises";

const fh = await open(process.argv[2], "r");
const size = BigInt((await fh.stat()).size);
const readable = {
  size: async () => size,
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    await fh.read(buf, 0, Number(length), Number(offset));
    return buf;
  },
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) },
});
const counts = {};
let last = -1n, ordered = true;
for await (const m of reader.readMessages({ validateCrcs: true })) {
  const topic = reader.channelsById.get(m.channelId).topic;
  const body = JSON.parse(new TextDecoder().decode(m.data));
  // analysis topics carry t in seconds; Foxglove ones a {sec, nsec} timestamp (or one per transform)
  const stamp = body.timestamp ?? body.transforms?.[0]?.timestamp;
  const ns = body.t !== undefined ? BigInt(Math.round(body.t * 1e9)) : stamp ? BigInt(stamp.sec) * 1000000000n + BigInt(stamp.nsec) : m.logTime;
  if (ns !== m.logTime) throw new Error(`bad time on ${topic}`);
  if (m.logTime < last) ordered = false;
  last = m.logTime;
  counts[topic] = (counts[topic] ?? 0) + 1;
}
const meta = [];
for await (const md of reader.readMetadata()) meta.push(md.name);
const att = [];
for await (const a of reader.readAttachments()) att.push(a.name);
console.log(JSON.stringify({ counts, ordered, metadata: meta.sort(), attachments: att, library: reader.header.library }));
