#include "app/serve/server.h"

#include <atomic>
#include <csignal>
#include <malloc.h>
#include <cstdlib>
#include <deque>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <thread>

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/signal_set.hpp>
#include <boost/asio/strand.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "app/serve/request_guard.h"
#include "app/serve/session.h"
#include "graph/diagnostics.h"

namespace r2m::serve {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;

constexpr std::size_t kMaxClientMessageBytes = 4096;
constexpr std::size_t kMaxRequestBytes = 16 * 1024;
constexpr std::size_t kMaxQueuedBytes = 64 * 1024 * 1024;

struct ServerState {
  ServerOptions options;
  unsigned short port = 0;  // the one listened on
  std::atomic<int> next_session_id{1};
  std::atomic<int> active{0};  // connections holding a session
};

std::string_view path_of(std::string_view target) { return target.substr(0, target.find('?')); }

std::string error_message(const std::string& why, bool fatal) {
  return nlohmann::json{{"type", "error"}, {"fatal", fatal}, {"message", why}}.dump();
}

class StreamConnection : public std::enable_shared_from_this<StreamConnection> {
 public:
  StreamConnection(tcp::socket&& socket, ServerState& state) : ws_(std::move(socket)), state_(state) {}

  ~StreamConnection() { release_session(); }

  void accept(http::request<http::string_body> request) {
    // The page's display gamma comes with the upgrade (?gamma=g): the threshold model is set up
    // with it when the session's pipeline is built, before any message could arrive.
    const std::string gamma = query_value(std::string(request.target()), "gamma");
    char* end = nullptr;
    const double value = gamma.empty() ? 0.0 : std::strtod(gamma.c_str(), &end);
    if (end && *end == '\0' && value >= 1.0 && value <= 3.0) display_gamma_ = value;
    ws_.read_message_max(kMaxClientMessageBytes);
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.async_accept(request, beast::bind_front_handler(&StreamConnection::on_accept, shared_from_this()));
  }

 private:
  void on_accept(beast::error_code error) {
    if (error) return;
    if (state_.active.fetch_add(1) >= state_.options.max_sessions) {
      state_.active.fetch_sub(1);
      refuse(fmt::format("the server is full: {} sessions are active (--max-sessions {}); try again later",
                         state_.options.max_sessions, state_.options.max_sessions));
      return;
    }
    holds_slot_ = true;
    const int id = state_.next_session_id++;
    std::weak_ptr<StreamConnection> weak = shared_from_this();
    auto executor = ws_.get_executor();
    try {
      SessionSettings settings;
      settings.pipeline = state_.options.pipeline;
      settings.width = state_.options.width;
      settings.height = state_.options.height;
      settings.threads = state_.options.threads;
      settings.display_gamma = display_gamma_;
      session_ = std::make_shared<Session>(
          id, settings,
          [weak, executor](std::string message, bool binary) {
            net::post(executor, [weak, message = std::move(message), binary]() mutable {
              if (auto self = weak.lock()) self->send(std::move(message), binary);
            });
          },
          [weak, executor](std::string why) {
            net::post(executor, [weak, why = std::move(why)]() {
              if (auto self = weak.lock()) self->end_failed_session(why);
            });
          });
      session_->start();
    } catch (const std::exception& e) {
      spdlog::error("session {} could not start: {}", id, e.what());
      release_session();
      refuse(fmt::format("the session could not start: {}", e.what()));
      return;
    }
    spdlog::info("session {} started ({} active)", id, state_.active.load());
    read();
  }

  void refuse(const std::string& why) {
    auto self = shared_from_this();
    auto text = std::make_shared<std::string>(error_message(why, true));
    ws_.text(true);
    ws_.async_write(net::buffer(*text), [self, text](beast::error_code, std::size_t) {
      self->ws_.async_close(websocket::close_reason(websocket::close_code::try_again_later, "server full or failed"),
                            [self](beast::error_code) {});
    });
  }

 public:
  // The session's pipeline failed: the page hears why, then the connection closes with 1011
  // (internal error), once what was queued before has gone out; the slot is freed at once.
  void end_failed_session(const std::string& why) {
    if (!session_) return;
    spdlog::warn("session {} failed; closing its connection", session_->id());
    release_session();
    queue_.push_back({std::make_shared<std::string>(error_message("the session failed: " + why, true)), false});
    close_after_queue_ = true;
    if (!writing_) write_next();
  }

 private:
  void read() { ws_.async_read(buffer_, beast::bind_front_handler(&StreamConnection::on_read, shared_from_this())); }

  void on_read(beast::error_code error, std::size_t) {
    if (error) {
      // Closed, failed, or a message over read_message_max (Beast fails the read with
      // message_too_big and closes with code 1009): the session ends either way.
      if (error != websocket::error::closed)
        spdlog::info("session {}: connection ended: {}", session_ ? session_->id() : 0, error.message());
      release_session();
      return;
    }
    if (ws_.got_text() && session_) {
      session_->handle_message(beast::buffers_to_string(buffer_.data()));
    } else if (session_) {
      session_->handle_message("<binary>");  // counted and ignored as malformed
    }
    buffer_.consume(buffer_.size());
    read();
  }

  void send(std::string message, bool binary) {
    if (!session_ || close_after_queue_) return;
    queued_bytes_ += message.size();
    if (queued_bytes_ > kMaxQueuedBytes) {
      spdlog::warn("session {}: send queue over {} MB, closing", session_->id(), kMaxQueuedBytes >> 20);
      release_session();
      ws_.async_close(websocket::close_code::policy_error, [self = shared_from_this()](beast::error_code) {});
      return;
    }
    queue_.push_back({std::make_shared<std::string>(std::move(message)), binary});
    if (queue_.size() == 1) write_next();
  }

  void write_next() {
    if (queue_.empty()) {
      if (close_after_queue_ && !closing_) {
        closing_ = true;
        ws_.async_close(websocket::close_reason(websocket::close_code::internal_error, "session failed"),
                        [self = shared_from_this()](beast::error_code) {});
      }
      return;
    }
    writing_ = true;
    ws_.binary(queue_.front().second);
    ws_.async_write(net::buffer(*queue_.front().first),
                    beast::bind_front_handler(&StreamConnection::on_write, shared_from_this()));
  }

  void on_write(beast::error_code error, std::size_t) {
    writing_ = false;
    queued_bytes_ -= std::min(queued_bytes_, queue_.front().first->size());
    queue_.pop_front();
    if (error) {
      release_session();
      return;
    }
    write_next();
  }

  // Ends the session off the network thread (joining its pipeline takes up to a frame) and
  // frees its slot once its memory is gone.
  void release_session() {
    if (session_) {
      std::thread([session = std::move(session_), &state = state_]() mutable {
        session->stop();
        session.reset();
        // glibc keeps freed arenas mapped; hand the session's frames back to the system so
        // the server returns to its idle footprint (tests/serve checks it).
        malloc_trim(0);
        state.active.fetch_sub(1);
      }).detach();
      holds_slot_ = false;
    } else if (holds_slot_) {
      holds_slot_ = false;
      state_.active.fetch_sub(1);
    }
    // The message being written must outlive its async_write: on_write drops it.
    queue_.erase(writing_ ? std::next(queue_.begin()) : queue_.begin(), queue_.end());
    queued_bytes_ = queue_.empty() ? 0 : queue_.front().first->size();
  }

  websocket::stream<beast::tcp_stream> ws_;
  ServerState& state_;
  beast::flat_buffer buffer_;
  std::shared_ptr<Session> session_;
  double display_gamma_ = 0;  // 0: the pipeline's
  bool holds_slot_ = false;
  std::deque<std::pair<std::shared_ptr<std::string>, bool>> queue_;
  std::size_t queued_bytes_ = 0;
  bool writing_ = false;  // an async_write of queue_.front() is pending
  bool close_after_queue_ = false, closing_ = false;
};

class HttpConnection : public std::enable_shared_from_this<HttpConnection> {
 public:
  HttpConnection(tcp::socket&& socket, ServerState& state) : stream_(std::move(socket)), state_(state) {}

  void start() { read(); }

 private:
  void read() {
    parser_.emplace();
    parser_->header_limit(kMaxRequestBytes);
    parser_->body_limit(kMaxRequestBytes);
    stream_.expires_after(std::chrono::seconds(30));
    http::async_read(stream_, buffer_, *parser_, beast::bind_front_handler(&HttpConnection::on_read, shared_from_this()));
  }

  void on_read(beast::error_code error, std::size_t) {
    if (error) return;
    http::request<http::string_body> request = parser_->release();
    const std::string target(request.target());
    // Every request, page, asset or socket, must name this server (DNS rebinding).
    const std::string host(request[http::field::host]);
    beast::error_code local_error;
    const tcp::endpoint local = stream_.socket().local_endpoint(local_error);
    if (local_error) return;
    const LocalAddress reached{local.address().to_string(), local.address().is_loopback(), local.port()};
    if (!host_allowed(host, reached, state_.options.allowed_hosts)) {
      if (refused_hosts_logged_++ < 4) spdlog::warn("refused a request for Host '{}'", host);
      return respond(request, http::status::forbidden,
                     fmt::format("Host '{}' is not this server's address (r2m serve --allow-host NAME admits a name)\n", host));
    }
    const std::string& token = state_.options.token;
    const bool query_token_ok = !token.empty() && same_token(query_value(target, "token"), token);
    const bool token_ok = token.empty() || query_token_ok ||
                          same_token(cookie_value(std::string(request[http::field::cookie]), token_cookie_name(state_.port)), token);
    if (websocket::is_upgrade(request)) {
      if (path_of(target) != "/stream") return respond(request, http::status::not_found, "no such endpoint\n");
      if (!token_ok) return respond(request, http::status::forbidden, "a valid ?token= is required\n");
      const auto origin = request.find(http::field::origin);
      if (origin != request.end() && !origin_matches_host(std::string(origin->value()), host)) {
        spdlog::warn("refused a WebSocket from origin '{}'", std::string(origin->value()));
        return respond(request, http::status::forbidden, "cross-origin WebSocket refused\n");
      }
      stream_.expires_never();
      std::make_shared<StreamConnection>(stream_.release_socket(), state_)->accept(std::move(request));
      return;
    }
    if (request.method() != http::verb::get && request.method() != http::verb::head)
      return respond(request, http::status::method_not_allowed, "GET only\n");
    if (!token_ok) return respond(request, http::status::forbidden, "a valid ?token= is required\n");
    // Browsers ask for it unprompted; an empty answer keeps their consoles free of a 404.
    if (path_of(target) == "/favicon.ico") return respond(request, http::status::no_content, "");
    // A fixed map, not a file system walk: nothing else under web/ is reachable.
    static const std::map<std::string, std::pair<std::string, std::string>, std::less<>> files = {
        {"/", {"index.html", "text/html; charset=utf-8"}},
        {"/index.html", {"index.html", "text/html; charset=utf-8"}},
        {"/app.js", {"app.js", "text/javascript; charset=utf-8"}},
        {"/jsmpeg-fixes.js", {"jsmpeg-fixes.js", "text/javascript; charset=utf-8"}},
        {"/jsmpeg.js", {"node_modules/@cycjimmy/jsmpeg-player/dist/jsmpeg-player.umd.min.js",
                        "text/javascript; charset=utf-8"}}};
    const auto file = files.find(path_of(target));
    if (file == files.end()) return respond(request, http::status::not_found, "not found\n");
    std::ifstream in(state_.options.web_root / file->second.first, std::ios::binary);
    if (!in)
      return respond(request, http::status::internal_server_error,
                     fmt::format("{} is missing: run ./r2m (it runs npm install in web/)\n", file->second.first));
    std::ostringstream body;
    body << in.rdbuf();
    // The page's URL has the token; the scripts it loads and its socket do not need it in
    // theirs: the cookie carries it. HttpOnly (no script reads it), SameSite=Strict (no other
    // site's page sends it).
    std::string cookie;
    if (query_token_ok)
      cookie = fmt::format("{}={}; Path=/; HttpOnly; SameSite=Strict", token_cookie_name(state_.port), token);
    respond(request, http::status::ok, body.str(), file->second.second, cookie);
  }

  void respond(const http::request<http::string_body>& request, http::status status, std::string body,
               const std::string& type = "text/plain; charset=utf-8", const std::string& cookie = {}) {
    auto response = std::make_shared<http::response<http::string_body>>(status, request.version());
    response->set(http::field::server, "r2m serve");
    response->set(http::field::content_type, type);
    response->set(http::field::cache_control, "no-store");
    if (!cookie.empty()) response->set(http::field::set_cookie, cookie);
    response->keep_alive(request.keep_alive());
    response->body() = request.method() == http::verb::head ? "" : std::move(body);
    response->prepare_payload();
    http::async_write(stream_, *response, [self = shared_from_this(), response](beast::error_code error, std::size_t) {
      if (!error && response->keep_alive()) self->read();
    });
  }

  beast::tcp_stream stream_;
  ServerState& state_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  int refused_hosts_logged_ = 0;
};

class Listener : public std::enable_shared_from_this<Listener> {
 public:
  Listener(net::io_context& io, tcp::endpoint endpoint, ServerState& state) : acceptor_(io), state_(state) {
    acceptor_.open(endpoint.protocol());
    acceptor_.set_option(net::socket_base::reuse_address(true));
    acceptor_.bind(endpoint);
    acceptor_.listen(net::socket_base::max_listen_connections);
  }
  unsigned short port() const { return acceptor_.local_endpoint().port(); }
  void accept() {
    acceptor_.async_accept(net::make_strand(acceptor_.get_executor()), [self = shared_from_this()](beast::error_code error, tcp::socket socket) {
      if (!error) std::make_shared<HttpConnection>(std::move(socket), self->state_)->start();
      self->accept();
    });
  }

 private:
  tcp::acceptor acceptor_;
  ServerState& state_;
};

}  // namespace

int run_server(const ServerOptions& options) {
  ServerState state;
  state.options = options;
  {
    // Fail before listening when the pipeline cannot make a session.
    Session probe(0, SessionSettings{options.pipeline, options.width, options.height, options.threads}, [](std::string, bool) {});
  }
  // A single networking thread: every connection's handlers run on it in turn, so no strand
  // juggling is needed between a connection's reads, writes and posted frames.
  net::io_context io(1);
  beast::error_code error;
  const auto address = net::ip::make_address(options.bind, error);
  if (error) throw std::invalid_argument(fmt::format("--bind {}: not an IP address", options.bind));
  if (!options.token.empty() && !token_is_well_formed(options.token))
    throw std::invalid_argument("--token: use letters, digits and -._~ only (it travels unescaped in URLs and cookies)");
  for (const std::string& name : options.allowed_hosts)
    if (!parse_host(name)) throw std::invalid_argument(fmt::format("--allow-host {}: not a host name or name:port", name));
  auto listener = std::make_shared<Listener>(io, tcp::endpoint(address, options.port), state);
  state.port = listener->port();
  listener->accept();
  if (!address.is_loopback())
    spdlog::warn("listening on {}: reachable from other machines{}", options.bind,
                 options.token.empty() ? " without a token (--token)" : "");
  std::cout << fmt::format("listening on http://{}:{}/", options.bind, listener->port()) << std::endl;
  net::signal_set signals(io, SIGINT, SIGTERM);
  signals.async_wait([&](beast::error_code, int) { io.stop(); });
  io.run();
  spdlog::info("stopping: {} sessions to end", state.active.load());
  return 0;
}

}  // namespace r2m::serve
