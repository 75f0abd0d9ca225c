// viewer.html end to end, in headless Chromium: it opens from the file
// system with no console errors, plays, scrubs, toggles, shows a robot's
// details on a click, and the robots move on the canvas; the keyboard,
// the event list and timeline, the cursor's coordinates and the synced
// plot work.
//
// Usage: node --test viewer.test.mjs   (FORMICA_RUN=<run folder>, default
// ../../runs/browser-test, which .ci/run fills with `formica run`).

import { test } from "node:test";
import assert from "node:assert/strict";
import { existsSync } from "node:fs";
import { resolve } from "node:path";
import { pathToFileURL } from "node:url";
import { chromium } from "playwright-core";

const run = resolve(process.env.FORMICA_RUN ?? "../../runs/browser-test");
const page_url = pathToFileURL(resolve(run, "viewer.html")).href;
const executablePath = process.env.CHROMIUM ?? "/usr/bin/chromium";

async function open(url = page_url) {
  const browser = await chromium.launch({
    executablePath,
    headless: true,
    args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
      "--disable-background-networking", "--disable-component-update", "--disable-sync"],
  });
  const page = await browser.newPage({ viewport: { width: 1200, height: 800 } });
  const errors = [];
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
  page.on("pageerror", (e) => errors.push(String(e)));
  const requests = [];
  page.on("request", (r) => { if (!r.url().startsWith("file:") && !r.url().startsWith("data:")) requests.push(r.url()); });
  await page.goto(url);
  await page.waitForFunction(() => window.formica && window.formica.frames > 1);
  return { browser, page, errors, requests };
}

/// Fraction of pixels that differ between two PNG screenshots of the canvas.
async function differs(page, a, b) {
  return page.evaluate(async ([a, b]) => {
    const load = (src) => new Promise((ok) => { const i = new Image(); i.onload = () => ok(i); i.src = src; });
    const [ia, ib] = await Promise.all([load(a), load(b)]);
    const c = document.createElement("canvas");
    c.width = ia.width; c.height = ia.height;
    const g = c.getContext("2d");
    g.drawImage(ia, 0, 0); const da = g.getImageData(0, 0, c.width, c.height).data;
    g.clearRect(0, 0, c.width, c.height);
    g.drawImage(ib, 0, 0); const db = g.getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < da.length; i += 4) if (Math.abs(da[i] - db[i]) + Math.abs(da[i + 1] - db[i + 1]) + Math.abs(da[i + 2] - db[i + 2]) > 30) n++;
    return n / (da.length / 4);
  }, [a, b]);
}

const shot = async (page) => "data:image/png;base64," + (await page.locator("#canvas").screenshot()).toString("base64");

test("the run folder has a viewer", () => {
  assert.ok(existsSync(resolve(run, "viewer.html")), `no viewer.html in ${run}`);
});

test("viewer plays, scrubs and shows robots moving, with no console errors", async () => {
  const { browser, page, errors, requests } = await open();
  try {
    const first = await shot(page);
    assert.equal(await page.evaluate(() => window.formica.frame()), 0);
    await page.selectOption("#speed", "8");
    await page.click("#play");
    await page.waitForFunction(() => window.formica.frame() > 20, null, { timeout: 15000 });
    await page.click("#play"); // pause
    const paused = await page.evaluate(() => window.formica.frame());
    await page.waitForTimeout(300);
    assert.equal(await page.evaluate(() => window.formica.frame()), paused, "pause did not stop playback");
    const played = await shot(page);
    assert.ok(await differs(page, first, played) > 0.001, "nothing moved on the canvas after play");

    // The slider jumps to a late frame.
    const n = await page.evaluate(() => window.formica.frames);
    await page.locator("#slider").fill(String(n - 1));
    assert.equal(await page.evaluate(() => window.formica.frame()), n - 1);
    const late = await shot(page);
    assert.ok(await differs(page, played, late) > 0.001, "the slider did not change the picture");
    assert.match(await page.textContent("#time"), /t = \d+\.\d\d s/);

    // Toggles change the picture.
    await page.locator("#slider").fill(String(Math.floor(n / 3)));
    const withRays = await shot(page);
    await page.uncheck("#rays");
    await page.uncheck("#trails");
    const without = await shot(page);
    assert.ok(await differs(page, withRays, without) > 0.0005, "toggling rays and trails changed nothing");

    // Clicking a robot shows its details.
    const [x, y] = await page.evaluate(() => window.formica.screenPos(0));
    await page.locator("#canvas").click({ position: { x, y } });
    const info = await page.textContent("#info");
    assert.match(info, /robot 0/);
    assert.match(info, /role\s+(leader|follower)/);
    assert.match(info, /formation\s+\w+/);
    assert.match(info, /V\s+\d/);

    // Zoom with the wheel.
    const before = await shot(page);
    await page.mouse.move(600, 400);
    await page.mouse.wheel(0, -400);
    await page.waitForTimeout(100);
    assert.ok(await differs(page, before, await shot(page)) > 0.001, "zoom changed nothing");

    assert.deepEqual(errors, [], "console errors");
    assert.deepEqual(requests, [], "the viewer reached for the network");
  } finally {
    await browser.close();
  }
});

test("keys, events, the timeline, the cursor and the synced plot", async () => {
  const { browser, page, errors } = await open();
  try {
    const frame = () => page.evaluate(() => window.formica.frame());
    // Keyboard: arrows step a frame (shift: ten), End and Home jump, space plays.
    await page.locator("#canvas").click({ position: { x: 5, y: 5 } });
    await page.keyboard.press("ArrowRight");
    assert.equal(await frame(), 1);
    await page.keyboard.press("Shift+ArrowRight");
    assert.equal(await frame(), 11);
    await page.keyboard.press("ArrowLeft");
    assert.equal(await frame(), 10);
    await page.keyboard.press("End");
    const n = await page.evaluate(() => window.formica.frames);
    assert.equal(await frame(), n - 1);
    await page.keyboard.press("Home");
    assert.equal(await frame(), 0);
    await page.keyboard.press(" ");
    assert.equal(await page.evaluate(() => window.formica.playing()), true);
    await page.keyboard.press(" ");
    assert.equal(await page.evaluate(() => window.formica.playing()), false);
    await page.keyboard.press("Home");
    const before = await shot(page);
    await page.keyboard.press("+");
    assert.ok(await differs(page, before, await shot(page)) > 0.001, "+ did not zoom");
    await page.keyboard.press("f");

    // The event list: every event but slot assignments, a click jumps to its time.
    const rows = page.locator("#eventlist div");
    const count = await rows.count();
    assert.equal(count, await page.evaluate(() => window.formica.events()));
    assert.ok(count >= 3, `only ${count} events listed`);
    const last = rows.nth(count - 1);
    const text = await last.textContent();
    assert.match(text, /^\d+\.\d\d s /);
    await last.click();
    const t = parseFloat(text);
    assert.match(await page.textContent("#time"), new RegExp(`t = ${t.toFixed(2)} s`));
    assert.equal(await last.getAttribute("class"), "past");

    // The timeline: a click near its start goes to the start.
    await page.locator("#timeline").click({ position: { x: 1, y: 9 } });
    assert.ok(await frame() < 3, `timeline click went to frame ${await frame()}`);

    // The cursor's coordinates are the world's, in metres.
    await page.mouse.move(600, 420);
    assert.match(await page.textContent("#cursor"), /^x = -?\d+\.\d\d m, y = -?\d+\.\d\d m$/);

    // Ids can be hidden; the synced plot has both series and follows the frame.
    const withIds = await shot(page);
    await page.uncheck("#ids");
    assert.ok(await differs(page, withIds, await shot(page)) > 0.00005, "hiding ids changed nothing");
    const series = await page.evaluate(() => window.formica.series());
    assert.ok(series.range.some((v) => v !== null && v > 0), "no range to target");
    assert.ok(series.form.some((v) => v !== null), "no formation error");
    const plot = "data:image/png;base64," + (await page.locator("#plot").screenshot()).toString("base64");
    await page.keyboard.press("End");
    const plotLate = "data:image/png;base64," + (await page.locator("#plot").screenshot()).toString("base64");
    assert.ok(await differs(page, plot, plotLate) > 0.001, "the plot's time marker did not move");

    assert.deepEqual(errors, [], "console errors");
  } finally {
    await browser.close();
  }
});

test("the leader's rays are drawn as it read them", async () => {
  const { browser, page, errors } = await open();
  try {
    assert.equal(await page.evaluate(() => window.formica.raySource()), "as read");
    assert.equal((await page.textContent("#raysource")).trim(), "as read");
    // At some frame the first ray read hits something, at another nothing
    // (null): the distances are the recorded ones, not re-cast.
    const n = await page.evaluate(() => window.formica.frames);
    const [leader] = await page.evaluate(() => window.formica.scanned());
    assert.notEqual(leader, undefined, "no robot has a recorded scan");
    const seen = new Set();
    for (let f = 0; f < n; f += Math.max(1, Math.floor(n / 60))) {
      await page.evaluate((f) => window.formica.setFrame(f), f);
      const d = await page.evaluate((id) => window.formica.ray(id), leader);
      if (d !== undefined) seen.add(d === null ? "miss" : "hit");
    }
    assert.ok(seen.has("hit") && seen.has("miss"), `rays read: ${[...seen]}`);
    assert.deepEqual(errors, []);
  } finally {
    await browser.close();
  }
});

// A run with [localization] (FORMICA_RUN_LOCALIZED, which .ci/run fills
// with the paper run under an EKF): each robot's estimate drawn as a
// dashed 3-sd ring, toggled by its own box.
const localized = process.env.FORMICA_RUN_LOCALIZED;
test("a localized run shows each robot's estimate in its 3-sd ring", { skip: !localized }, async () => {
  const { browser, page, errors } = await open(pathToFileURL(resolve(localized, "viewer.html")).href);
  try {
    assert.equal(await page.evaluate(() => window.formica.localized()), true);
    assert.ok(await page.isVisible("#estbox"), "no estimates box");
    assert.ok(await page.isVisible("#estleg"), "no estimate legend");
    const n = await page.evaluate(() => window.formica.frames);
    await page.evaluate((f) => window.formica.setFrame(f), Math.floor(n / 2));
    const ring = await page.evaluate(() => window.formica.ring(0));
    assert.ok(ring && ring[2] >= 3, `ring ${ring}`);
    await page.uncheck("#rays");
    await page.uncheck("#trails");
    const withRings = await shot(page);
    await page.uncheck("#est");
    const without = await shot(page);
    assert.ok(await differs(page, withRings, without) > 0.0002, "the rings are not drawn");
    assert.deepEqual(errors, []);
  } finally {
    await browser.close();
  }
});

test("a run without localization has no estimates box", async () => {
  const { browser, page } = await open();
  try {
    assert.equal(await page.evaluate(() => window.formica.localized()), false);
    assert.equal(await page.isVisible("#estbox"), false);
  } finally {
    await browser.close();
  }
});
