// What r2m serve's request guard admits: Host names, WebSocket origins, tokens and cookies.
#include "app/serve/request_guard.h"

#include <gtest/gtest.h>

namespace r2m::serve {
namespace {

const LocalAddress kLoopback{"127.0.0.1", true, 8080};

TEST(RequestGuard, HostMustNameTheAddressReachedOrAnAllowedName) {
  EXPECT_TRUE(host_allowed("127.0.0.1:8080", kLoopback, {}));
  EXPECT_TRUE(host_allowed("localhost:8080", kLoopback, {}));
  EXPECT_TRUE(host_allowed("LocalHost:8080", kLoopback, {}));
  // DNS rebinding: the attacker's name now resolves to this machine.
  EXPECT_FALSE(host_allowed("evil.example:8080", kLoopback, {}));
  EXPECT_FALSE(host_allowed("localhost.evil.example:8080", kLoopback, {}));
  EXPECT_FALSE(host_allowed("127.0.0.1:9999", kLoopback, {})) << "another port";
  EXPECT_FALSE(host_allowed("127.0.0.1", kLoopback, {})) << "no port is port 80";
  EXPECT_FALSE(host_allowed("", kLoopback, {}));
  EXPECT_FALSE(host_allowed("127.0.0.1:8080/x", kLoopback, {}));
  EXPECT_FALSE(host_allowed("127.0.0.1:80x", kLoopback, {}));
  // localhost only where the connection came in on loopback.
  const LocalAddress lan{"192.168.1.5", false, 8080};
  EXPECT_TRUE(host_allowed("192.168.1.5:8080", lan, {}));
  EXPECT_FALSE(host_allowed("localhost:8080", lan, {}));
  EXPECT_FALSE(host_allowed("127.0.0.1:8080", lan, {}));
  const LocalAddress v6{"::1", true, 8080};
  EXPECT_TRUE(host_allowed("[::1]:8080", v6, {}));
  EXPECT_FALSE(host_allowed("::1:8080", v6, {}));
  // A reverse proxy's name, on any port or on the one given.
  EXPECT_TRUE(host_allowed("render.example.org", kLoopback, {"render.example.org"}));
  EXPECT_TRUE(host_allowed("Render.Example.org:443", kLoopback, {"render.example.org"}));
  EXPECT_TRUE(host_allowed("render.example.org:8443", kLoopback, {"render.example.org:8443"}));
  EXPECT_FALSE(host_allowed("render.example.org:443", kLoopback, {"render.example.org:8443"}));
  EXPECT_FALSE(host_allowed("render.example.org", kLoopback, {"render.example.org:8443"}));
  EXPECT_FALSE(host_allowed("other.example.org", kLoopback, {"render.example.org"}));
}

TEST(RequestGuard, OriginMustBeThePageOfThisHost) {
  EXPECT_TRUE(origin_matches_host("http://127.0.0.1:8080", "127.0.0.1:8080"));
  EXPECT_TRUE(origin_matches_host("https://render.example.org", "render.example.org"));
  EXPECT_FALSE(origin_matches_host("http://evil.example:8080", "127.0.0.1:8080"));
  EXPECT_FALSE(origin_matches_host("null", "127.0.0.1:8080"));
}

TEST(RequestGuard, TokensAndCookies) {
  EXPECT_EQ(query_value("/stream?gamma=2.2&token=abc", "token"), "abc");
  EXPECT_EQ(query_value("/stream?tokens=abc", "token"), "");
  EXPECT_EQ(query_value("/", "token"), "");
  EXPECT_EQ(cookie_value("a=1; r2m_token_8080=secret; b=2", "r2m_token_8080"), "secret");
  EXPECT_EQ(cookie_value("r2m_token_8081=other", "r2m_token_8080"), "");
  EXPECT_EQ(token_cookie_name(8080), "r2m_token_8080");
  EXPECT_TRUE(same_token("secret", "secret"));
  EXPECT_FALSE(same_token("secret", "secreT"));
  EXPECT_FALSE(same_token("secret", "secret2"));
  EXPECT_TRUE(token_is_well_formed("a-B.c_9~"));
  EXPECT_FALSE(token_is_well_formed("a;b"));
  EXPECT_FALSE(token_is_well_formed("a b"));
  EXPECT_FALSE(token_is_well_formed(""));
}

}  // namespace
}  // namespace r2m::serve
