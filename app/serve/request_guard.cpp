#include "app/serve/request_guard.h"

#include <algorithm>
#include <cctype>
#include <charconv>

namespace r2m::serve {
namespace {

std::string lower(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

std::optional<unsigned short> parse_port(std::string_view text) {
  unsigned value = 0;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (error != std::errc{} || end != text.data() + text.size() || text.empty() || value == 0 || value > 65535)
    return std::nullopt;
  return static_cast<unsigned short>(value);
}

}  // namespace

std::optional<HostName> parse_host(std::string_view text) {
  HostName host;
  std::string_view rest;
  if (!text.empty() && text.front() == '[') {
    const auto close = text.find(']');
    if (close == std::string_view::npos || close == 1) return std::nullopt;
    host.name = lower(text.substr(1, close - 1));
    rest = text.substr(close + 1);
  } else {
    const auto colon = text.find(':');
    host.name = lower(text.substr(0, colon));
    rest = colon == std::string_view::npos ? std::string_view{} : text.substr(colon);
    if (host.name.empty()) return std::nullopt;
  }
  if (!rest.empty()) {
    if (rest.front() != ':') return std::nullopt;
    host.port = parse_port(rest.substr(1));
    if (!host.port) return std::nullopt;
  }
  for (char c : host.name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == ':' || c == '_')) return std::nullopt;
  return host;
}

bool host_allowed(std::string_view host_header, const LocalAddress& local, const std::vector<std::string>& allowed) {
  const auto host = parse_host(host_header);
  if (!host) return false;
  // A Host without a port names port 80.
  const unsigned short port = host->port.value_or(80);
  if (port == local.port && (host->name == lower(local.address) || (local.loopback && host->name == "localhost")))
    return true;
  for (const std::string& entry : allowed) {
    const auto wanted = parse_host(entry);
    if (wanted && wanted->name == host->name && (!wanted->port || wanted->port == host->port)) return true;
  }
  return false;
}

bool origin_matches_host(std::string_view origin, std::string_view host_header) {
  const std::string host = lower(host_header);
  const std::string given = lower(origin);
  return given == "http://" + host || given == "https://" + host;
}

std::string query_value(std::string_view target, std::string_view key) {
  const auto question = target.find('?');
  if (question == std::string_view::npos) return {};
  std::string_view query = target.substr(question + 1);
  while (!query.empty()) {
    const auto amp = query.find('&');
    const std::string_view pair = query.substr(0, amp);
    const auto eq = pair.find('=');
    if (pair.substr(0, eq) == key) return eq == std::string_view::npos ? "" : std::string(pair.substr(eq + 1));
    if (amp == std::string_view::npos) break;
    query.remove_prefix(amp + 1);
  }
  return {};
}

std::string cookie_value(std::string_view cookie_header, std::string_view name) {
  while (!cookie_header.empty()) {
    const auto semicolon = cookie_header.find(';');
    std::string_view pair = cookie_header.substr(0, semicolon);
    while (!pair.empty() && pair.front() == ' ') pair.remove_prefix(1);
    const auto eq = pair.find('=');
    if (eq != std::string_view::npos && pair.substr(0, eq) == name) return std::string(pair.substr(eq + 1));
    if (semicolon == std::string_view::npos) break;
    cookie_header.remove_prefix(semicolon + 1);
  }
  return {};
}

bool same_token(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  unsigned char difference = 0;
  for (std::size_t i = 0; i < a.size(); ++i) difference |= static_cast<unsigned char>(a[i] ^ b[i]);
  return difference == 0;
}

bool token_is_well_formed(std::string_view token) {
  return !token.empty() && std::all_of(token.begin(), token.end(), [](unsigned char c) {
    return std::isalnum(c) || c == '-' || c == '.' || c == '_' || c == '~';
  });
}

std::string token_cookie_name(unsigned short port) { return "r2m_token_" + std::to_string(port); }

}  // namespace r2m::serve
