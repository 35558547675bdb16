// r2m serve in real headless Chromium, short enough for the default suite:
//   node --experimental-websocket serve_quick_test.mjs R2M PIPELINE FAILING_PIPELINE WEB_ROOT ARTIFACT_DIR
// On PIPELINE at 128x128 with --token: the page opened as /?token=T loads every asset (the
// token's cookie carries it), shows the lit scene and keeps decoding; a key press reaches the
// screen (the frame whose camera includes it is shown); without the token nothing is served;
// a request whose Host is not this server's (DNS rebinding) is refused, page and WebSocket
// alike; an acknowledgement of a frame never sent is refused and frees nothing. On
// FAILING_PIPELINE (its session fails at frame 30) the page is told why, its connection closes
// with 1011, and it reconnects to a new session (so the failed one's slot was freed:
// --max-sessions 1). A screenshot is kept in ARTIFACT_DIR.
import { mkdirSync } from 'node:fs';
import path from 'node:path';

import { canvasLuma, check, failed, launchBrowser, median, rawClient, rawRequest, requireBrowser, sleep, startServer,
         waitFor } from './serve_support.mjs';

const [r2m, pipeline, failingPipeline, webRoot, artifacts] = process.argv.slice(2).map((p) => path.resolve(p));
const chromiumPath = requireBrowser(webRoot);
mkdirSync(artifacts, { recursive: true });
const token = 'quick-test-token';
const started = performance.now();

const server = await startServer(r2m, pipeline, webRoot, ['--max-sessions', '3', '--resolution', '128x128', '--token', token]);
const failing = await startServer(r2m, failingPipeline, webRoot, ['--max-sessions', '1']);
const browser = await launchBrowser(webRoot, chromiumPath);
try {
  // 1. The page with ?token= loads every asset and plays.
  const page = await browser.context.newPage();
  page.on('console', (m) => { if (m.type() === 'error') console.log('page:', m.text()); });
  const responses = [];
  page.on('response', (r) => responses.push({ url: r.url(), status: r.status() }));
  await page.goto(server.url + '?token=' + token);
  if (await waitFor(page, () => window.r2m && window.r2m.framesDecoded >= 15, null, 30000, 'the page with ?token= decodes 15 frames')) {
    const assets = responses.filter((r) => /\/(jsmpeg|jsmpeg-fixes|app)\.js$/.test(r.url));
    check(assets.length === 3 && assets.every((r) => r.status === 200), 'every asset of the page is served',
          assets.map((r) => `${path.basename(r.url)} ${r.status}`).join(', '));
    const luma = await canvasLuma(page);
    check(luma.width === 128 && luma.mean > 20 && luma.mean < 235 && luma.std > 10, 'the canvas shows the lit scene',
          `width ${luma.width}, mean ${luma.mean.toFixed(1)}, std ${luma.std.toFixed(1)}`);
    await page.screenshot({ path: path.join(artifacts, 'serve_quick.png') });

    // 2. A key press reaches the screen.
    await page.focus('#video');
    for (let i = 0; i < 3; i++) { await page.keyboard.press('ArrowLeft'); await sleep(150); }
    if (await waitFor(page, () => window.r2m.keyToScreen.length >= 3, null, 10000, 'the key presses reach the screen')) {
      const latencies = await page.evaluate(() => window.r2m.keyToScreen.slice());
      check(median(latencies) < 2000, 'key to screen', `median ${median(latencies).toFixed(0)} ms of ${latencies.length}`);
    }
  }
  // Without the token (no query, no cookie) nothing is served.
  const plainStatus = await rawRequest(server.host, server.port, '/', { Host: `${server.host}:${server.port}` });
  const assetStatus = await rawRequest(server.host, server.port, '/app.js', { Host: `${server.host}:${server.port}` });
  check(plainStatus === 403 && assetStatus === 403, 'without the token the page and its assets are refused',
        `${plainStatus}, ${assetStatus}`);

  // 3. DNS rebinding: Host (and Origin) name another site that resolves here.
  const evil = `evil.example:${server.port}`;
  const pageStatus = await rawRequest(server.host, server.port, `/?token=${token}`, { Host: evil });
  const upgradeStatus = await rawRequest(server.host, server.port, `/stream?token=${token}`, {
    Host: evil, Origin: `http://${evil}`, Upgrade: 'websocket', 'Sec-WebSocket-Version': '13',
    'Sec-WebSocket-Key': 'dGhlIHNhbXBsZSBub25jZQ==', Connection: 'Upgrade' });
  const ownStatus = await rawRequest(server.host, server.port, `/?token=${token}`, { Host: `localhost:${server.port}` });
  check(pageStatus === 403 && upgradeStatus === 403, 'a foreign Host is refused (page and WebSocket)', `${pageStatus}, ${upgradeStatus}`);
  check(ownStatus === 200, 'localhost is this server', `${ownStatus}`);

  // 4. A forged acknowledgement frees nothing.
  const forger = rawClient(server.url, { query: `?token=${token}` });
  await forger.opened;
  for (let i = 0; i < 40 && forger.binaries < 1; i++) await sleep(100);
  // The pipeline fills what may be in flight, then waits for acks: on a loaded machine that
  // takes a while, so wait until nothing new has come for a second and a half.
  for (let i = 0, last = -1; i < 20 && forger.binaries !== last; i++) {
    last = forger.binaries;
    await sleep(1500);
  }
  const before = forger.binaries;
  forger.socket.send(JSON.stringify({ type: 'ack', frame: 1e9 }));
  forger.socket.send(JSON.stringify({ type: 'ack', frame: forger.lastFrame + 1 }));
  await sleep(1500);
  const refusal = forger.texts.map((t) => JSON.parse(t)).find((m) => m.type === 'error' && /refused an acknowledgement/.test(m.message));
  check(before >= 1 && forger.binaries === before, 'a forged acknowledgement lifts no pacing limit',
        `${before} frames before, ${forger.binaries} after`);
  check(refusal !== undefined && refusal.fatal === false, 'and is refused with a message', refusal ? refusal.message : 'none');
  forger.socket.send(JSON.stringify({ type: 'ack', frame: forger.lastFrame }));
  for (let i = 0; i < 30 && forger.binaries === before; i++) await sleep(100);
  check(forger.binaries > before, 'a true acknowledgement does');
  forger.socket.close();

  // 5. A session that fails reaches the page, which reconnects.
  const failPage = await browser.context.newPage();
  await failPage.goto(failing.url);
  if (await waitFor(failPage, () => window.r2m && window.r2m.connections >= 2 && window.r2m.framesDecoded > 0, null, 40000,
                    'the page reconnects after its session failed')) {
    const seen = await failPage.evaluate(() => ({ errors: window.r2m.errors, closed: window.r2m.closed,
                                                  status: document.getElementById('status').textContent }));
    check(seen.errors.some((e) => /injected failure at frame 30/.test(e)), 'the page is told why its session ended',
          seen.errors[0] || 'no message');
    check(seen.closed && seen.closed.code === 1011, 'with close code 1011', JSON.stringify(seen.closed));
  }
  check(server.child.exitCode === null && failing.child.exitCode === null, 'the servers are still running');
} finally {
  await browser.close();
  server.child.kill('SIGTERM');
  failing.child.kill('SIGTERM');
}
console.log(`took ${((performance.now() - started) / 1000).toFixed(1)} s`);
if (failed()) {
  console.log(`${failed()} check(s) failed; server logs:\n${server.log().slice(-3000)}\n${failing.log().slice(-3000)}`);
  process.exit(1);
}
console.log('all quick serve checks passed');
