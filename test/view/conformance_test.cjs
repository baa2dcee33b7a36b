// Protocol conformance of `suture view` with the npm @foxglove/ws-protocol client (the library
// Foxglove's own app connects with), over the `ws` WebSocket:
//   - serverInfo, then advertise: every channel JSON encoded with a JSON schema that compiles
//     (ajv); the well-known foxglove.* schemas equal @foxglove/schemas' own;
//   - the client subscribes to every advertised channel and validates every message against the
//     channel's schema, and each channel delivers;
//   - a subscription to a channel that does not exist is answered with an error status;
//   - after unsubscribing, a channel sends nothing more.
// usage: node conformance_test.cjs --url ws://127.0.0.1:PORT --seconds S
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");
const Ajv = require("ajv");
const foxgloveSchemas = require("@foxglove/schemas/jsonschema");

const args = {};
for (let i = 2; i < process.argv.length; i++) args[process.argv[i].replace(/^--/, "")] = process.argv[++i];
const failures = [];
const check = (ok, what) => { if (!ok) failures.push(what); return ok; };
const minimum = { "/tf": 10, "/joints": 10, "/scene": 10, "/assist/status": 10, "/log": 5 };

const ajv = new Ajv({ strict: false, allErrors: false });
const client = new FoxgloveClient({ ws: new WebSocket(args.url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]) });
const bySubscription = new Map();  // subscription id -> {channel, validate}
const stats = new Map();           // topic -> {messages, invalid, firstError, lastStamp, backwards, afterUnsubscribe}
const statuses = [];
let serverInfo = null;
let advertised = [];
let unsubscribedAt = null;
const decoder = new TextDecoder();

client.on("serverInfo", (info) => { serverInfo = info; });
client.on("status", (s) => statuses.push(s));
client.on("advertise", (channels) => {
  advertised = channels;
  check(serverInfo !== null, "serverInfo came before advertise");
  for (const c of channels) {
    stats.set(c.topic, { messages: 0, invalid: 0, firstError: null, lastStamp: 0n, backwards: 0, afterUnsubscribe: 0 });
    check(c.encoding === "json", `${c.topic}: encoding ${c.encoding} is json`);
    check(c.schemaEncoding === "jsonschema", `${c.topic}: schemaEncoding ${c.schemaEncoding} is jsonschema`);
    let schema = null;
    try { schema = JSON.parse(c.schema); } catch (e) { check(false, `${c.topic}: schema is not JSON: ${e}`); continue; }
    if (c.schemaName.startsWith("foxglove.")) {
      const official = foxgloveSchemas[c.schemaName.slice("foxglove.".length)];
      check(official && JSON.stringify(official) === JSON.stringify(schema),
        `${c.topic}: the advertised ${c.schemaName} is @foxglove/schemas' own`);
    }
    let validate = null;
    try { validate = ajv.compile(schema); } catch (e) { check(false, `${c.topic}: schema does not compile: ${e}`); continue; }
    bySubscription.set(client.subscribe(c.id), { channel: c, validate });
  }
  // A channel id no one advertised: the server must say so (status, level error).
  client.subscribe(advertised.reduce((m, c) => Math.max(m, c.id), 0) + 1000);
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const sub = bySubscription.get(subscriptionId);
  if (!check(sub !== undefined, `a message for subscription ${subscriptionId}, which the client never made`)) return;
  const st = stats.get(sub.channel.topic);
  if (unsubscribedAt !== null && sub.channel.topic === "/joints" && Date.now() - unsubscribedAt > 300) st.afterUnsubscribe++;
  st.messages++;
  if (timestamp < st.lastStamp && sub.channel.topic !== "/log") st.backwards++;
  st.lastStamp = timestamp;
  let msg;
  try { msg = JSON.parse(decoder.decode(data)); } catch (e) {
    st.invalid++;
    st.firstError = st.firstError || `not JSON: ${e}`;
    return;
  }
  if (!sub.validate(msg)) {
    st.invalid++;
    st.firstError = st.firstError || ajv.errorsText(sub.validate.errors);
  }
});

const seconds = Number(args.seconds || 10);
setTimeout(() => {
  // Half way, while the replay still plays: unsubscribe from /joints and look for stragglers.
  for (const [id, sub] of bySubscription) if (sub.channel.topic === "/joints") client.unsubscribe(id);
  unsubscribedAt = Date.now();
}, (seconds / 2) * 1000);
setTimeout(() => {
  client.close();
  check(serverInfo && typeof serverInfo.name === "string" && Array.isArray(serverInfo.capabilities), "serverInfo has a name and capabilities");
  check(advertised.length === Object.keys(minimum).length, `${advertised.length} channels advertised (${Object.keys(minimum).length} expected)`);
  let total = 0, invalid = 0;
  for (const [topic, st] of stats) {
    total += st.messages;
    invalid += st.invalid;
    check(st.messages >= (minimum[topic] || 1), `${topic}: ${st.messages} messages (at least ${minimum[topic] || 1})`);
    check(st.invalid === 0, `${topic}: ${st.invalid} of ${st.messages} messages fail the schema (first: ${st.firstError})`);
    check(st.backwards === 0, `${topic}: ${st.backwards} message timestamps went backwards`);
    check(st.afterUnsubscribe === 0, `${topic}: ${st.afterUnsubscribe} messages after unsubscribing`);
  }
  check(statuses.some((s) => s.level === 2 && /no channel/.test(s.message)),
    `an error status for the unknown channel (statuses: ${JSON.stringify(statuses)})`);
  const perChannel = [...stats].map(([t, st]) => `${t} ${st.messages}`).join(", ");
  if (failures.length) {
    for (const f of failures) console.log(`conformance: FAIL ${f}`);
    process.exit(1);
  }
  console.log(`conformance: ok (${total} messages valid against their schemas: ${perChannel}; ${invalid} invalid)`);
  process.exit(0);
}, seconds * 1000);
