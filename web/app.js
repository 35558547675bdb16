// The page's side of r2m serve: one WebSocket carries binary MPEG-TS frames and JSON stats
// from the server, and JSON camera moves, acknowledgements and the display gamma back.
// JSMpeg's parts are used directly (TS demuxer -> MPEG-1 decoder -> 2D canvas) so that every
// frame is decoded as soon as it arrives instead of on the player's animation clock.
//
// A connection that closes (the server restarted, the session failed, the server was full) is
// opened again after 1 s, doubling up to 10 s while it keeps failing; the status line says why.
//
// URL options: ?token=T (when the server wants one; the server also sets it as a cookie),
// ?throttle_kbps=K simulates a link of K kbit/s by acknowledging each frame only when it would
// have arrived over such a link.
(function () {
  'use strict';
  const parameters = new URLSearchParams(location.search);
  const token = parameters.get('token');
  const throttleKbps = Number(parameters.get('throttle_kbps') || 0);
  const canvas = document.getElementById('video');
  const status = document.getElementById('status');
  const show = (id, text) => { document.getElementById(id).textContent = text; };

  // What the tests read. keyToScreen: ms from a camera move (key or drag) to the first frame
  // shown that includes it.
  const state = window.r2m = { framesDecoded: 0, lastStats: null, recentStats: [], errors: [], connected: false, closed: null,
                               hello: null, connections: 0, keyToScreen: [], bytesReceived: 0 };

  const renderer = new JSMpeg.Renderer.Canvas2D({ canvas });
  let demuxer = null, video = null;
  // Each connection is a new session whose stream starts with its own sequence header.
  function newDecoder() {
    demuxer = new JSMpeg.Demuxer.TS({});
    video = new JSMpeg.Decoder.MPEG1Video({ streaming: true, decodeFirstFrame: false, videoBufferSize: 4 << 20 });
    demuxer.connect(JSMpeg.Demuxer.TS.STREAM.VIDEO_1, video);
    video.connect(renderer);
  }

  // JSMpeg's findStartCode gives up (returns false) on the first start code that is not a
  // picture's, e.g. after a sequence or GOP header, and succeeds on the next call: so call it
  // until the buffer is used up, not until the first false.
  function decodeAvailable() {
    let decoded = 0;
    for (let attempt = 0; attempt < 16; attempt++) {
      if (video.decode()) { decoded++; continue; }
      const bits = video.bits;
      if (!bits || (bits.index >> 3) >= bits.byteLength) break;
    }
    return decoded;
  }

  // Browsers show sRGB; its transfer curve is close to a 2.2 power law. The threshold model is
  // built with it, so it goes with the upgrade request.
  const displayGamma = 2.2;
  const url = (location.protocol === 'https:' ? 'wss://' : 'ws://') + location.host + '/stream?gamma=' + displayGamma +
              (token ? '&token=' + encodeURIComponent(token) : '');
  let socket = null, retryMs = 1000, lastError = '';
  let decodedSinceStats = 0, bytesSinceStats = 0, linkFreeAt = 0;
  let cameraSeq = 0;
  const pendingMoves = [];  // {seq, at} of camera moves not yet on screen

  function sendJson(message) {
    if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(message));
  }
  state.send = sendJson;  // for tests that steer the camera without input events
  function sendCamera(move) {
    cameraSeq++;
    pendingMoves.push({ seq: cameraSeq, at: performance.now() });
    if (pendingMoves.length > 100) pendingMoves.shift();
    sendJson(Object.assign({ type: 'camera', seq: cameraSeq }, move));
  }
  state.sendCamera = sendCamera;

  function connect() {
    newDecoder();
    lastError = '';
    linkFreeAt = 0;
    socket = new WebSocket(url);
    socket.binaryType = 'arraybuffer';
    socket.onopen = () => {
      state.connected = true;
      state.connections++;
      retryMs = 1000;
      status.textContent = 'connected';
      sendJson({ type: 'display', gamma: displayGamma });
    };
    socket.onclose = (event) => {
      state.connected = false;
      state.closed = { code: event.code, reason: event.reason };
      const why = lastError || event.reason || 'the connection closed';
      status.textContent = `disconnected (${event.code}): ${why} — reconnecting in ${(retryMs / 1000).toFixed(0)} s`;
      setTimeout(connect, retryMs);
      retryMs = Math.min(10000, retryMs * 2);
    };
    socket.onmessage = onMessage;
  }

  function onMessage(event) {
    if (typeof event.data !== 'string') {
      bytesSinceStats += event.data.byteLength;
      state.bytesReceived += event.data.byteLength;
      demuxer.write(event.data);
      decodedSinceStats += decodeAvailable();
      return;
    }
    let message;
    try { message = JSON.parse(event.data); } catch (e) { return; }
    if (message.type === 'hello') { state.hello = message; return; }
    if (message.type === 'error') {
      state.errors.push(message.message);
      if (message.fatal !== false) lastError = message.message;
      status.textContent = message.message;
      return;
    }
    if (message.type !== 'stats') return;
    const now = performance.now();
    state.lastStats = message;
    state.recentStats.push(Object.assign({ at: now }, message));
    if (state.recentStats.length > 3000) state.recentStats.shift();
    state.framesDecoded += decodedSinceStats;
    // The frame these stats follow is on the canvas now: the moves its camera includes arrived.
    while (pendingMoves.length && pendingMoves[0].seq <= message.camera_seq) {
      state.keyToScreen.push(now - pendingMoves.shift().at);
      if (state.keyToScreen.length > 1000) state.keyToScreen.shift();
    }
    const frame = message.frame, bytes = bytesSinceStats;
    decodedSinceStats = 0; bytesSinceStats = 0;
    const ack = () => sendJson({ type: 'ack', frame });
    if (throttleKbps > 0) {
      linkFreeAt = Math.max(now, linkFreeAt) + bytes * 8 / throttleKbps;  // ms at K kbit/s
      setTimeout(ack, linkFreeAt - now);
    } else {
      ack();
    }
    const kbps = (bps) => (bps / 1000).toFixed(0);
    show('bitrate', kbps(message.bitrate_target) + ' / ' + kbps(message.delivery_bps) + ' kbit/s');
    show('link', (message.link_bps > 0 ? kbps(message.link_bps) + ' kbit/s' : 'not the bottleneck') + ' / ' +
         message.queue_ms.toFixed(0) + ' ms');
    show('qscale', message.qscale + (message.repeated ? ' (repeat)' : ''));
    show('threshold', message.mean_threshold !== undefined ? message.mean_threshold.toFixed(4) : 'n/a (no threshold map yet)');
    show('frame_time', message.frame_ms.toFixed(1) + ' ms' +
         (message.lightcut_ms !== undefined ? ' (lightcuts ' + message.lightcut_ms.toFixed(1) + ' ms)' : ''));
    show('latency', message.latency_ms.toFixed(0) + ' ms');
    const recent = state.keyToScreen.slice(-20).sort((a, b) => a - b);
    if (recent.length) show('key_to_screen', recent[recent.length >> 1].toFixed(0) + ' ms');
    show('frames', state.framesDecoded);
  }

  // Camera control. Small messages; the server bounds each step.
  let dragging = null;
  canvas.addEventListener('mousedown', (e) => { dragging = { x: e.clientX, y: e.clientY }; canvas.focus(); });
  window.addEventListener('mouseup', () => { dragging = null; });
  window.addEventListener('mousemove', (e) => {
    if (!dragging) return;
    const dx = e.clientX - dragging.x, dy = e.clientY - dragging.y;
    dragging = { x: e.clientX, y: e.clientY };
    const clamp = (v) => Math.max(-1, Math.min(1, v));
    sendCamera({ op: 'orbit', yaw: clamp(-dx * 0.005), pitch: clamp(dy * 0.005) });
  });
  const step = 0.02, turn = 0.05;
  const keys = {
    KeyW: { op: 'walk', forward: step }, KeyS: { op: 'walk', forward: -step },
    KeyA: { op: 'walk', right: -step }, KeyD: { op: 'walk', right: step },
    KeyQ: { op: 'walk', up: -step }, KeyE: { op: 'walk', up: step },
    ArrowLeft: { op: 'look', yaw: -turn }, ArrowRight: { op: 'look', yaw: turn },
    ArrowUp: { op: 'look', pitch: turn }, ArrowDown: { op: 'look', pitch: -turn },
  };
  window.addEventListener('keydown', (e) => {
    const move = keys[e.code];
    if (!move) return;
    e.preventDefault();
    sendCamera(move);
  });

  connect();
})();
