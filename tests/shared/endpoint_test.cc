#include "facecast/shared/endpoint.h"

#include <gtest/gtest.h>

namespace facecast {
namespace {

TEST(Endpoint, ParsesTheThreeHostFormsAndPrintsThemBack) {
  struct Case {
    const char* text;
    const char* host;
    int port;
    bool ipv6;
    const char* printed;
  };
  for (const Case& c : {
           Case{"127.0.0.1:40000", "127.0.0.1", 40000, false, "127.0.0.1:40000"},
           Case{"0.0.0.0:1", "0.0.0.0", 1, false, "0.0.0.0:1"},
           Case{"localhost:65535", "127.0.0.1", 65535, false, "127.0.0.1:65535"},
           Case{"[::1]:9", "::1", 9, true, "[::1]:9"},
           Case{"[::]:40000", "::", 40000, true, "[::]:40000"},
       }) {
    Result<Endpoint> e = ParseHostPort(c.text);
    ASSERT_TRUE(e.ok()) << c.text << ": " << e.message();
    EXPECT_EQ(e->host, c.host);
    EXPECT_EQ(e->port, c.port);
    EXPECT_EQ(e->ipv6, c.ipv6);
    EXPECT_EQ(e->ToString(), c.printed);
    // What it prints parses to the same endpoint.
    Result<Endpoint> again = ParseHostPort(e->ToString());
    ASSERT_TRUE(again.ok());
    EXPECT_EQ(again->host, e->host);
    EXPECT_EQ(again->port, e->port);
  }
}

TEST(Endpoint, RefusesWhatItCannotReadSayingWhatItExpected) {
  struct Case {
    const char* text;
    const char* expect;
  };
  for (const Case& c : {
           Case{"", "expected HOST:PORT"},
           Case{"127.0.0.1", "expected HOST:PORT"},
           Case{":40000", "expected HOST:PORT"},
           Case{"HOST:41700", "expected HOST:PORT"},  // Host names are not resolved.
           Case{"example.org:80", "expected HOST:PORT"},
           Case{"::1:9", "expected HOST:PORT"},  // IPv6 must be bracketed.
           Case{"[::1]9", "expected HOST:PORT"},
           Case{"[127.0.0.1]:9", "expected HOST:PORT"},
           Case{"256.0.0.1:9", "expected HOST:PORT"},
           Case{"127.0.0.1:0", "expected a port in 1..65535"},
           Case{"127.0.0.1:65536", "expected a port in 1..65535"},
           Case{"127.0.0.1:-1", "expected a port"},
           Case{"127.0.0.1:9x", "expected a port"},
           Case{"127.0.0.1:", "expected a port"},
       }) {
    Result<Endpoint> e = ParseHostPort(c.text);
    ASSERT_FALSE(e.ok()) << "'" << c.text << "' was accepted";
    EXPECT_NE(e.message().find(c.expect), std::string::npos) << c.text << ": " << e.message();
    EXPECT_NE(e.message().find(std::string("'") + c.text + "'"), std::string::npos)
        << "the message quotes the input: " << e.message();
  }
}

TEST(Endpoint, PortZeroOnlyWhereTheCallerAllowsIt) {
  EXPECT_FALSE(ParseHostPort("127.0.0.1:0").ok());
  Result<Endpoint> any = ParseHostPort("127.0.0.1:0", PortZero::kAllowed);
  ASSERT_TRUE(any.ok()) << any.message();
  EXPECT_EQ(any->port, 0);
  EXPECT_NE(ParseHostPort("127.0.0.1:x", PortZero::kAllowed).message().find("0..65535"),
            std::string::npos);
}

}  // namespace
}  // namespace facecast
