// A live viewer built on the reference client of the Foxglove WebSocket
// protocol (@foxglove/ws-protocol, which offers `foxglove.websocket.v1`),
// decoding ROS 2 messages with Foxglove's own CDR reader: an independent
// check of what `exobench drive --foxglove` serves.
//
// usage: node client.mjs URL SECONDS
// Subscribes to every channel advertised, decodes each message with the
// schema advertised, and prints one JSON summary on stdout: the negotiated
// subprotocol, the server info, and per topic the count, the first and last
// log times (ns) and the last message decoded.
import wsProtocol from "@foxglove/ws-protocol";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

const [url, seconds] = process.argv.slice(2);
const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const out = { subprotocol: null, serverInfo: null, errors: [], status: [], topics: {} };
const bySub = new Map();

client.on("open", () => { out.subprotocol = ws.protocol; });
client.on("serverInfo", (info) => { out.serverInfo = info; });
client.on("status", (s) => { out.status.push(s); });
client.on("error", (e) => { out.errors.push(String(e?.message ?? e)); });
client.on("advertise", (channels) => {
  for (const c of channels) {
    let decode;
    if (c.encoding === "cdr" && c.schemaEncoding === "ros2msg") {
      const reader = new MessageReader(parse(c.schema, { ros2: true }));
      decode = (d) => reader.readMessage(new Uint8Array(d.buffer, d.byteOffset, d.byteLength));
    } else if (c.encoding === "json") {
      const text = new TextDecoder();
      decode = (d) => JSON.parse(text.decode(d));
    } else {
      out.errors.push(`unknown encoding ${c.encoding} on ${c.topic}`);
      continue;
    }
    out.topics[c.topic] = {
      encoding: c.encoding, schemaName: c.schemaName, count: 0,
      firstNs: null, lastNs: null, last: null,
    };
    bySub.set(client.subscribe(c.id), { topic: c.topic, decode });
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const s = bySub.get(subscriptionId);
  if (!s) { out.errors.push(`message for unknown subscription ${subscriptionId}`); return; }
  const t = out.topics[s.topic];
  try {
    t.last = s.decode(data);
  } catch (e) {
    out.errors.push(`${s.topic}: ${e.message}`);
    return;
  }
  t.count += 1;
  const ns = Number(timestamp);
  if (t.firstNs === null) t.firstNs = ns;
  if (ns < t.lastNs) out.errors.push(`${s.topic}: log time went back`);
  t.lastNs = ns;
});
client.on("close", (e) => { out.closed = e?.code ?? true; });

setTimeout(() => {
  // Typed arrays and big integers print as plain numbers.
  const plain = (_k, v) =>
    typeof v === "bigint" ? Number(v) : ArrayBuffer.isView(v) ? Array.from(v) : v;
  process.stdout.write(JSON.stringify(out, plain) + "\n");
  client.close();
  process.exit(0);
}, Number(seconds) * 1000);
