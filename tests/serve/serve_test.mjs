// r2m serve end to end, headless:
//   node serve_test.mjs R2M PIPELINE PER_PIXEL_PIPELINE WEB_ROOT ARTIFACT_DIR
// Checks, on PIPELINE (cornell-box-stream): the page connects and decodes frames that show the
// scene (canvas statistics; a screenshot is kept in ARTIFACT_DIR); the stats carry qscale,
// target, latency, lightcut time and mean threshold; a key press moves the camera (the image
// changes); a client over --max-sessions is refused with a clear message; 1,000 malformed or
// oversized messages leave the server serving another client.
// On PER_PIXEL_PIPELINE (lightcuts are the frame's cost there): a client throttled to a slow
// link (the page's ?throttle_kbps, acknowledging each frame when it would have arrived; an
// eighth of the bit rate the unthrottled client took in)
// settles at a lower send rate and a higher qscale than an unthrottled one, and its
// server-side lightcut time per frame drops. The two run one after the other, each alone, so
// that neither's time is the other's load; both steer the camera to and fro all along so that
// every frame is new work.
// Exits 77 (CTest: skipped) when chromium or web/node_modules is missing.
import { spawn } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { createRequire } from 'node:module';
import path from 'node:path';

const [r2m, pipeline, perPixelPipeline, webRoot, artifacts] = process.argv.slice(2).map((p) => path.resolve(p));
const chromiumPath = process.env.R2M_CHROMIUM || '/usr/bin/chromium';
if (!existsSync(chromiumPath)) { console.log(`SKIP: no chromium at ${chromiumPath} (apt-get install chromium)`); process.exit(77); }
if (!existsSync(path.join(webRoot, 'node_modules', 'playwright-core'))) {
  console.log('SKIP: web/node_modules is missing (./r2m runs npm install in web/)'); process.exit(77);
}
const require = createRequire(path.join(webRoot, 'package.json'));
const { chromium } = require('playwright-core');
mkdirSync(artifacts, { recursive: true });

let failures = 0;
function check(condition, what, detail = '') {
  console.log(`${condition ? 'ok  ' : 'FAIL'} ${what}${detail ? ': ' + detail : ''}`);
  if (!condition) failures++;
}
const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

function startServer(extra, servedPipeline = pipeline) {
  return new Promise((resolve, reject) => {
    const child = spawn(r2m, ['serve', servedPipeline, '--port', '0', '--resolution', '128x128', '--web-root', webRoot, ...extra],
                        { stdio: ['ignore', 'pipe', 'pipe'] });
    let log = '';
    child.stderr.on('data', (d) => { log += d; });
    child.stdout.on('data', (d) => {
      const match = /listening on (http:\/\/\S+)/.exec(String(d));
      if (match) resolve({ child, url: match[1], log: () => log });
    });
    child.on('exit', (code) => reject(new Error(`r2m serve exited with ${code}: ${log}`)));
  });
}

async function waitFor(page, predicate, argument, timeoutMs, what) {
  try {
    await page.waitForFunction(predicate, argument, { timeout: timeoutMs, polling: 100 });
    return true;
  } catch (e) {
    check(false, what, 'timed out');
    return false;
  }
}

// Canvas pixels: mean and standard deviation of luma, and the raw RGBA for comparisons.
async function canvasPixels(page) {
  return page.evaluate(() => {
    const canvas = document.getElementById('video');
    const data = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
    let sum = 0, sum2 = 0;
    const n = data.length / 4;
    for (let i = 0; i < data.length; i += 4) {
      const y = 0.299 * data[i] + 0.587 * data[i + 1] + 0.114 * data[i + 2];
      sum += y; sum2 += y * y;
    }
    const mean = sum / n;
    return { width: canvas.width, mean, std: Math.sqrt(Math.max(0, sum2 / n - mean * mean)), rgba: Array.from(data) };
  });
}

function meanAbsoluteDifference(a, b) {
  let total = 0;
  for (let i = 0; i < a.length; i++) total += Math.abs(a[i] - b[i]);
  return total / a.length;
}

// A non-browser client (Node's WebSocket) that records what it gets.
function rawClient(url) {
  const socket = new WebSocket(url.replace('http://', 'ws://') + 'stream');
  socket.binaryType = 'arraybuffer';
  const client = { socket, texts: [], binaries: 0, closed: null };
  socket.onmessage = (e) => { if (typeof e.data === 'string') client.texts.push(e.data); else client.binaries++; };
  socket.onclose = (e) => { client.closed = { code: e.code, reason: e.reason }; };
  client.opened = new Promise((resolve) => { socket.onopen = resolve; socket.onerror = resolve; });
  return client;
}

const server = await startServer(['--max-sessions', '2']);
// A fresh profile each run (playwright passes it as --user-data-dir).
const profile = mkdtempSync(path.join(tmpdir(), 'r2m-serve-chromium-'));
const browser = await chromium.launchPersistentContext(profile, {
  executablePath: chromiumPath, headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
         '--disable-component-update', '--disable-sync'],
});
try {
  // 1. Connect, decode, show the scene.
  const page = await browser.newPage();
  page.on('console', (m) => { if (m.type() === 'error') console.log('page:', m.text()); });
  await page.goto(server.url);
  if (await waitFor(page, () => window.r2m && window.r2m.framesDecoded >= 20, null, 30000, 'the page decodes 20 frames')) {
    const before = await canvasPixels(page);
    check(before.width === 128, 'the canvas has the stream size', `${before.width}`);
    check(before.mean > 20 && before.mean < 235 && before.std > 10, 'the canvas shows a lit scene, not a flat fill',
          `mean ${before.mean.toFixed(1)}, std ${before.std.toFixed(1)}`);
    await page.screenshot({ path: path.join(artifacts, 'serve_page.png') });
    const stats = await page.evaluate(() => window.r2m.lastStats);
    check(stats && stats.qscale >= 1 && stats.bitrate_target > 0 && stats.latency_ms > 0 && stats.lightcut_ms > 0 &&
          stats.mean_threshold > 0, 'stats reach the page (qscale, target, latency, lightcut time, mean threshold)',
          JSON.stringify(stats));

    // 2. A key press moves the camera.
    await page.focus('#video');
    for (let i = 0; i < 6; i++) await page.keyboard.press('ArrowLeft');
    const shown = await page.evaluate(() => window.r2m.framesDecoded);
    await waitFor(page, (n) => window.r2m.framesDecoded >= n + 15, shown, 20000, 'frames keep coming after the keys');
    const after = await canvasPixels(page);
    const change = meanAbsoluteDifference(before.rgba, after.rgba);
    check(change > 8, 'looking left changes the image', `mean absolute RGBA change ${change.toFixed(1)}`);
    await page.screenshot({ path: path.join(artifacts, 'serve_page_turned.png') });
  }

  // 3. A second client fills the two sessions.
  const second = rawClient(server.url);
  await second.opened;
  second.socket.addEventListener('message', (e) => {
    if (typeof e.data !== 'string') return;
    const m = JSON.parse(e.data);
    if (m.type === 'stats') second.socket.send(JSON.stringify({ type: 'ack', frame: m.frame }));
  });
  for (let i = 0; i < 100 && second.binaries < 2; i++) await sleep(100);
  check(second.binaries >= 2, 'a second client is served', `${second.binaries} frames`);

  // 4. --max-sessions: a third client is refused with a clear message.
  const third = rawClient(server.url);
  await third.opened;
  for (let i = 0; i < 50 && !third.closed; i++) await sleep(100);
  const refusal = third.texts.map((t) => JSON.parse(t)).find((m) => m.type === 'error');
  check(refusal && /server is full/.test(refusal.message) && third.closed && third.closed.code === 1013,
        'a client over --max-sessions is refused with a message and close code 1013', refusal ? refusal.message : 'no message');

  // 5. Malformed and oversized messages from one client; the other keeps being served.
  second.socket.close();
  await sleep(1500);  // the second session's slot frees when its pipeline has ended
  const attacker = rawClient(server.url);
  await attacker.opened;
  const junk = ['{', 'null', '[]', '{"type":5}', '{"type":"camera","op":"orbit","yaw":1e308}', '{"type":"camera","op":"warp"}',
                '{"type":"ack","frame":-4}', '{"type":"display","gamma":"bright"}', '\u0000\u0001', '{"type":"ack"}'];
  let sent = 0;
  for (let i = 0; i < 990 && attacker.socket.readyState === WebSocket.OPEN; i++) { attacker.socket.send(junk[i % junk.length]); sent++; }
  for (let i = 0; i < 9 && attacker.socket.readyState === WebSocket.OPEN; i++) { attacker.socket.send(new Uint8Array(64).buffer); sent++; }
  if (attacker.socket.readyState === WebSocket.OPEN) { attacker.socket.send('x'.repeat(1 << 20)); sent++; }  // over the limit: closed
  for (let i = 0; i < 50 && !attacker.closed; i++) await sleep(100);
  check(sent === 1000, 'the attacker sent 1,000 bad messages', `${sent}`);
  // 1009 when the close handshake completes; on a loaded machine the client may see the TCP
  // connection end first (1006).
  check(attacker.closed && [1009, 1006].includes(attacker.closed.code), 'the oversized message closes that connection (1009)',
        JSON.stringify(attacker.closed));
  const served = await page.evaluate(() => window.r2m.framesDecoded);
  await waitFor(page, (n) => window.r2m.framesDecoded >= n + 20, served, 20000, 'the other client is still served');
  check(server.child.exitCode === null, 'the server is still running');
} finally {
  server.child.kill('SIGTERM');
}

// 6. Throttled against unthrottled, one after the other, on the per-pixel lightcut pipeline.
const median = (values) => {
  const sorted = values.filter((v) => Number.isFinite(v)).sort((a, b) => a - b);
  return sorted.length ? sorted[Math.floor(sorted.length / 2)] : NaN;
};
// Two slots: a session that has just been left may still be ending its frame.
const perPixel = await startServer(['--max-sessions', '2'], perPixelPipeline);
async function settle(query, warmupMs, measureMs) {
  const p = await browser.newPage();
  await p.goto(perPixel.url + query);
  await waitFor(p, () => window.r2m && window.r2m.framesDecoded >= 1, null, 30000, `the page${query} decodes`);
  // To and fro around the start (a turn that keeps going would leave the box).
  await p.evaluate(() => {
    const start = performance.now();
    setInterval(() => window.r2m.send({ type: 'camera', op: 'orbit', yaw: 0.03 * Math.sin((performance.now() - start) / 1000), pitch: 0 }), 100);
  });
  await sleep(warmupMs);
  const from = await p.evaluate(() => performance.now());
  await sleep(measureMs);
  const window_ = await p.evaluate((t) => window.r2m.recentStats.filter((s) => s.at >= t), from);
  await p.close();
  await sleep(3000);  // the session ends with its frame in progress, before the next one is measured
  return {
    frames: window_.length,
    target: median(window_.map((s) => s.send_bps)),
    qscale: median(window_.map((s) => s.qscale)),
    lightcut_ms: median(window_.map((s) => s.lightcut_ms)),
    threshold: median(window_.map((s) => s.mean_threshold)),
    delivered: median(window_.map((s) => s.delivery_bps)),
  };
}
try {
  const fast = await settle('', 16000, 10000);
  // An eighth of what the unthrottled client took in: a link that holds the session back
  // however fast this machine renders at the moment.
  const throttleKbps = Math.max(2, Math.round(fast.delivered / 8000));
  const throttled = await settle(`?throttle_kbps=${throttleKbps}`, 16000, 10000);
  console.log('unthrottled', JSON.stringify(fast));
  console.log(`throttled at ${throttleKbps} kbit/s`, JSON.stringify(throttled));
  check(fast.frames >= 3 && throttled.frames >= 3, 'both clients got frames in the measured window',
        `${fast.frames} and ${throttled.frames}`);
  // Not always half: on a loaded machine the unthrottled client takes little more than the
  // session's 50 kbit/s floor.
  check(throttled.target < 0.8 * fast.target, 'the throttled client settles at a lower send rate',
        `${(throttled.target / 1000).toFixed(0)} vs ${(fast.target / 1000).toFixed(0)} kbit/s`);
  check(throttled.qscale > fast.qscale, 'and at a higher qscale', `${throttled.qscale} vs ${fast.qscale}`);
  check(throttled.threshold > fast.threshold, 'which the threshold model turns into larger thresholds',
        `mean ΔY ${throttled.threshold.toFixed(4)} vs ${fast.threshold.toFixed(4)}`);
  check(throttled.lightcut_ms < 0.9 * fast.lightcut_ms, 'and its server-side lightcut time per frame drops',
        `median ${throttled.lightcut_ms.toFixed(1)} vs ${fast.lightcut_ms.toFixed(1)} ms`);
} finally {
  await browser.close();
  perPixel.child.kill('SIGTERM');
  rmSync(profile, { recursive: true, force: true });
}
if (failures) {
  console.log(`${failures} check(s) failed; server logs:\n${server.log().slice(-3000)}\n${perPixel.log().slice(-3000)}`);
  process.exit(1);
}
console.log('all serve checks passed');
