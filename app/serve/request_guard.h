#pragma once
// Which HTTP requests r2m serve answers (server.h has the threat model): the Host header must
// name this server, a WebSocket's Origin must be its own page, and with --token a request
// must carry the token, in the query or in the cookie that a page request with the token set.
// Pure functions of the request's text and the connection's local address, so that they are
// tested without sockets.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace r2m::serve {

struct HostName {
  std::string name;  // lower case; an IPv6 literal without its brackets
  std::optional<unsigned short> port;
};
// "name", "name:port", "[v6]" or "[v6]:port"; nullopt when malformed.
std::optional<HostName> parse_host(std::string_view text);

struct LocalAddress {
  std::string address;  // the IP literal the connection reached (IPv6 without brackets)
  bool loopback = false;
  unsigned short port = 0;
};

// The Host header names the address the connection reached (or `localhost` when that is a
// loopback address) at its port, or an `allowed` entry ("name": any port; "name:port").
// Anything else, in particular a DNS name that an attacker's page pointed at this machine, is
// refused.
bool host_allowed(std::string_view host_header, const LocalAddress& local, const std::vector<std::string>& allowed);

// A browser's WebSocket Origin must be the page this Host served (http, or https behind a
// TLS proxy). Non-browser clients send none, which the caller allows.
bool origin_matches_host(std::string_view origin, std::string_view host_header);

// The value of `key` in a request target's query ("" when absent).
std::string query_value(std::string_view target, std::string_view key);
// The value of cookie `name` in a Cookie header ("" when absent).
std::string cookie_value(std::string_view cookie_header, std::string_view name);

// Constant-time comparison: a token check should not leak how many characters matched.
bool same_token(std::string_view a, std::string_view b);
// Tokens travel unescaped in URLs and cookies: letters, digits and -._~ only.
bool token_is_well_formed(std::string_view token);
// The cookie carrying the token; named by the port, since browsers share cookies between the
// ports of one host.
std::string token_cookie_name(unsigned short port);

}  // namespace r2m::serve
