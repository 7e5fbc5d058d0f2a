// facecast-loadgen: N sessions x M simulated participants publishing at R Hz against a server, all
// from one thread through the client library's engine; reports the delivered ratio, loss, relay
// latency percentiles and throughput. Loopback only; bounded in time.
//   facecast-loadgen --server HOST:PORT --key KEY_FILE --sessions N --participants M --rate HZ
//   --seconds T
#include <poll.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "facecast/client/engine.h"
#include "facecast/protocol/token.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/flags.h"
#include "facecast/shared/log.h"

using namespace facecast;

namespace {

bool IsLoopback(const std::string& address) {
  return address.rfind("127.", 0) == 0 || address.rfind("localhost:", 0) == 0 ||
         address.rfind("[::1]:", 0) == 0;
}

double Percentile(const std::vector<std::uint32_t>& sorted, double p) {
  if (sorted.empty()) return 0;
  // Nearest rank (p in [0, 1], so the product is never negative).
  const auto rank =
      static_cast<std::size_t>(std::lround(p * static_cast<double>(sorted.size() - 1)));
  const std::size_t i = std::min(sorted.size() - 1, rank);
  return sorted[i];
}

struct Options {
  std::string server, key_path, prefix = "loadgen-";
  std::int64_t sessions = 0, participants = 0, seconds = 0, connect_seconds = 15;
  double rate = 0;
  int total() const { return static_cast<int>(sessions * participants); }
};

// Parses and checks the flags; an exit code when the run must not start (--help: 0, bad flags: 2).
std::optional<int> ParseOptions(int argc, char** argv, Options* o) {
  FlagParser flags(
      "facecast-loadgen",
      "--server HOST:PORT --key KEY_FILE --sessions N --participants M --rate HZ --seconds T",
      "Load generator: N sessions x M publishing participants at HZ frames/s each, for T "
      "seconds, against a facecast-server on this machine (loopback addresses only). Issues "
      "its own tokens from the shared key. Prints (stdout) the delivered ratio, loss, relay "
      "latency p50/p99/p999 (publish to receipt, one clock) and throughput; progress on stderr.");
  flags.AddString("server", &o->server, "HOST:PORT", "the server (127.0.0.0/8, localhost or [::1])",
                  FlagParser::kRequired);
  flags.AddString("key", &o->key_path, "KEY_FILE", "the server's shared key",
                  FlagParser::kRequired);
  flags.AddInt("sessions", &o->sessions, "N", "sessions (1..4096)", FlagParser::kRequired);
  flags.AddInt("participants", &o->participants, "M", "participants per session (2..255)",
               FlagParser::kRequired);
  flags.AddDouble("rate", &o->rate, "HZ", "frames per second per participant (1..1000)",
                  FlagParser::kRequired);
  flags.AddInt("seconds", &o->seconds, "T", "how long to publish (1..3600)", FlagParser::kRequired);
  flags.AddString(
      "session-prefix", &o->prefix, "NAME",
      "sessions are named NAME0, NAME1, ... (default loadgen-); participant ids are 1..M, so a "
      "viewer with another id can watch one");
  flags.AddInt("connect-seconds", &o->connect_seconds, "S",
               "give up connecting after S seconds (default 15)");
  if (auto exit = flags.Parse(argc, argv)) return exit;
  if (!IsLoopback(o->server)) {
    std::fprintf(stderr,
                 "facecast-loadgen: --server: only loopback addresses are allowed, got '%s'\n",
                 o->server.c_str());
    return 2;
  }
  if (o->sessions < 1 || o->sessions > 4096 || o->participants < 2 || o->participants > 255 ||
      !(o->rate >= 1 && o->rate <= 1000) || o->seconds < 1 || o->seconds > 3600 ||
      o->sessions * o->participants > 4096) {
    std::fprintf(stderr,
                 "facecast-loadgen: out of range (sessions*participants <= 4096; see --help)\n");
    return 2;
  }
  return std::nullopt;
}

// N x M simulated publishers, each a client engine, all driven from this one thread.
class LoadGenerator {
 public:
  explicit LoadGenerator(const Options& options) : o_(options), sims_(options.total()) {
    // Latencies of every delivered frame, preallocated (the run is bounded): no allocation while
    // running.
    const double expected_max = static_cast<double>(o_.total()) * (o_.participants - 1) * o_.rate *
                                    static_cast<double>(o_.seconds) * 1.2 +
                                1000;
    latencies_.reserve(static_cast<std::size_t>(expected_max));
  }

  // Issues a token for every participant and opens its engine.
  Status Open(const protocol::Key& key) {
    for (int i = 0; i < o_.total(); ++i) {
      protocol::TokenRequest r;
      r.server_address = o_.server;
      r.session_name = o_.prefix + std::to_string(i / o_.participants);
      r.participant_id = static_cast<std::uint32_t>(i % o_.participants + 1);
      r.ttl_s = static_cast<std::uint64_t>(o_.seconds) + 120;
      Result<protocol::ConnectToken> token =
          protocol::IssueToken(r, key, protocol::UnixNowSeconds());
      if (!token.ok()) return token.status();
      client::EngineOptions eo;
      eo.token = *token;
      eo.estimate_clock = false;  // One machine, one clock: latencies are exact.
      sims_[i].engine = std::make_unique<client::Engine>(eo);
      sims_[i].engine->set_frame_hook([this](const Frame& f, std::uint64_t arrival) {
        ++delivered_;
        if (latencies_.size() < latencies_.capacity()) {
          latencies_.push_back(static_cast<std::uint32_t>(
              std::min<std::uint64_t>(arrival - f.capture_time_us, 0xffffffffu)));
        }
      });
      FACECAST_RETURN_IF_ERROR(sims_[i].engine->Open(client::SteadyNowUs()));
    }
    return Status::Ok();
  }

  // Waits (at most --connect-seconds) until everyone is connected and sees the other simulated
  // members of its session. Returns how many are; -1 when the server refused someone.
  int ConnectAll() {
    const std::uint64_t start = client::SteadyNowUs();
    std::vector<client::Member> roster;
    int ready = 0;
    while (client::SteadyNowUs() - start <
           static_cast<std::uint64_t>(o_.connect_seconds) * 1'000'000) {
      Pump(2);
      int denied = 0;
      for (const Sim& s : sims_) {
        client::Event e;
        while (s.engine->PollEvent(&e)) denied += e.kind == client::Event::kDenied;
      }
      if (denied > 0) {
        std::fprintf(stderr,
                     "facecast-loadgen: the server refused %d connection attempts (session or "
                     "server full: check its --max-sessions and --max-participants)\n",
                     denied);
        return -1;
      }
      ready = 0;
      for (const Sim& s : sims_) {
        s.engine->Roster(&roster);
        // At least the other simulated members (a viewer may have joined too).
        ready += s.engine->state() == client::State::kConnected &&
                 static_cast<int>(roster.size()) >= o_.participants - 1;
      }
      if (ready == o_.total()) break;
    }
    std::fprintf(stderr,
                 "facecast-loadgen: %d/%d participants connected with full rosters in %.2f s\n",
                 ready, o_.total(), static_cast<double>(client::SteadyNowUs() - start) / 1e6);
    for (const Sim& s : sims_) {
      client::Event e;
      while (s.engine->PollEvent(&e)) {
      }
    }
    return ready;
  }

  // Publishes max-activity frames for --seconds, each participant on its own phase, then lets the
  // frames in flight land. Returns the publishing time in seconds.
  double Publish() {
    const std::uint64_t period = static_cast<std::uint64_t>(1e6 / o_.rate);
    const std::uint64_t t0 = client::SteadyNowUs();
    for (int i = 0; i < o_.total(); ++i)
      sims_[i].next_send_us = t0 + period * static_cast<std::uint64_t>(i) / o_.total();
    const std::uint64_t t_end = t0 + static_cast<std::uint64_t>(o_.seconds) * 1'000'000;
    std::uint64_t next_progress = t0 + 1'000'000;
    Frame frame;
    for (int c = 0; c < kChannelCount; ++c) frame.weights[c] = 0.5f;
    while (client::SteadyNowUs() < t_end) {
      std::uint64_t now = client::SteadyNowUs();
      for (Sim& s : sims_) {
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
      Pump(1);
      now = client::SteadyNowUs();
      if (now >= next_progress) {
        std::fprintf(stderr, "facecast-loadgen: %.0f s: sent %llu, delivered %llu\n",
                     static_cast<double>(now - t0) / 1e6, static_cast<unsigned long long>(Sent()),
                     static_cast<unsigned long long>(delivered_));
        next_progress += 1'000'000;
      }
    }
    const double publish_s = static_cast<double>(client::SteadyNowUs() - t0) / 1e6;
    const std::uint64_t drain_end = client::SteadyNowUs() + 300'000;
    while (client::SteadyNowUs() < drain_end) Pump(1);
    return publish_s;
  }

  // The summary on stdout (what the README and the CLI test read).
  void PrintSummary(int ready, double publish_s) {
    const std::uint64_t sent = Sent();
    const std::uint64_t expected = sent * static_cast<std::uint64_t>(o_.participants - 1);
    std::sort(latencies_.begin(), latencies_.end());
    const double ratio =
        expected ? static_cast<double>(delivered_) / static_cast<double>(expected) : 0;
    std::printf(
        "facecast-loadgen: %lld sessions x %lld participants at %.1f Hz for %lld s (%d "
        "connected)\n",
        static_cast<long long>(o_.sessions), static_cast<long long>(o_.participants), o_.rate,
        static_cast<long long>(o_.seconds), ready);
    std::printf("frames published     %llu\n", static_cast<unsigned long long>(sent));
    std::printf("deliveries expected  %llu\n", static_cast<unsigned long long>(expected));
    std::printf("deliveries received  %llu\n", static_cast<unsigned long long>(delivered_));
    std::printf("delivered ratio      %.5f\n", ratio);
    std::printf("loss                 %.3f %%\n", 100.0 * (1.0 - ratio));
    std::printf("latency p50          %.0f us\n", Percentile(latencies_, 0.50));
    std::printf("latency p99          %.0f us\n", Percentile(latencies_, 0.99));
    std::printf("latency p999         %.0f us\n", Percentile(latencies_, 0.999));
    std::printf("throughput           %.0f frames/s delivered, %.0f frames/s published\n",
                static_cast<double>(delivered_) / publish_s, static_cast<double>(sent) / publish_s);
  }

 private:
  struct Sim {
    std::unique_ptr<client::Engine> engine;
    std::uint64_t next_send_us = 0;
    std::uint32_t sequence = 0;
    std::uint64_t sent = 0;
  };

  // Engines with datagrams waiting are updated at once, all of them every 5 ms (their timers).
  void Pump(int timeout_ms) {
    fds_.resize(sims_.size());
    for (std::size_t i = 0; i < sims_.size(); ++i) fds_[i] = {sims_[i].engine->fd(), POLLIN, 0};
    ::poll(fds_.data(), fds_.size(), timeout_ms);
    const std::uint64_t now = client::SteadyNowUs();
    const bool all = now - last_full_update_ >= 5'000;
    if (all) last_full_update_ = now;
    for (std::size_t i = 0; i < sims_.size(); ++i) {
      if (all || (fds_[i].revents & POLLIN)) sims_[i].engine->Update(now);
    }
  }
  std::uint64_t Sent() const {
    std::uint64_t sent = 0;
    for (const Sim& s : sims_) sent += s.sent;
    return sent;
  }

  const Options o_;
  std::vector<Sim> sims_;
  std::vector<pollfd> fds_;
  std::vector<std::uint32_t> latencies_;
  std::uint64_t delivered_ = 0;
  std::uint64_t last_full_update_ = 0;
};

}  // namespace

int main(int argc, char** argv) {
  Options options;
  if (auto exit = ParseOptions(argc, argv, &options)) return *exit;
  if (!protocol::InitCrypto()) return 1;
  SetLogLevel(LogLevel::kWarning);
  Result<protocol::Key> key = protocol::ReadKeyFile(options.key_path);
  if (!key.ok()) {
    return Fail("facecast-loadgen", key.message());
  }
  LoadGenerator load(options);
  if (Status s = load.Open(*key); !s.ok()) {
    return Fail("facecast-loadgen", s.message());
  }
  const int ready = load.ConnectAll();
  if (ready < 0) return 1;
  if (ready < options.total()) {
    std::fprintf(stderr,
                 "facecast-loadgen: not everyone connected (is the server running with this key, "
                 "and are its --max-sessions/--max-participants large enough?)\n");
    if (ready == 0) return 1;
  }
  const double publish_s = load.Publish();
  load.PrintSummary(ready, publish_s);
  return ready == options.total() ? 0 : 1;
}
