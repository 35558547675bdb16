// Our MPEG-1 streams in JSMpeg as shipped, against FFmpeg:
//   node jsmpeg_interop.mjs FIXTURE WEB_ROOT WORK_DIR
// serve_stream_fixture writes a stream as r2m serve sends it (MPEG-TS, closed GOPs of 15, the
// synthetic moving sequence at 256x256) with libavcodec's decode beside it. JSMpeg
// (@cycjimmy/jsmpeg-player, the page's decoder, from web/node_modules) decodes it in Node
// *without* the page's web/jsmpeg-fixes.js, as any other JSMpeg client would. Checks, at qscale
// 4 and 16 and for two CBR streams (a starved one that repeats pictures, a generous one whose
// pictures carry VBV stuffing): JSMpeg decodes every picture, and each of its luma planes is
// within kFloor dB of FFmpeg's (their IDCTs differ, so P-pictures drift apart until the next
// I-picture; a macroblock JSMpeg misreads costs far more). Prints the worst figure per GOP
// position, JSMpeg against our reconstruction too, and the same with the page's corrections.
// Fed message by message as the server sends it, JSMpeg must decode each picture at once.
// Exits 77 (CTest: skipped) when web/node_modules is missing.
import { execFileSync } from 'node:child_process';
import { existsSync, readFileSync, mkdirSync } from 'node:fs';
import { createRequire } from 'node:module';
import path from 'node:path';

const [fixture, webRoot, workDir] = process.argv.slice(2).map((p) => path.resolve(p));
const kFloor = 45;
const width = 256, height = 256, gop = 15, frames = 60;
const bundle = path.join(webRoot, 'node_modules/@cycjimmy/jsmpeg-player/dist/jsmpeg-player.umd.min.js');
if (!existsSync(bundle)) { console.log('SKIP: web/node_modules is missing (./r2m runs npm ci in web/)'); process.exit(77); }

// JSMpeg's bundle expects a browser; it needs no more than these to load and decode.
globalThis.window = globalThis;
globalThis.document = {
  addEventListener() {}, readyState: 'complete', querySelectorAll: () => [], createTextNode: () => ({}),
  createElement: () => ({ getContext: () => null, style: {}, appendChild() {}, setAttribute() {} }),
  head: { appendChild() {} }, getElementsByTagName: () => [{ appendChild() {} }],
};
// The very file the server hands to the page as /jsmpeg.js.
const require = createRequire(path.join(webRoot, 'package.json'));
require(bundle);
const stock = globalThis.JSMpeg.BitBuffer.prototype.nextBytesAreStartCode;
require(path.join(webRoot, 'jsmpeg-fixes.js'));
const corrected = globalThis.JSMpeg.BitBuffer.prototype.nextBytesAreStartCode;
const JSMpeg = globalThis.JSMpeg;

let failures = 0;
function check(condition, what, detail = '') {
  console.log(`${condition ? 'ok  ' : 'FAIL'} ${what}${detail ? ': ' + detail : ''}`);
  if (!condition) failures++;
}

function psnr(a, b) {
  let sum = 0;
  for (let i = 0; i < a.length; i++) { const d = a[i] - b[i]; sum += d * d; }
  return sum === 0 ? 100 : 10 * Math.log10((255 * 255 * a.length) / sum);
}

// The stream cut where r2m serve cuts it into WebSocket messages: each picture's PES (with the
// tables before it, if any) on its own.
function pictureMessages(stream) {
  const messages = [];
  let start = 0, previousWasVideo = false;
  for (let at = 0; at < stream.length; at += 188) {
    const video = (((stream[at + 1] & 0x1f) << 8) | stream[at + 2]) === 0x100, unitStart = (stream[at + 1] & 0x40) !== 0;
    if (previousWasVideo && (!video || unitStart)) { messages.push(stream.subarray(start, at)); start = at; }
    previousWasVideo = video;
  }
  messages.push(stream.subarray(start));
  return messages;
}

// Pictures JSMpeg could not decode as soon as their message arrived (a demuxer that waits for
// the next picture to end this one costs a frame of latency).
function picturesDecodedLate(stream) {
  const messages = pictureMessages(stream);
  const demuxer = new JSMpeg.Demuxer.TS({});
  const video = new JSMpeg.Decoder.MPEG1Video({ streaming: true, decodeFirstFrame: false, videoBufferSize: 16 << 20 });
  let decoded = 0;
  demuxer.connect(JSMpeg.Demuxer.TS.STREAM.VIDEO_1, video);
  video.connect({ resize() {}, render() { decoded++; } });
  const late = [];
  messages.forEach((message, k) => {
    demuxer.write(message.buffer.slice(message.byteOffset, message.byteOffset + message.byteLength));
    for (let misses = 0; decoded <= k && misses < 4;) misses = video.decode() ? 0 : misses + 1;
    if (decoded !== k + 1) late.push(k);
  });
  return { messages: messages.length, late };
}

function jsmpegDecode(stream) {
  const decoded = [];
  const sink = { resize() {}, render(y) {
    const codedWidth = (width + 15) & ~15, plane = new Uint8Array(width * height);
    for (let row = 0; row < height; row++) plane.set(y.subarray(row * codedWidth, row * codedWidth + width), row * width);
    decoded.push(plane);
  } };
  const demuxer = new JSMpeg.Demuxer.TS({});
  const video = new JSMpeg.Decoder.MPEG1Video({ streaming: true, decodeFirstFrame: false, videoBufferSize: 16 << 20 });
  demuxer.connect(JSMpeg.Demuxer.TS.STREAM.VIDEO_1, video);
  video.connect(sink);
  demuxer.write(stream.buffer.slice(stream.byteOffset, stream.byteOffset + stream.byteLength));
  // findStartCode gives up once after a sequence or GOP header (see web/app.js): keep calling.
  for (let misses = 0; decoded.length < frames && misses < 4;) misses = video.decode() ? 0 : misses + 1;
  return decoded;
}

function measure(name, qscale, cbrBitrate = 0) {
  const dir = path.join(workDir, name);
  mkdirSync(dir, { recursive: true });
  const lines = execFileSync(fixture, [dir, String(frames), String(gop), String(qscale), String(width), String(height),
                                       String(cbrBitrate)], { encoding: 'utf8' }).trim().split('\n');
  const repeated = lines.filter((l) => / repeated 1 /.test(l)).length;
  const plane = (buffer, f) => buffer.subarray(f * width * height, (f + 1) * width * height);
  const reconstruction = readFileSync(path.join(dir, 'reconstruction.y'));
  const ffmpeg = readFileSync(path.join(dir, 'ffmpeg.y'));
  const stream = readFileSync(path.join(dir, 'stream.ts'));
  const result = {};
  for (const [variant, method] of [['stock', stock], ['corrected', corrected]]) {
    JSMpeg.BitBuffer.prototype.nextBytesAreStartCode = method;
    const decoded = jsmpegDecode(stream);
    const againstFfmpeg = decoded.map((p, f) => psnr(plane(ffmpeg, f), p));
    const againstOurs = decoded.map((p, f) => psnr(plane(reconstruction, f), p));
    const worstAt = (values, k) => Math.min(...values.filter((_, f) => f % gop === k));
    result[variant] = {
      decoded: decoded.length, worst: Math.min(...againstFfmpeg),
      byPosition: Array.from({ length: gop }, (_, k) => ({ k, ffmpeg: worstAt(againstFfmpeg, k), ours: worstAt(againstOurs, k) })),
    };
  }
  JSMpeg.BitBuffer.prototype.nextBytesAreStartCode = stock;
  return { repeated, live: picturesDecodedLate(stream), ...result };
}

const cases = [
  { name: 'q4', label: 'qscale 4', qscale: 4 },
  { name: 'q16', label: 'qscale 16', qscale: 16 },
  { name: 'cbr-starved', label: 'CBR 70 kbit/s (repeated pictures)', qscale: 16, cbr: 70000, repeats: true },
  { name: 'cbr-generous', label: 'CBR 8 Mbit/s (VBV stuffing)', qscale: 4, cbr: 8000000 },
];
for (const c of cases) {
  const r = measure(c.name, c.qscale, c.cbr);
  console.log(`${c.label}, GOP ${gop}, ${width}x${height}, ${frames} frames` + (c.cbr ? `, ${r.repeated} repeated` : '') + ':');
  const shown = r.stock.byPosition.filter((p) => p.k === 0 || p.k === 1 || p.k % 5 === 4 || p.k === gop - 1);
  console.log('  GOP position                 ' + shown.map((p) => String(p.k).padStart(6)).join(''));
  console.log('  stock JSMpeg vs FFmpeg, dB   ' + shown.map((p) => p.ffmpeg.toFixed(1).padStart(6)).join(''));
  console.log('  stock JSMpeg vs encoder, dB  ' + shown.map((p) => p.ours.toFixed(1).padStart(6)).join(''));
  console.log('  corrected vs FFmpeg, dB      ' +
              shown.map((p) => r.corrected.byPosition[p.k].ffmpeg.toFixed(1).padStart(6)).join(''));
  check(r.stock.decoded === frames, `stock JSMpeg decodes every picture (${c.label})`, `${r.stock.decoded} of ${frames}`);
  check(r.stock.worst >= kFloor, `stock JSMpeg matches FFmpeg (${c.label})`, `worst ${r.stock.worst.toFixed(1)} dB >= ${kFloor}`);
  check(r.live.messages === frames && r.live.late.length === 0, `stock JSMpeg decodes each picture as its message arrives (${c.label})`,
        `${r.live.messages} messages, late: [${r.live.late.join(', ')}]`);
  if (c.repeats) check(r.repeated > 0, 'the starved stream has repeated pictures', `${r.repeated}`);
}
if (failures) process.exit(1);
console.log('all interoperability checks passed');
