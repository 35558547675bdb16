// What the r2m serve tests share: starting the server, a headless Chromium, checks, Node
// WebSocket clients and raw HTTP requests.
import { spawn } from 'node:child_process';
import crypto from 'node:crypto';
import { existsSync, mkdtempSync, rmSync } from 'node:fs';
import http from 'node:http';
import { createRequire } from 'node:module';
import net from 'node:net';
import { tmpdir } from 'node:os';
import path from 'node:path';

export const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

let failures = 0;
export function check(condition, what, detail = '') {
  console.log(`${condition ? 'ok  ' : 'FAIL'} ${what}${detail ? ': ' + detail : ''}`);
  if (!condition) failures++;
  return condition;
}
export const failed = () => failures;

// Exits 77 (CTest: skipped) when the browser or the page's packages are missing.
export function requireBrowser(webRoot) {
  const chromiumPath = process.env.R2M_CHROMIUM || '/usr/bin/chromium';
  if (!existsSync(chromiumPath)) { console.log(`SKIP: no chromium at ${chromiumPath} (apt-get install chromium)`); process.exit(77); }
  if (!existsSync(path.join(webRoot, 'node_modules', 'playwright-core'))) {
    console.log('SKIP: web/node_modules is missing (./r2m runs npm ci in web/)'); process.exit(77);
  }
  return chromiumPath;
}

// `r2m serve PIPELINE --port 0 ...extra`; resolves once it listens.
export function startServer(r2m, pipeline, webRoot, extra) {
  return new Promise((resolve, reject) => {
    const child = spawn(r2m, ['serve', pipeline, '--port', '0', '--web-root', webRoot, ...extra], { stdio: ['ignore', 'pipe', 'pipe'] });
    let log = '';
    child.stderr.on('data', (d) => { log += d; });
    child.stdout.on('data', (d) => {
      const match = /listening on (http:\/\/([^:/]+):(\d+)\/)/.exec(String(d));
      if (match) resolve({ child, url: match[1], host: match[2], port: Number(match[3]), log: () => log });
    });
    child.on('exit', (code) => reject(new Error(`r2m serve exited with ${code}: ${log}`)));
  });
}

// Debian's chromium as cpp.md says it runs here (no background networking, a fresh profile).
export async function launchBrowser(webRoot, chromiumPath) {
  const require = createRequire(path.join(webRoot, 'package.json'));
  const { chromium } = require('playwright-core');
  const profile = mkdtempSync(path.join(tmpdir(), 'r2m-serve-chromium-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: chromiumPath, headless: true,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
           '--disable-component-update', '--disable-sync'],
  });
  return { context, close: async () => { await context.close(); rmSync(profile, { recursive: true, force: true }); } };
}

export async function waitFor(page, predicate, argument, timeoutMs, what) {
  try {
    await page.waitForFunction(predicate, argument, { timeout: timeoutMs, polling: 100 });
    return true;
  } catch (e) {
    check(false, what, 'timed out');
    return false;
  }
}

// Canvas luma: mean and standard deviation.
export async function canvasLuma(page) {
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
    return { width: canvas.width, mean, std: Math.sqrt(Math.max(0, sum2 / n - mean * mean)) };
  });
}

// A non-browser client (Node's WebSocket) that records what it gets; acknowledges every frame
// when `acknowledge`.
export function rawClient(url, { acknowledge = false, query = '' } = {}) {
  const socket = new WebSocket(url.replace('http://', 'ws://') + 'stream' + query);
  socket.binaryType = 'arraybuffer';
  const client = { socket, texts: [], binaries: 0, closed: null, lastFrame: -1 };
  socket.onmessage = (e) => {
    if (typeof e.data !== 'string') { client.binaries++; return; }
    client.texts.push(e.data);
    const m = JSON.parse(e.data);
    if (m.type === 'stats') {
      client.lastFrame = m.frame;
      if (acknowledge) socket.send(JSON.stringify({ type: 'ack', frame: m.frame }));
    }
  };
  socket.onclose = (e) => { client.closed = { code: e.code, reason: e.reason }; };
  client.opened = new Promise((resolve) => { socket.onopen = resolve; socket.onerror = resolve; });
  return client;
}

// One HTTP/1.1 request with the headers given (Host included), as raw text over TCP: the status
// code of the answer.
export function rawRequest(host, port, target, headers) {
  return new Promise((resolve, reject) => {
    const socket = net.connect(port, host, () => {
      const lines = [`GET ${target} HTTP/1.1`, ...Object.entries(headers).map(([k, v]) => `${k}: ${v}`), 'Connection: close', '', ''];
      socket.write(lines.join('\r\n'));
    });
    let answer = '';
    socket.on('data', (d) => { answer += d; if (/\r\n/.test(answer)) socket.destroy(); });
    socket.on('close', () => {
      const match = /^HTTP\/1\.1 (\d+)/.exec(answer);
      resolve(match ? Number(match[1]) : 0);
    });
    socket.on('error', reject);
  });
}

export const median = (values) => {
  const sorted = values.filter((v) => Number.isFinite(v)).sort((a, b) => a - b);
  return sorted.length ? sorted[Math.floor(sorted.length / 2)] : NaN;
};
export const percentile = (values, q) => {
  const sorted = values.filter((v) => Number.isFinite(v)).sort((a, b) => a - b);
  return sorted.length ? sorted[Math.min(sorted.length - 1, Math.floor(q * sorted.length))] : NaN;
};

// What a throttled browser link really carries for WebSocket payload, measured the way a
// saturating sender sees it: a bare WebSocket server that keeps 20 kbit messages queued (1 Mbit/s
// offered), read by a page throttled with `conditions` (CDP Network.emulateNetworkConditions).
// Chrome's 200 kbit/s setting carries about 130 kbit/s of payload here, whatever the message
// size or latency: the stream can use no more than that.
export async function measureThrottledCapacity(context, conditions, seconds = 8) {
  const server = http.createServer((request, response) => response.end('<html></html>'));
  server.on('upgrade', (request, socket) => {
    const accept = crypto.createHash('sha1').update(request.headers['sec-websocket-key'] + '258EAFA5-E914-47DA-95CA-C5AB0DC85B11')
      .digest('base64');
    socket.write(`HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: ${accept}\r\n\r\n`);
    const frame = Buffer.concat([Buffer.from([0x82, 126, 2500 >> 8, 2500 & 255]), Buffer.alloc(2500, 7)]);
    const timer = setInterval(() => { if (socket.writableLength < 200000) socket.write(frame); }, 20);
    const stop = () => clearInterval(timer);
    socket.on('close', stop);
    socket.on('error', stop);
  });
  await new Promise((resolve) => server.listen(0, '127.0.0.1', resolve));
  const port = server.address().port;
  const page = await context.newPage();
  try {
    await page.goto(`http://127.0.0.1:${port}/`);
    const cdp = await context.newCDPSession(page);
    await cdp.send('Network.enable');
    await cdp.send('Network.emulateNetworkConditions', conditions);
    await page.evaluate((p) => {
      window.received = 0;
      const socket = new WebSocket(`ws://127.0.0.1:${p}/`);
      socket.binaryType = 'arraybuffer';
      socket.onmessage = (e) => { window.received += e.data.byteLength; };
    }, port);
    await sleep(2000);
    const before = await page.evaluate(() => window.received);
    await sleep(seconds * 1000);
    const after = await page.evaluate(() => window.received);
    return (after - before) * 8 / seconds;
  } finally {
    await page.close();
    server.close();
  }
}
