// facecast-loadgen: N sessions x M simulated participants publishing at R Hz against a server, all
// from one thread through the client library's engine; reports the delivered ratio, loss, relay
// latency percentiles and throughput. Loopback only; bounded in time.
//   facecast-loadgen --server HOST:PORT --key KEY_FILE --sessions N --participants M --rate HZ
//   --seconds T
#include <poll.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "facecast/client/engine.h"
#include "facecast/protocol/token.h"
#include "facecast/shared/flags.h"
#include "facecast/shared/log.h"

using namespace facecast;

namespace {

bool IsLoopback(const std::string& address) {
  return address.rfind("127.", 0) == 0 || address.rfind("localhost:", 0) == 0 ||
         address.rfind("[::1]:", 0) == 0;
}

struct Sim {
  std::unique_ptr<client::Engine> engine;
  int session = 0;
  std::uint64_t next_send_us = 0;
  std::uint32_t sequence = 0;
  std::uint64_t sent = 0;
};

double Percentile(const std::vector<std::uint32_t>& sorted, double p) {
  if (sorted.empty()) return 0;
  const std::size_t i =
      std::min(sorted.size() - 1, static_cast<std::size_t>(p * (sorted.size() - 1) + 0.5));
  return sorted[i];
}

}  // namespace

int main(int argc, char** argv) {
  std::string server, key_path, prefix = "loadgen-";
  std::int64_t sessions = 0, participants = 0, seconds = 0, connect_seconds = 15;
  double rate = 0;
  FlagParser flags(
      "facecast-loadgen",
      "--server HOST:PORT --key KEY_FILE --sessions N --participants M --rate HZ --seconds T",
      "Load generator: N sessions x M publishing participants at HZ frames/s each, for T "
      "seconds, against a facecast-server on this machine (loopback addresses only). Issues "
      "its own tokens from the shared key. Prints (stdout) the delivered ratio, loss, relay "
      "latency p50/p99/p999 (publish to receipt, one clock) and throughput; progress on stderr.");
  flags.AddString("server", &server, "HOST:PORT", "the server (127.0.0.0/8, localhost or [::1])",
                  FlagParser::kRequired);
  flags.AddString("key", &key_path, "KEY_FILE", "the server's shared key", FlagParser::kRequired);
  flags.AddInt("sessions", &sessions, "N", "sessions (1..4096)", FlagParser::kRequired);
  flags.AddInt("participants", &participants, "M", "participants per session (2..255)",
               FlagParser::kRequired);
  flags.AddDouble("rate", &rate, "HZ", "frames per second per participant (1..1000)",
                  FlagParser::kRequired);
  flags.AddInt("seconds", &seconds, "T", "how long to publish (1..3600)", FlagParser::kRequired);
  flags.AddString(
      "session-prefix", &prefix, "NAME",
      "sessions are named NAME0, NAME1, ... (default loadgen-); participant ids are 1..M, so a "
      "viewer with another id can watch one");
  flags.AddInt("connect-seconds", &connect_seconds, "S",
               "give up connecting after S seconds (default 15)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  if (!IsLoopback(server)) {
    std::fprintf(stderr,
                 "facecast-loadgen: --server: only loopback addresses are allowed, got '%s'\n",
                 server.c_str());
    return 2;
  }
  if (sessions < 1 || sessions > 4096 || participants < 2 || participants > 255 ||
      !(rate >= 1 && rate <= 1000) || seconds < 1 || seconds > 3600 ||
      sessions * participants > 4096) {
    std::fprintf(stderr,
                 "facecast-loadgen: out of range (sessions*participants <= 4096; see --help)\n");
    return 2;
  }
  if (!protocol::InitCrypto()) return 1;
  SetLogLevel(LogLevel::kWarning);
  Result<protocol::Key> key = protocol::ReadKeyFile(key_path);
  if (!key.ok()) {
    std::fprintf(stderr, "facecast-loadgen: %s\n", key.message().c_str());
    return 1;
  }
  const int total = static_cast<int>(sessions * participants);
  std::vector<Sim> sims(total);
  // Latencies of every delivered frame, preallocated (the run is bounded): no allocation while
  // running.
  const double expected_max =
      static_cast<double>(total) * (participants - 1) * rate * seconds * 1.2 + 1000;
  std::vector<std::uint32_t> latencies;
  latencies.reserve(static_cast<std::size_t>(expected_max));
  std::uint64_t delivered = 0;
  const std::uint64_t start_connect = client::SteadyNowUs();
  for (int i = 0; i < total; ++i) {
    protocol::TokenRequest r;
    r.server_address = server;
    r.session_name = prefix + std::to_string(i / participants);
    r.participant_id = static_cast<std::uint32_t>(i % participants + 1);
    r.ttl_s = static_cast<std::uint64_t>(seconds) + 120;
    Result<protocol::ConnectToken> token =
        protocol::IssueToken(r, *key, protocol::UnixNowSeconds());
    if (!token.ok()) {
      std::fprintf(stderr, "facecast-loadgen: %s\n", token.message().c_str());
      return 1;
    }
    client::EngineOptions o;
    o.token = *token;
    o.estimate_clock = false;  // One machine, one clock: latencies are exact.
    sims[i].engine = std::make_unique<client::Engine>(o);
    sims[i].session = i / static_cast<int>(participants);
    sims[i].engine->set_frame_hook([&latencies, &delivered](const Frame& f, std::uint64_t arrival) {
      ++delivered;
      if (latencies.size() < latencies.capacity()) {
        latencies.push_back(static_cast<std::uint32_t>(
            std::min<std::uint64_t>(arrival - f.capture_time_us, 0xffffffffu)));
      }
    });
    Status s = sims[i].engine->Open(client::SteadyNowUs());
    if (!s.ok()) {
      std::fprintf(stderr, "facecast-loadgen: %s\n", s.message().c_str());
      return 1;
    }
  }
  std::vector<pollfd> fds(total);
  std::uint64_t last_full_update = 0;
  // Engines with datagrams waiting are updated at once, all of them every 5 ms (their timers).
  auto pump = [&](int timeout_ms) {
    for (int i = 0; i < total; ++i) fds[i] = {sims[i].engine->fd(), POLLIN, 0};
    ::poll(fds.data(), fds.size(), timeout_ms);
    const std::uint64_t now = client::SteadyNowUs();
    const bool all = now - last_full_update >= 5'000;
    if (all) last_full_update = now;
    for (int i = 0; i < total; ++i) {
      if (all || (fds[i].revents & POLLIN)) sims[i].engine->Update(now);
    }
  };
  // Connect everyone (and let the rosters fill), at most 15 s.
  std::vector<client::Member> roster;
  int ready = 0;
  int denied = 0;
  while (client::SteadyNowUs() - start_connect <
         static_cast<std::uint64_t>(connect_seconds) * 1'000'000) {
    pump(2);
    ready = 0;
    for (const Sim& s : sims) {
      client::Event e;
      while (s.engine->PollEvent(&e)) denied += e.kind == client::Event::kDenied;
    }
    if (denied > 0) {
      std::fprintf(stderr,
                   "facecast-loadgen: the server refused %d connection attempts (session or server "
                   "full: check its --max-sessions and --max-participants)\n",
                   denied);
      return 1;
    }
    for (const Sim& s : sims) {
      s.engine->Roster(&roster);
      // At least the other simulated members (a viewer may have joined too).
      ready += s.engine->state() == client::State::kConnected &&
               static_cast<int>(roster.size()) >= participants - 1;
    }
    if (ready == total) break;
  }
  const double connect_s = static_cast<double>(client::SteadyNowUs() - start_connect) / 1e6;
  std::fprintf(stderr,
               "facecast-loadgen: %d/%d participants connected with full rosters in %.2f s\n",
               ready, total, connect_s);
  if (ready < total) {
    std::fprintf(stderr,
                 "facecast-loadgen: not everyone connected (is the server running with this key, "
                 "and are its --max-sessions/--max-participants large enough?)\n");
    if (ready == 0) return 1;
  }
  for (const Sim& s : sims) {
    client::Event e;
    while (s.engine->PollEvent(&e)) {
    }
  }
  // Publish for T seconds, each participant on its own phase.
  const std::uint64_t period = static_cast<std::uint64_t>(1e6 / rate);
  const std::uint64_t t0 = client::SteadyNowUs();
  for (int i = 0; i < total; ++i)
    sims[i].next_send_us = t0 + period * static_cast<std::uint64_t>(i) / total;
  const std::uint64_t t_end = t0 + static_cast<std::uint64_t>(seconds) * 1'000'000;
  std::uint64_t next_progress = t0 + 1'000'000;
  Frame frame;
  for (int c = 0; c < kChannelCount; ++c) frame.weights[c] = 0.5f;
  while (client::SteadyNowUs() < t_end) {
    std::uint64_t now = client::SteadyNowUs();
    for (Sim& s : sims) {
      while (s.next_send_us <= now) {
        frame.sequence = s.sequence;
        frame.capture_time_us = client::SteadyNowUs();
        if (s.engine->Publish(frame, frame.capture_time_us)) {
          ++s.sequence;
          ++s.sent;
        }
        s.next_send_us += period;
      }
    }
    pump(1);
    now = client::SteadyNowUs();
    if (now >= next_progress) {
      std::uint64_t sent = 0;
      for (const Sim& s : sims) sent += s.sent;
      std::fprintf(stderr, "facecast-loadgen: %.0f s: sent %llu, delivered %llu\n",
                   static_cast<double>(now - t0) / 1e6, static_cast<unsigned long long>(sent),
                   static_cast<unsigned long long>(delivered));
      next_progress += 1'000'000;
    }
  }
  const double publish_s = static_cast<double>(client::SteadyNowUs() - t0) / 1e6;
  // Let in-flight frames land.
  const std::uint64_t drain_end = client::SteadyNowUs() + 300'000;
  while (client::SteadyNowUs() < drain_end) pump(1);

  std::uint64_t sent = 0, expected = 0;
  for (const Sim& s : sims) {
    sent += s.sent;
    expected += s.sent * static_cast<std::uint64_t>(participants - 1);
  }
  std::sort(latencies.begin(), latencies.end());
  const double ratio =
      expected ? static_cast<double>(delivered) / static_cast<double>(expected) : 0;
  std::printf(
      "facecast-loadgen: %lld sessions x %lld participants at %.1f Hz for %lld s (%d connected)\n",
      static_cast<long long>(sessions), static_cast<long long>(participants), rate,
      static_cast<long long>(seconds), ready);
  std::printf("frames published     %llu\n", static_cast<unsigned long long>(sent));
  std::printf("deliveries expected  %llu\n", static_cast<unsigned long long>(expected));
  std::printf("deliveries received  %llu\n", static_cast<unsigned long long>(delivered));
  std::printf("delivered ratio      %.5f\n", ratio);
  std::printf("loss                 %.3f %%\n", 100.0 * (1.0 - ratio));
  std::printf("latency p50          %.0f us\n", Percentile(latencies, 0.50));
  std::printf("latency p99          %.0f us\n", Percentile(latencies, 0.99));
  std::printf("latency p999         %.0f us\n", Percentile(latencies, 0.999));
  std::printf("throughput           %.0f frames/s delivered, %.0f frames/s published\n",
              static_cast<double>(delivered) / publish_s, static_cast<double>(sent) / publish_s);
  return ready == total ? 0 : 1;
}
