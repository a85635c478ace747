// A Foxglove WebSocket client built on Foxglove's own client library (@foxglove/ws-protocol),
// for test/recording/test_foxglove_bridge.py:
//
//   node client.mjs URL --subprotocol foxglove.sdk.v1 --topics /a,/b --count 3 \
//       [--publish TOPIC SCHEMA_NAME ENCODING HEX_OR_JSON [--publish-for S]] [--timeout S]
//
// Prints one JSON line per event: {"event": "open", "protocol": ...}, {"event": "serverInfo",
// "capabilities": [...], "supportedEncodings": [...]}, {"event": "advertise", "topic", "schemaName",
// "encoding"} per channel, {"event": "message", "topic", "hex"} per message of the subscribed
// topics (at most --count each), {"event": "published", "topic"}, {"event": "close", "code"},
// then {"event": "done"} once every subscribed topic has --count messages (exit 0), or exits 1
// on a timeout, or a connection closed before its work was done (a refused handshake among them).
// A subscription that has brought no message after 2 s is made again, {"event": "resubscribe",
// "topic"}: the Foxglove SDK's server can receive it before it has registered the channel it
// has just advertised to this client, and then drops it ("attempted to subscribe to unknown
// channel", seen on a loaded machine).
import wsProtocol from "@foxglove/ws-protocol"; // a CommonJS package: its default export
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

const args = process.argv.slice(2);
const url = args[0];
const opt = (name, dflt) => {
  const i = args.indexOf(name);
  return i >= 0 ? args[i + 1] : dflt;
};
const subprotocol = opt("--subprotocol", FoxgloveClient.SUPPORTED_SUBPROTOCOL);
const topics = (opt("--topics", "") || "").split(",").filter((t) => t);
const count = Number(opt("--count", "1"));
const timeout = Number(opt("--timeout", "30"));
const pi = args.indexOf("--publish");
const publish = pi >= 0 ? args.slice(pi + 1, pi + 5) : null;
const publishFor = Number(opt("--publish-for", "5"));

const say = (obj) => process.stdout.write(JSON.stringify(obj) + "\n");
const ws = new WebSocket(url, [subprotocol]);
const client = new FoxgloveClient({ ws });
const subscriptions = new Map(); // subscription id -> topic
const got = new Map(topics.map((t) => [t, 0]));
let finished = false;
let serverInfo = false; // the server's info came: the handshake went through

function finish(code) {
  if (finished) return;
  finished = true;
  if (code === 0) say({ event: "done" });
  client.close();
  setTimeout(() => process.exit(code), 100);
}

setTimeout(() => {
  say({ event: "timeout", got: Object.fromEntries(got) });
  finish(1);
}, timeout * 1000);

client.on("open", () => say({ event: "open", protocol: ws.protocol }));
client.on("close", (e) => {
  say({ event: "close", code: e.code, reason: String(e.reason || "") });
  finish(serverInfo && topics.length === 0 && publish === null ? 0 : 1);
});
client.on("error", (e) => say({ event: "error", message: String(e && e.message) }));
client.on("serverInfo", (info) => {
  serverInfo = true;
  say({
    event: "serverInfo",
    name: info.name,
    capabilities: info.capabilities,
    supportedEncodings: info.supportedEncodings || [],
  });
  if (publish) {
    const [topic, schemaName, encoding, payload] = publish;
    const id = client.advertise({ topic, encoding, schemaName });
    const data =
      encoding === "json"
        ? new TextEncoder().encode(payload)
        : Uint8Array.from(Buffer.from(payload, "hex"));
    // Every 0.25 s for --publish-for s: what the bridge publishes before its new ROS
    // publisher has matched the subscribers is lost to them (a volatile topic).
    const until = Date.now() + publishFor * 1000;
    const send = () => {
      client.sendMessage(id, data);
      say({ event: "published", topic });
      if (Date.now() < until) setTimeout(send, 250);
      else if (topics.length === 0) finish(0);
    };
    setTimeout(send, 250);
  }
});
const subscribe = (channelId, topic) => {
  const id = client.subscribe(channelId);
  subscriptions.set(id, topic);
  setTimeout(() => {
    if (finished || got.get(topic) > 0) return;
    client.unsubscribe(id);
    subscriptions.delete(id);
    say({ event: "resubscribe", topic });
    subscribe(channelId, topic);
  }, 2000);
};
client.on("advertise", (channels) => {
  for (const ch of channels) {
    say({ event: "advertise", topic: ch.topic, schemaName: ch.schemaName, encoding: ch.encoding });
    if (got.has(ch.topic)) subscribe(ch.id, ch.topic);
  }
});

client.on("message", ({ subscriptionId, data }) => {
  const topic = subscriptions.get(subscriptionId);
  if (topic === undefined || got.get(topic) >= count) return;
  got.set(topic, got.get(topic) + 1);
  const hex = Buffer.from(data.buffer, data.byteOffset, data.byteLength).toString("hex");
  say({ event: "message", topic, hex });
  if ([...got.values()].every((n) => n >= count)) finish(0);
});
