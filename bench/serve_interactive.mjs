// r2m serve as users see it: frames per second displayed, key-to-screen latency and the
// server's CPU time per frame, at 256x256 and 512x512, for one and for four clients, each a
// tab of a real headless Chromium (Debian's) decoding with the page's own JSMpeg.
//   node --experimental-websocket bench/serve_interactive.mjs build/app/r2m pipelines/cornell-box-stream.yaml [seconds] [sizes] [clients]
// (defaults: 10 s measured per configuration, sizes 256,512, clients 1,4). Every client moves the
// camera as a key press would (a small look left or right every 300 ms, through the page's own
// camera path, numbered), so each frame is new work; key to screen is the time from such a
// move to the first frame shown whose camera includes it (the server names, per frame, the
// last move its camera took in). Server CPU per frame: the server's user + system time over
// the frames the clients were shown. The browser runs on the same machine and its decoding
// takes CPU too; its time is not counted, but it competes with the server's.
import { spawn } from 'node:child_process';
import { readFileSync, mkdtempSync, rmSync } from 'node:fs';
import { createRequire } from 'node:module';
import { cpus, loadavg, tmpdir } from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const [r2m, pipeline, secondsText = '10', sizesText = '256,512', clientsText = '1,4'] = process.argv.slice(2);
const seconds = Number(secondsText);
const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const webRoot = path.join(root, 'web');
const require = createRequire(path.join(webRoot, 'package.json'));
const { chromium } = require('playwright-core');
const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
const ticks = 100;  // USER_HZ: /proc's clock ticks per second on Linux
const cpuSeconds = (pid) => {
  const fields = readFileSync(`/proc/${pid}/stat`, 'utf8').split(') ')[1].split(' ');
  return (Number(fields[11]) + Number(fields[12])) / ticks;  // utime, stime
};
const at = (values, q) => {
  const sorted = values.slice().sort((a, b) => a - b);
  return sorted.length ? sorted[Math.min(sorted.length - 1, Math.floor(q * sorted.length))] : NaN;
};

console.log(`machine: ${cpus()[0].model}, ${cpus().length} cores; load average before: ${loadavg().map((l) => l.toFixed(2)).join(' ')}`);
console.log(`pipeline ${path.basename(pipeline)}, ${seconds} s measured per configuration after 8 s of warm-up`);
console.log('size      clients  displayed frames/s (mean, min)  key to screen ms (median, p95)  server CPU ms/frame  load');

const profile = mkdtempSync(path.join(tmpdir(), 'r2m-bench-chromium-'));
const context = await chromium.launchPersistentContext(profile, {
  executablePath: process.env.R2M_CHROMIUM || '/usr/bin/chromium', headless: true,
  args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
         '--disable-component-update', '--disable-sync'],
});
try {
  for (const size of sizesText.split(',').map(Number)) {
    for (const clients of clientsText.split(',').map(Number)) {
      const child = spawn(r2m, ['serve', pipeline, '--port', '0', '--max-sessions', String(clients), '--resolution', `${size}x${size}`],
                          { stdio: ['ignore', 'pipe', 'ignore'] });
      const url = await new Promise((resolve) => child.stdout.on('data', (d) => {
        const m = /listening on (http:\/\/\S+)/.exec(String(d));
        if (m) resolve(m[1]);
      }));
      const pages = [];
      for (let i = 0; i < clients; i++) {
        const page = await context.newPage();
        await page.goto(url);
        pages.push(page);
      }
      for (const page of pages) {
        await page.waitForFunction(() => window.r2m && window.r2m.framesDecoded >= 1, null, { timeout: 60000 });
        await page.evaluate(() => {
          let sign = 1;
          setInterval(() => { sign = -sign; window.r2m.sendCamera({ op: 'look', yaw: 0.02 * sign, pitch: 0 }); }, 300);
        });
      }
      await sleep(8000);
      const read = () => Promise.all(pages.map((p) => p.evaluate(() => ({ decoded: window.r2m.framesDecoded, keys: window.r2m.keyToScreen.length }))));
      const before = await read();
      const cpuBefore = cpuSeconds(child.pid);
      await sleep(seconds * 1000);
      const cpuAfter = cpuSeconds(child.pid);
      const after = await read();
      const keys = (await Promise.all(pages.map((p, i) => p.evaluate((n) => window.r2m.keyToScreen.slice(n), before[i].keys)))).flat();
      const rates = after.map((a, i) => (a.decoded - before[i].decoded) / seconds);
      const frames = after.reduce((sum, a, i) => sum + a.decoded - before[i].decoded, 0);
      const mean = rates.reduce((a, b) => a + b, 0) / rates.length;
      console.log(`${`${size}x${size}`.padEnd(9)} ${String(clients).padStart(7)}  ${mean.toFixed(1).padStart(18)}, ${Math.min(...rates).toFixed(1).padStart(5)}` +
                  `  ${at(keys, 0.5).toFixed(0).padStart(22)}, ${at(keys, 0.95).toFixed(0).padStart(5)}` +
                  `  ${(1000 * (cpuAfter - cpuBefore) / Math.max(1, frames)).toFixed(1).padStart(19)}  ${loadavg()[0].toFixed(2)}`);
      for (const page of pages) await page.close();
      child.kill('SIGTERM');
      await new Promise((resolve) => child.on('exit', resolve));
    }
  }
} finally {
  await context.close();
  rmSync(profile, { recursive: true, force: true });
}
