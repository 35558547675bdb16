// r2m serve through a slow link, in real headless Chromium (labelled long):
//   node --experimental-websocket serve_throttle_test.mjs R2M PIPELINE WEB_ROOT ARTIFACT_DIR
// The page plays PIPELINE at 256x256 while it steers the camera to and fro (every frame new
// work); after a warm-up Chrome's own network throttling (CDP Network.emulateNetworkConditions)
// holds the link at kLinkKbps for kThrottleSeconds, then lifts it. Checks, over the throttled
// period after kSettleSeconds: the session survives (one connection, no error), the picture
// keeps updating (at least kDistinctFps frames a second that are not repeats, or four fifths of
// what the renderer managed unthrottled when the machine is too busy for that), the page
// receives at least kUseOfLink of what the throttled link carries (measured first with a
// saturating WebSocket sender: Chrome's 200 kbit/s passes about 130 kbit/s of WebSocket
// payload), and the qscale moves by at most kQscaleStep
// from one picture to the next; after the throttle is lifted, the session is still there and
// its rate rises above what the throttle carried. Prints the figures (rate, qscale, latency, key-to-screen) per phase.
import { mkdirSync, writeFileSync } from 'node:fs';
import path from 'node:path';

import { check, failed, launchBrowser, measureThrottledCapacity, median, percentile, requireBrowser, sleep, startServer,
         waitFor } from './serve_support.mjs';

const [r2m, pipeline, webRoot, artifacts] = process.argv.slice(2).map((p) => path.resolve(p));
const chromiumPath = requireBrowser(webRoot);
mkdirSync(artifacts, { recursive: true });
const kLinkKbps = 200, kThrottleSeconds = 60, kSettleSeconds = 15, kRecoverySeconds = 20, kWarmupSeconds = 10;
const kDistinctFps = 5, kUseOfLink = 0.7;
const kQscaleStep = 4;  // the pipeline's qscale_step: 2 codes, quantiser_scale 2 per code

const server = await startServer(r2m, pipeline, webRoot, ['--max-sessions', '1', '--resolution', '256x256']);
const browser = await launchBrowser(webRoot, chromiumPath);
const summary = {};
const throttle = { offline: false, latency: 20, downloadThroughput: kLinkKbps * 1000 / 8, uploadThroughput: kLinkKbps * 1000 / 8 };
try {
  const capacityKbps = await measureThrottledCapacity(browser.context, throttle) / 1000;
  summary.capacity_kbps = capacityKbps;
  console.log(`Chrome's ${kLinkKbps} kbit/s throttle carries ${capacityKbps.toFixed(0)} kbit/s of WebSocket payload`);
  const page = await browser.context.newPage();
  page.on('console', (m) => { if (m.type() === 'error') console.log('page:', m.text()); });
  await page.goto(server.url);
  await waitFor(page, () => window.r2m && window.r2m.framesDecoded >= 1, null, 30000, 'the page decodes');
  // To and fro around the start, a move every 100 ms (a turn that keeps going would leave the box).
  await page.evaluate(() => {
    const start = performance.now();
    setInterval(() => window.r2m.sendCamera({ op: 'orbit', yaw: 0.03 * Math.sin((performance.now() - start) / 1000), pitch: 0 }), 100);
  });
  const cdp = await page.context().newCDPSession(page);
  await cdp.send('Network.enable');
  const now = () => page.evaluate(() => performance.now());
  const snapshot = () => page.evaluate(() => ({ bytes: window.r2m.bytesReceived, connections: window.r2m.connections,
                                                errors: window.r2m.errors.slice(), decoded: window.r2m.framesDecoded }));
  async function phase(name, from, to) {
    const stats = await page.evaluate(([a, b]) => window.r2m.recentStats.filter((s) => s.at >= a && s.at < b), [from, to]);
    const keys = await page.evaluate(() => window.r2m.keyToScreen.slice(-200));
    const seconds = (to - from) / 1000;
    const distinct = stats.filter((s) => !s.repeated).length / seconds;
    let step = 0;
    for (let i = 1; i < stats.length; i++) step = Math.max(step, Math.abs(stats[i].qscale - stats[i - 1].qscale));
    const figures = {
      seconds, distinct_fps: distinct, frames: stats.length, repeated: stats.filter((s) => s.repeated).length,
      qscale_median: median(stats.map((s) => s.qscale)), qscale_max_step: step,
      target_kbps: median(stats.map((s) => s.bitrate_target)) / 1000, send_kbps: median(stats.map((s) => s.send_bps)) / 1000,
      delivered_kbps: median(stats.map((s) => s.delivery_bps)) / 1000,
      latency_ms_median: median(stats.map((s) => s.latency_ms)), latency_ms_p95: percentile(stats.map((s) => s.latency_ms), 0.95),
      key_to_screen_ms_median: median(keys), key_to_screen_ms_p95: percentile(keys, 0.95),
    };
    summary[name] = figures;
    console.log(name, JSON.stringify(figures));
    return { stats, figures };
  }

  await sleep(kWarmupSeconds * 1000);
  const warmFrom = await now();
  await sleep(5000);
  const unthrottled = await phase('unthrottled', warmFrom + 0, await now());

  await cdp.send('Network.emulateNetworkConditions', throttle);
  const throttledAt = await now();
  await sleep(kSettleSeconds * 1000);
  const measureFrom = await now();
  const before = await snapshot();
  await sleep((kThrottleSeconds - kSettleSeconds) * 1000);
  const measureTo = await now();
  const after = await snapshot();
  const throttled = await phase(`throttled to ${kLinkKbps} kbit/s`, measureFrom, measureTo);
  await phase('first seconds of the throttle', throttledAt, measureFrom);
  const receivedKbps = (after.bytes - before.bytes) * 8 / ((measureTo - measureFrom) / 1000) / 1000;
  summary.received_kbps = receivedKbps;
  console.log(`received ${receivedKbps.toFixed(0)} kbit/s through the ${kLinkKbps} kbit/s throttle, which carries ${capacityKbps.toFixed(0)}`);
  check(after.connections === 1 && after.errors.length === 0, 'the session survives the throttle',
        `${after.connections} connection(s), errors: ${after.errors.join('; ') || 'none'}`);
  const distinctFloor = Math.min(kDistinctFps, 0.8 * unthrottled.figures.distinct_fps);
  check(throttled.figures.distinct_fps >= distinctFloor, 'the picture keeps updating',
        `${throttled.figures.distinct_fps.toFixed(1)} distinct frames/s >= ${distinctFloor.toFixed(1)} ` +
        `(unthrottled ${unthrottled.figures.distinct_fps.toFixed(1)})`);
  check(receivedKbps >= kUseOfLink * capacityKbps, 'the stream uses the link',
        `${receivedKbps.toFixed(0)} kbit/s >= ${(kUseOfLink * capacityKbps).toFixed(0)} (${kUseOfLink} of ${capacityKbps.toFixed(0)})`);
  check(throttled.figures.qscale_max_step <= kQscaleStep, 'the qscale moves a bounded step per picture',
        `largest step ${throttled.figures.qscale_max_step} <= ${kQscaleStep}`);

  await cdp.send('Network.emulateNetworkConditions', { offline: false, latency: 0, downloadThroughput: -1, uploadThroughput: -1 });
  const liftedAt = await now();
  await sleep(kRecoverySeconds * 1000);
  const recovered = await phase('after the throttle', liftedAt + 10000, await now());
  const end = await snapshot();
  check(end.connections === 1 && end.errors.length === 0 && end.decoded > after.decoded, 'the session goes on after the throttle');
  check(recovered.figures.delivered_kbps > 1.2 * capacityKbps, 'and its rate rises above what the throttle carried',
        `${recovered.figures.delivered_kbps.toFixed(0)} kbit/s delivered`);
  await page.screenshot({ path: path.join(artifacts, 'serve_throttle.png') });
  writeFileSync(path.join(artifacts, 'throttle.json'), JSON.stringify({ summary, stats: throttled.stats }, null, 1));
} finally {
  await browser.close();
  server.child.kill('SIGTERM');
}
if (failed()) {
  console.log(`${failed()} check(s) failed; server log:\n${server.log().slice(-3000)}`);
  process.exit(1);
}
console.log('all throttle checks passed');
