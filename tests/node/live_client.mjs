// Connects to a running live view with @foxglove/ws-protocol's client, subscribes to the topics
// named on the command line and decodes each message with the schema the server advertised for
// its channel (JSON Schema, checked with ajv). Prints one JSON summary line; exits 0 when every
// topic got at least MIN valid messages, 1 otherwise.
//   node live_client.mjs PORT TIMEOUT_SECONDS MIN TOPIC...
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
import Ajv2020 from "ajv/dist/2020.js";

const [port, timeoutSeconds, minMessages, ...topics] = process.argv.slice(2);
const want = new Set(topics);
const need = Number(minMessages);
const ajv = new Ajv2020({ strict: true, allowUnionTypes: true, allErrors: true });
const decoder = new TextDecoder();
const channels = new Map(); // channel id -> advertised channel
const bySubscription = new Map(); // subscription id -> { channel, validate }
const received = {};
const errors = [];

// foxglove-sdk's server speaks the protocol under its new name; the client leaves the choice to
// the socket (ws-protocol >= 0.7.5), so offer both names.
const ws = new WebSocket(`ws://127.0.0.1:${port}`, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
let serverName = null;

function done() {
  return [...want].every((t) => (received[t]?.valid ?? 0) >= need);
}

function finish(code) {
  const summary = {
    server: serverName,
    subprotocol: ws.protocol,
    channels: [...channels.values()].map((c) => ({
      topic: c.topic, encoding: c.encoding, schemaName: c.schemaName, schemaEncoding: c.schemaEncoding,
    })),
    received,
    errors: errors.slice(0, 20),
  };
  console.log(JSON.stringify(summary));
  client.close();
  process.exit(code);
}

client.on("serverInfo", (info) => { serverName = info.name; });
client.on("error", (err) => { errors.push(String(err)); });
client.on("advertise", (advertised) => {
  for (const channel of advertised) {
    channels.set(channel.id, channel);
    if (!want.has(channel.topic)) continue;
    if (channel.encoding !== "json" || channel.schemaEncoding !== "jsonschema") {
      errors.push(`${channel.topic}: encoding ${channel.encoding}, schema encoding ${channel.schemaEncoding}`);
      continue;
    }
    const validate = ajv.compile(JSON.parse(channel.schema));
    bySubscription.set(client.subscribe(channel.id), { channel, validate });
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const sub = bySubscription.get(subscriptionId);
  if (!sub) return;
  const topic = sub.channel.topic;
  const entry = (received[topic] ??= { schemaName: sub.channel.schemaName, messages: 0, valid: 0, invalid: 0,
                                        first: null, last: null, per_second: 0, bytes: 0 });
  const now = Date.now() / 1000;
  entry.messages += 1;
  entry.bytes += data.byteLength;
  entry.first ??= now;
  entry.last = now;
  if (entry.last > entry.first) entry.per_second = (entry.messages - 1) / (entry.last - entry.first);
  let value;
  try {
    value = JSON.parse(decoder.decode(new Uint8Array(data.buffer, data.byteOffset, data.byteLength)));
  } catch (err) {
    entry.invalid += 1;
    errors.push(`${topic}: not JSON: ${err}`);
    return;
  }
  if (sub.validate(value)) entry.valid += 1;
  else {
    entry.invalid += 1;
    errors.push(`${topic}: ${ajv.errorsText(sub.validate.errors)}`);
  }
  if (typeof timestamp !== "bigint" || timestamp <= 0n) errors.push(`${topic}: log time ${timestamp}`);
  if (done()) finish(0);
});
client.on("close", () => finish(done() ? 0 : 1));
setTimeout(() => finish(done() ? 0 : 1), Number(timeoutSeconds) * 1000);
