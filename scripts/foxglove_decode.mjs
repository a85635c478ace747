// Read a bag of this graph with Foxglove's own TypeScript libraries, as the Foxglove app does:
// @mcap/core (indexed MCAP reader), @foxglove/rosmsg (ros2msg schemas) and
// @foxglove/rosmsg2-serialization (CDR).  Decodes every message of every channel and prints
// the counts, a /tf sample and the URDF's robot name.
//
//   npm install @mcap/core@2.2.2 @foxglove/rosmsg@5.0.5 @foxglove/rosmsg2-serialization@3.1.0
//   node scripts/foxglove_decode.mjs bags/<run>/<run>_0.mcap
//
// Chunks must be uncompressed (the recorder's default, compression none).
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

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
const reader = await McapIndexedReader.Initialize({ readable });
const readers = new Map();
for (const [id, ch] of reader.channelsById) {
  const schema = reader.schemasById.get(ch.schemaId);
  if (schema.encoding !== "ros2msg" || ch.messageEncoding !== "cdr") {
    throw new Error(`${ch.topic}: ${schema.encoding}/${ch.messageEncoding}, not ros2msg/cdr`);
  }
  const defs = parse(new TextDecoder().decode(schema.data), { ros2: true });
  readers.set(id, { topic: ch.topic, type: schema.name, reader: new MessageReader(defs) });
}
const counts = new Map();
let tf = null;
let urdf = null;
for await (const msg of reader.readMessages()) {
  const r = readers.get(msg.channelId);
  const decoded = r.reader.readMessage(msg.data);
  counts.set(r.topic, (counts.get(r.topic) ?? 0) + 1);
  if (r.topic === "/tf" && tf === null) tf = decoded;
  if (r.topic === "/robot_description") urdf = decoded.data;
}
for (const [topic, n] of [...counts].sort()) {
  const type = [...readers.values()].find((r) => r.topic === topic).type;
  console.log(`${topic.padEnd(32)} ${type.padEnd(40)} ${n}`);
}
if (tf) {
  const t = tf.transforms[0];
  console.log(
    `/tf first: ${t.header.frame_id} -> ${t.child_frame_id} at ${t.header.stamp.sec}.` +
      `${String(t.header.stamp.nanosec).padStart(9, "0")} s, translation ` +
      `[${t.transform.translation.x}, ${t.transform.translation.y}, ${t.transform.translation.z}]`,
  );
}
if (urdf) console.log(`/robot_description: ${urdf.match(/<robot name="([^"]+)"/)?.[1]}, ${urdf.length} chars`);
await handle.close();
