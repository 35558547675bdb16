// Corrections to JSMpeg (@cycjimmy/jsmpeg-player 7.0.0), applied after it loads; the page and
// tests/serve/jsmpeg_drift.mjs both run them.
//
// A slice ends where the next start code begins, after zero bits that pad to a whole byte.
// JSMpeg's BitBuffer.nextBytesAreStartCode only looks at the next whole byte: when a slice's
// last macroblock is shorter than the bits left in the current byte (a "motion compensated, not
// coded" macroblock is 5 to 7 bits), it takes the slice for ended and leaves that macroblock
// undecoded, showing whatever its frame buffer held before (measured: whole right-edge
// macroblocks off by ~100 code values at qscale 16). The slice has ended only if those bits are
// the zero padding too. Byte-aligned callers (the TS demuxer) see no change.
//
// Our encoder no longer writes such slices (it puts MPEG-1 macroblock stuffing before a short
// last macroblock; tests/serve/jsmpeg_interop.mjs decodes its streams with JSMpeg as shipped).
// The correction stays as a defence, for streams from elsewhere and for older servers.
(function (JSMpeg) {
  'use strict';
  JSMpeg.BitBuffer.prototype.nextBytesAreStartCode = function () {
    const next = (this.index + 7) >> 3;
    if (next >= this.byteLength) return true;
    if (!(this.bytes[next] === 0 && this.bytes[next + 1] === 0 && this.bytes[next + 2] === 1)) return false;
    const left = (8 - (this.index & 7)) & 7;
    return left === 0 || (this.bytes[this.index >> 3] & ((1 << left) - 1)) === 0;
  };
})(globalThis.JSMpeg);
