// facecast-token: issues a connect token from the shared key (what a session host's back end
// calls).
//   facecast-token --key KEY_FILE --server HOST:PORT --session NAME --participant ID
//                  --role publish|subscribe [--ttl SECONDS] --out TOKEN_FILE
//   facecast-token --generate-key KEY_FILE
//   facecast-token serve --listen HOST:PORT --key KEY_FILE --directory redis://HOST:PORT[/DB]
//                        [--auth-key FILE | --allow CIDR ...] [--ttl SECONDS] [--timeout SECONDS]
#include <atomic>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "facecast/protocol/token.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/flags.h"
#include "facecast/shared/log.h"
#include "token_service/token_service.h"

using namespace facecast;

namespace {

int Serve(int argc, char** argv) {
  server::TokenServiceOptions options;
  std::string key_path, auth_path;
  std::vector<std::string> allow;
  std::int64_t ttl = 3600, timeout = 2;
  FlagParser flags(
      "facecast-token serve",
      "--listen HOST:PORT --key KEY_FILE --directory redis://HOST:PORT[/DB] "
      "[--auth-key FILE | --allow CIDR ...] [--ttl SECONDS] [--timeout SECONDS]",
      "The token service: an HTTP API that hands out connect tokens for the server each session "
      "is assigned to in the session directory (Redis), putting new sessions, and those whose "
      "server died or drains, on the least-loaded live server. POST /v1/sessions/NAME/tokens "
      "{\"participant\": N, \"role\": \"publish\"|\"subscribe\"}; GET /v1/sessions/NAME; GET "
      "/healthz (server/README.md, \"Token service\"). Without --auth-key or --allow it serves "
      "loopback only. SIGINT/SIGTERM stop it.");
  flags.AddString("listen", &options.listen, "HOST:PORT", "TCP address (default 127.0.0.1:8080)");
  flags.AddString("key", &key_path, "KEY_FILE", "the servers' shared key", FlagParser::kRequired);
  flags.AddString("directory", &options.directory, "redis://HOST:PORT[/DB]",
                  "the session directory", FlagParser::kRequired);
  flags.AddString("auth-key", &auth_path, "FILE",
                  "require 'Authorization: Bearer HEX' with this key file's 64 hex digits");
  flags.AddStringList("allow", &allow, "CIDR", "accept requests only from these networks");
  flags.AddInt("ttl", &ttl, "SECONDS", "token lifetime (default 3600)");
  flags.AddInt("timeout", &timeout, "SECONDS",
               "member timeout in tokens: a client gives up a silent server after this and asks "
               "again (default 2)");
  flags.AddLogLevel();
  if (auto exit = flags.Parse(argc, argv, 2)) return *exit;
  if (!protocol::InitCrypto())
    return Fail("facecast-token serve", "libsodium failed to initialise");
  Result<protocol::Key> key = protocol::ReadKeyFile(key_path);
  if (!key.ok()) return Fail("facecast-token serve", key.message());
  options.key = *key;
  if (!auth_path.empty()) {
    Result<protocol::Key> auth = protocol::ReadKeyFile(auth_path);
    if (!auth.ok()) return Fail("facecast-token serve", "--auth-key: " + auth.message());
    options.has_auth_key = true;
    options.auth_key = *auth;
  }
  for (const std::string& a : allow) {
    Result<server::Cidr> cidr = server::ParseCidr(a);
    if (!cidr.ok()) return Fail("facecast-token serve", "--allow: " + cidr.message(), 2);
    options.allow.push_back(*cidr);
  }
  if (ttl < 1 || timeout < 1 || timeout > 3600)
    return Fail("facecast-token serve", "--ttl must be >= 1 and --timeout 1..3600", 2);
  options.ttl_s = static_cast<std::uint64_t>(ttl);
  options.timeout_s = static_cast<std::uint32_t>(timeout);
  Result<std::unique_ptr<server::TokenService>> service = server::TokenService::Create(options);
  if (!service.ok()) return Fail("facecast-token serve", service.message(), 2);
  // Signals on a thread of their own: the service's Stop() is not async-signal-safe.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGUSR1);  // Only to release the waiter when Run() ends by itself.
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::atomic<bool> signalled{false};
  std::thread waiter([&] {
    int signal = 0;
    sigwait(&set, &signal);
    if (signal == SIGUSR1) return;
    signalled = true;
    FACECAST_LOG_INFO("signal %d: stopping", signal);
    (*service)->Stop();
  });
  (*service)->Run();
  if (!signalled) pthread_kill(waiter.native_handle(), SIGUSR1);
  waiter.join();
  FACECAST_LOG_INFO("token service stopped: %llu tokens issued",
                    static_cast<unsigned long long>((*service)->tokens_issued()));
  return 0;
}

// --generate-key: a new random shared key, mode 0600.
int WriteNewKey(const std::string& path) {
  Status s = protocol::WriteKeyFile(path, protocol::RandomKey());
  if (!s.ok()) {
    return Fail("facecast-token", s.message());
  }
  std::fprintf(stderr, "facecast-token: wrote a new key to %s (mode 0600)\n", path.c_str());
  return 0;
}

// Issues the token of `request` with the key in `key_path` and writes it to `out`.
int IssueTokenFile(const protocol::TokenRequest& request, const std::string& key_path,
                   const std::string& out) {
  Result<protocol::Key> key = protocol::ReadKeyFile(key_path);
  if (!key.ok()) {
    return Fail("facecast-token", key.message());
  }
  Result<protocol::ConnectToken> token =
      protocol::IssueToken(request, *key, protocol::UnixNowSeconds());
  if (!token.ok()) {
    return Fail("facecast-token", token.message(), 2);
  }
  Status s = protocol::WriteTokenFile(out, *token);
  if (!s.ok()) {
    return Fail("facecast-token", s.message());
  }
  std::fprintf(stderr,
               "facecast-token: %s: session '%s' participant %u role %s for %s, expires in %lld "
               "s, key fingerprint %s (the server's start-up line shows its own)\n",
               out.c_str(), request.session_name.c_str(), request.participant_id,
               std::string(protocol::ToString(request.role)).c_str(),
               request.server_address.c_str(), static_cast<long long>(request.ttl_s),
               protocol::KeyFingerprint(*key).c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && std::strcmp(argv[1], "serve") == 0) return Serve(argc, argv);
  std::string key_path, server, session, role_word, out, generate;
  std::int64_t participant = 0, ttl = 3600, timeout = 5;
  FlagParser flags(
      "facecast-token",
      "--key KEY_FILE --server HOST:PORT --session NAME --participant ID "
      "--role publish|subscribe [--ttl SECONDS] --out TOKEN_FILE\n"
      "       facecast-token --generate-key KEY_FILE\n"
      "       facecast-token serve --help   (the token service: HTTP, session directory)",
      "Issues a connect token (a 384-byte file, owner-readable only) that lets one "
      "participant join one session on a Facecast server until it expires. Token layout: "
      "shared/PROTOCOL.md.");
  flags.AddString("generate-key", &generate, "KEY_FILE",
                  "write a new random shared key (mode 0600) and exit");
  flags.AddString("key", &key_path, "KEY_FILE", "the shared key, as the server's --key");
  flags.AddString("server", &server, "HOST:PORT", "the server address the client will connect to");
  flags.AddString("session", &session, "NAME", "session name (1..63 bytes)");
  flags.AddInt("participant", &participant, "ID",
               "participant id, 1..4294967295, unique in the session");
  flags.AddString("role", &role_word, "publish|subscribe",
                  "publish frames, or only watch (viewer)");
  flags.AddInt("ttl", &ttl, "SECONDS", "token lifetime from now (default 3600)");
  flags.AddInt("timeout", &timeout, "SECONDS", "connection timeout the server applies (default 5)");
  flags.AddString("out", &out, "TOKEN_FILE", "where to write the token");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  if (!protocol::InitCrypto()) {
    std::fprintf(stderr, "facecast-token: libsodium failed to initialise\n");
    return 1;
  }
  if (!generate.empty()) return WriteNewKey(generate);
  for (const char* name : {"key", "server", "session", "participant", "role", "out"}) {
    if (!flags.Given(name)) {
      std::fprintf(stderr, "facecast-token: --%s is required (see --help)\n", name);
      return 2;
    }
  }
  protocol::TokenRequest request;
  request.server_address = server;
  request.session_name = session;
  if (participant < 1 || participant > 0xffffffffll) {
    std::fprintf(stderr, "facecast-token: --participant: expected 1..4294967295 (see --help)\n");
    return 2;
  }
  request.participant_id = static_cast<std::uint32_t>(participant);
  if (!protocol::ParseRole(role_word, &request.role)) {
    std::fprintf(stderr, "facecast-token: --role: expected publish or subscribe, got '%s'\n",
                 role_word.c_str());
    return 2;
  }
  if (ttl < 1 || timeout < 1 || timeout > 3600) {
    std::fprintf(stderr, "facecast-token: --ttl must be >= 1 and --timeout 1..3600 (see --help)\n");
    return 2;
  }
  request.ttl_s = static_cast<std::uint64_t>(ttl);
  request.timeout_s = static_cast<std::uint32_t>(timeout);
  return IssueTokenFile(request, key_path, out);
}
