// Reads a recording with @mcap/core and validates every picture message: those of Foxglove's
// well-known schemas against @foxglove/schemas' JSON schemas (the package's, not the copy in the
// file, which must equal it), this project's against the schema the file carries. Prints one JSON
// summary line; exits 0 when every picture message validated, 1 otherwise.
//   node validate_mcap.mjs FILE
import { readFileSync } from "node:fs";
import { isDeepStrictEqual } from "node:util";
import { McapStreamReader } from "@mcap/core";
import * as foxgloveSchemas from "@foxglove/schemas/jsonschema.js";
import Ajv2020 from "ajv/dist/2020.js";
import { decompress } from "fzstd";

const [file] = process.argv.slice(2);
const ajv = new Ajv2020({ strict: true, allowUnionTypes: true, allErrors: true });
const decoder = new TextDecoder();
const reader = new McapStreamReader({
  decompressHandlers: { zstd: (buffer, size) => decompress(buffer, new Uint8Array(Number(size))) },
  validateCrcs: true,
});
reader.append(readFileSync(file));

const schemas = new Map(); // schema id -> { name, encoding, value }
const channels = new Map(); // channel id -> { topic, messageEncoding, schemaId, validate, source }
const topics = {};
const errors = [];
let records = 0;
let messagesTotal = 0;

function validatorFor(channel) {
  const schema = schemas.get(channel.schemaId);
  if (!schema || schema.encoding !== "jsonschema") return null;
  if (schema.name.startsWith("foxglove.")) {
    const published = foxgloveSchemas[schema.name.slice("foxglove.".length)];
    if (!published) {
      errors.push(`${channel.topic}: @foxglove/schemas has no ${schema.name}`);
      return null;
    }
    return { validate: ajv.compile(published), source: "@foxglove/schemas",
             sameAsPublished: isDeepStrictEqual(published, schema.value) };
  }
  return { validate: ajv.compile(schema.value), source: "recording", sameAsPublished: null };
}

for (let record; (record = reader.nextRecord()); ) {
  records += 1;
  if (record.type === "Schema") {
    if (schemas.has(record.id)) continue;
    let value = null;
    if (record.encoding === "jsonschema") value = JSON.parse(decoder.decode(record.data));
    schemas.set(record.id, { name: record.name, encoding: record.encoding, value });
  } else if (record.type === "Channel") {
    if (channels.has(record.id)) continue; // the summary repeats the channels
    const entry = { topic: record.topic, messageEncoding: record.messageEncoding, schemaId: record.schemaId };
    if (record.topic.includes("/viz/") && record.messageEncoding === "json") {
      Object.assign(entry, validatorFor(record) ?? {});
      topics[record.topic] = { schemaName: schemas.get(record.schemaId)?.name ?? "", source: entry.source,
                               sameAsPublished: entry.sameAsPublished, messages: 0, valid: 0, invalid: 0 };
    }
    channels.set(record.id, entry);
  } else if (record.type === "Message") {
    messagesTotal += 1;
    const channel = channels.get(record.channelId);
    if (!channel || !(channel.topic in topics)) continue;
    const entry = topics[channel.topic];
    entry.messages += 1;
    let ok = false;
    try {
      ok = channel.validate?.(JSON.parse(decoder.decode(record.data))) ?? false;
    } catch (err) {
      errors.push(`${channel.topic}: not JSON: ${err}`);
    }
    if (ok) entry.valid += 1;
    else {
      entry.invalid += 1;
      if (channel.validate?.errors) errors.push(`${channel.topic}: ${ajv.errorsText(channel.validate.errors)}`);
    }
  }
}
const pictures = Object.values(topics);
const allValid = pictures.length > 0 && pictures.every((t) => t.invalid === 0 && t.messages > 0)
  && pictures.every((t) => t.sameAsPublished !== false);
console.log(JSON.stringify({ file, complete: reader.done(), records, messages: messagesTotal, topics,
                             errors: errors.slice(0, 20) }));
process.exit(allValid ? 0 : 1);
