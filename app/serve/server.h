#pragma once
// r2m serve: an HTTP server for one page (web/) and a WebSocket endpoint (/stream) through which
// each browser gets its own rendering session (session.h).
//
// Built on Boost.Beast (Debian libboost-dev, header-only over Boost.Asio): maintained with Boost,
// HTTP and WebSocket in one library with explicit message-size limits and no second event loop
// to embed; websocketpp is the alternative but is in maintenance mode and brings its own HTTP
// handling. One networking thread serves every connection; each session renders on its own
// thread (its pipeline on the shared oneTBB pool).
//
// Threat model. The server renders on this machine for whoever reaches its port, so it guards
// against: other machines (it binds to loopback unless --bind says otherwise, and warns when
// it listens elsewhere without a token); other web pages in the user's own browser, which may
// point a DNS name at 127.0.0.1 (DNS rebinding) or open a WebSocket to it — every request's
// Host must name the address the connection reached (or `localhost` on loopback) or an
// --allow-host entry, and the WebSocket's Origin must be this server's own page (non-browser
// clients send none); and misbehaving clients — a token (--token T: ?token=T on the page URL,
// which the page's response turns into an HttpOnly, SameSite=Strict cookie that every asset
// and the socket then carry), message size (read_message_max) and rate limits, malformed
// messages logged (rate-limited) and ignored, acknowledgements of frames not sent refused (they
// would lift the client's own pacing limit), and a client over --max-sessions refused with a
// clear message and close code 1013 (try again later). It does not encrypt: for anything
// beyond a trusted network put it behind a TLS reverse proxy (whose name goes in
// --allow-host) and use a token.
#include <filesystem>
#include <string>
#include <vector>

namespace r2m::serve {

struct ServerOptions {
  std::filesystem::path pipeline;   // the streaming pipeline YAML (its stream_* nodes are wired per session)
  std::filesystem::path web_root;   // web/ with index.html, app.js and node_modules
  std::string bind = "127.0.0.1";
  unsigned short port = 8080;       // 0: any free port (printed)
  int max_sessions = 4;
  std::string token;                // empty: none required
  std::vector<std::string> allowed_hosts;  // Host names (name or name:port) accepted besides the bound address
  int width = 0, height = 0;        // 0: the pipeline's resolution
  int threads = 0;                  // 0: all cores, for the sessions' pipelines
};

// Runs until SIGINT/SIGTERM; returns the exit code. Prints "listening on http://HOST:PORT/" on
// stdout (flushed) once ready, which scripts and tests wait for.
int run_server(const ServerOptions& options);

}  // namespace r2m::serve
