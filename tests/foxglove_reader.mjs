// Reads an MCAP file the way Foxglove does (its own libraries: @mcap/core's stream reader
// with @mcap/support's decompression, @foxglove/rosmsg's ros2msg schema parser and
// @foxglove/rosmsg2-serialization's CDR reader) and prints one JSON line per message:
// {"topic", "schema", "encoding", "log_time", "message"}; a first line describes the
// header and channels. Usage: node foxglove_reader.mjs FILE
import { readFileSync } from "node:fs";
import { McapStreamReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

const replacer = (_key, value) =>
  typeof value === "bigint" ? value.toString() : ArrayBuffer.isView(value) ? Array.from(value) : value;
const out = (value) => process.stdout.write(JSON.stringify(value, replacer) + "\n");

const reader = new McapStreamReader({ decompressHandlers: await loadDecompressHandlers() });
reader.append(new Uint8Array(readFileSync(process.argv[2])));
const schemas = new Map(), channels = new Map(), readers = new Map();
let header = null;
for (let record; (record = reader.nextRecord()) !== undefined; ) {
  if (record.type === "Header") header = record;
  else if (record.type === "Schema") schemas.set(record.id, record);
  else if (record.type === "Channel") {
    channels.set(record.id, record);
    const schema = schemas.get(record.schemaId);
    if (schema.encoding !== "ros2msg" || record.messageEncoding !== "cdr")
      throw new Error(`${record.topic}: ${schema.encoding}/${record.messageEncoding}`);
    const definitions = parse(new TextDecoder().decode(schema.data), { ros2: true });
    readers.set(record.id, new MessageReader(definitions));
    out({ channel: record.topic, schema: schema.name, metadata: Object.fromEntries(record.metadata),
          profile: header && header.profile });
  } else if (record.type === "Message") {
    const channel = channels.get(record.channelId);
    out({ topic: channel.topic, schema: schemas.get(channel.schemaId).name,
          log_time: record.logTime, message: readers.get(record.channelId).readMessage(record.data) });
  }
}
if (!reader.done()) throw new Error("the file ends in the middle of a record");
