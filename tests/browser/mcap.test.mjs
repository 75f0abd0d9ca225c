// run.mcap against Foxglove's own message schemas: every message on
// /scene and /robots/<id>/pose is validated with the JSON Schemas that
// Foxglove publishes (@foxglove/schemas), including required fields, and
// no message carries a field those schemas do not define (a misspelt
// field is silently ignored by Foxglove). The file is read with
// Foxglove's MCAP reader (@mcap/core).
//
// Usage: node --test mcap.test.mjs   (FORMICA_RUN=<run folder written with
// `formica run --mcap`>, default ../../runs/browser-test)

import { test } from "node:test";
import assert from "node:assert/strict";
import { readFileSync } from "node:fs";
import { resolve } from "node:path";
import { McapStreamReader } from "@mcap/core";
import lz4 from "lz4js";
import Ajv from "ajv";
import { createRequire } from "node:module";

// The JSON Schemas are a CommonJS subpath without an ESM export map.
const foxglove = createRequire(import.meta.url)("@foxglove/schemas/jsonschema");

const run = resolve(process.env.FORMICA_RUN ?? "../../runs/browser-test");

function records() {
  let compressed = 0;
  const reader = new McapStreamReader({
    decompressHandlers: {
      lz4: (buffer, size) => {
        compressed += 1;
        return lz4.decompress(buffer, Number(size));
      },
    },
  });
  reader.append(new Uint8Array(readFileSync(resolve(run, "run.mcap"))));
  const schemas = new Map();
  const channels = new Map();
  const messages = [];
  for (let r; (r = reader.nextRecord()); ) {
    if (r.type === "Schema") schemas.set(r.id, r);
    if (r.type === "Channel") channels.set(r.id, r);
    if (r.type === "Message") messages.push(r);
  }
  assert.ok(reader.done(), "the file ends with its footer and magic");
  assert.ok(compressed > 0, "no chunk is compressed with lz4");
  return { schemas, channels, messages };
}

// Paths in `value` that `schema` does not define.
function unknownFields(value, schema, path = "") {
  if (Array.isArray(value)) {
    return value.flatMap((v, i) => unknownFields(v, schema.items ?? {}, `${path}[${i}]`));
  }
  if (value === null || typeof value !== "object" || !schema.properties) return [];
  return Object.entries(value).flatMap(([k, v]) =>
    schema.properties[k] === undefined
      ? [`${path}.${k}`]
      : unknownFields(v, schema.properties[k], `${path}.${k}`),
  );
}

test("scene and poses are valid Foxglove messages", () => {
  const { schemas, channels, messages } = records();
  const ajv = new Ajv({ strict: false, allErrors: true });
  const want = {
    "foxglove.SceneUpdate": foxglove.SceneUpdate,
    "foxglove.PoseInFrame": foxglove.PoseInFrame,
    "foxglove.Log": foxglove.Log,
    "foxglove.FrameTransform": foxglove.FrameTransform,
    "foxglove.LaserScan": foxglove.LaserScan,
  };
  const validators = Object.fromEntries(
    Object.entries(want).map(([name, s]) => [name, ajv.compile(s)]),
  );
  const seen = {};
  const decoder = new TextDecoder();
  for (const m of messages) {
    const ch = channels.get(m.channelId);
    const schema = schemas.get(ch.schemaId);
    assert.equal(ch.messageEncoding, "json", ch.topic);
    const validate = validators[schema?.name];
    if (!validate) continue;
    const msg = JSON.parse(decoder.decode(m.data));
    assert.ok(validate(msg), `${ch.topic} at ${m.logTime}: ${ajv.errorsText(validate.errors)}`);
    assert.deepEqual(unknownFields(msg, want[schema.name]), [], `${ch.topic}: fields Foxglove does not know`);
    seen[schema.name] = (seen[schema.name] ?? 0) + 1;
  }
  assert.ok(seen["foxglove.SceneUpdate"] > 10, `scene messages: ${seen["foxglove.SceneUpdate"]}`);
  assert.ok(seen["foxglove.PoseInFrame"] > 100, `pose messages: ${seen["foxglove.PoseInFrame"]}`);
  assert.equal(seen["foxglove.FrameTransform"], seen["foxglove.PoseInFrame"], "a transform a pose");
  // The leader's scan as it read it: a LaserScan a recorded scan, as many
  // ranges as the sensor has rays.
  const scans = readFileSync(resolve(run, "scans.csv"), "utf8").trim().split("\n").slice(1);
  const world = JSON.parse(readFileSync(resolve(run, "world.json"), "utf8"));
  assert.equal(seen["foxglove.LaserScan"] * world.sensor.rays, scans.length, "a LaserScan a recorded scan");
  const scan = messages.find((m) => schemas.get(channels.get(m.channelId).schemaId)?.name === "foxglove.LaserScan");
  assert.equal(JSON.parse(decoder.decode(scan.data)).ranges.length, world.sensor.rays);
  // Every event of events.csv is a log line.
  const events = readFileSync(resolve(run, "events.csv"), "utf8").trim().split("\n").length - 1;
  assert.equal(seen["foxglove.Log"], events, "events as foxglove.Log");
  // The schemas in the file are Foxglove's own, not stubs.
  for (const name of Object.keys(want)) {
    const schema = [...schemas.values()].find((x) => x.name === name);
    assert.deepEqual(JSON.parse(new TextDecoder().decode(schema.data)), want[name], `${name}'s schema`);
  }
});

test("each robot is its own scene entity, labelled with its id", () => {
  const { schemas, channels, messages } = records();
  const decoder = new TextDecoder();
  const scene = messages.find((m) => schemas.get(channels.get(m.channelId).schemaId)?.name === "foxglove.SceneUpdate");
  const ids = JSON.parse(decoder.decode(scene.data)).entities.map((e) => e.id);
  const robots = ids.filter((id) => id.startsWith("robot/"));
  assert.ok(robots.length >= 6, `robot entities: ${ids}`);
  assert.ok(ids.includes("obstacles") && ids.includes("target"), `entities: ${ids}`);
  const e = JSON.parse(decoder.decode(scene.data)).entities.find((x) => x.id === robots[0]);
  assert.equal(e.texts[0].text, robots[0].slice("robot/".length));
});

test("the scene moves: robots are not where they started", () => {
  const { schemas, channels, messages } = records();
  const decoder = new TextDecoder();
  const scenes = messages
    .filter((m) => schemas.get(channels.get(m.channelId).schemaId)?.name === "foxglove.SceneUpdate")
    .map((m) => JSON.parse(decoder.decode(m.data)));
  const positions = (s) =>
    s.entities.flatMap((e) => (e.cylinders ?? []).concat(e.spheres ?? []).map((p) => p.pose.position));
  const first = positions(scenes[0]);
  const last = positions(scenes[scenes.length - 1]);
  assert.ok(first.length > 0 && last.length > 0, "robots drawn");
  const moved = first.some((p, i) => last[i] && Math.hypot(p.x - last[i].x, p.y - last[i].y) > 1);
  assert.ok(moved, "at least one shape more than 1 m from where it began");
});
