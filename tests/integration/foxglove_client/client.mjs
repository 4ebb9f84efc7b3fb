// Foxglove's own client library (@foxglove/ws-protocol) against `opportune foxglove`:
//   node client.mjs URL SUBPROTOCOL WANT_FILE TOPIC...
// Connects offering SUBPROTOCOL only, subscribes to each TOPIC once advertised (a line
// {subscribed} says when it has asked for them all) and prints one JSON line per message
// ({subprotocol, topic, message}); stops at 0 once a message of
// each TOPIC has come for which the check of WANT_FILE holds (see below), 1 after 60 s.
// WANT_FILE: "any", or a topic whose messages must carry a non-empty `file` (a peer's own
// log line, not one the bridge made from a status or a decision).
import protocol from "@foxglove/ws-protocol"; // a CommonJS module: its exports through the default
import { WebSocket } from "ws";

const { FoxgloveClient } = protocol;

const [url, subprotocol, wantFile, ...topics] = process.argv.slice(2);
const ws = new WebSocket(url, [subprotocol]);
const client = new FoxgloveClient({ ws });
const subscribed = new Map(); // subscription id -> topic
const wanted = new Map(); // channel id -> topic
const seen = new Set();
const decoder = new TextDecoder();
const timer = setTimeout(() => {
  console.error(JSON.stringify({ timeout: true, seen: [...seen], subscribed: [...subscribed.values()] }));
  process.exit(1);
}, 60_000);

client.on("open", () => console.log(JSON.stringify({ open: true, subprotocol: ws.protocol })));
client.on("error", (e) => console.error(JSON.stringify({ error: String(e && e.message ? e.message : e) })));
client.on("close", (e) => { console.error(JSON.stringify({ closed: e && e.code })); process.exit(seen.size === topics.length ? 0 : 1); });
client.on("advertise", (channels) => {
  for (const c of channels) {
    if (topics.includes(c.topic) && !wanted.has(c.id)) {
      wanted.set(c.id, c.topic);
      const sub = client.subscribe(c.id);
      subscribed.set(sub, c.topic);
      if (wanted.size === topics.length) console.log(JSON.stringify({ subscribed: [...wanted.values()] }));
    }
  }
});
client.on("status", (s) => {
  console.error(JSON.stringify({ status: s }));
  // foxglove-sdk may refuse a subscribe sent the moment a channel is advertised: ask again
  const m = /Unknown channel ID: (\d+)/.exec(s.message || "");
  if (m && wanted.has(Number(m[1]))) subscribed.set(client.subscribe(Number(m[1])), wanted.get(Number(m[1])));
});
client.on("message", ({ subscriptionId, data }) => {
  const topic = subscribed.get(subscriptionId);
  if (!topic) return;
  const message = JSON.parse(decoder.decode(data));
  console.log(JSON.stringify({ subprotocol: ws.protocol, topic, message }));
  if (topic === wantFile && !message.file) return;
  seen.add(topic);
  if (seen.size === topics.length) { clearTimeout(timer); client.close(); }
});
