// A directory cluster on loopback for the tests: a real redis-server, N facecast-server processes
// registered in it, and `facecast-token serve`; and a mesh of in-process clients (sessions x
// participants, every one publishing at 60 Hz) that records when each hears each other member.
#pragma once

#include <httplib.h>

#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "../net/net_test_util.h"
#include "directory_test_util.h"
#include "facecast/client/client.h"
#include "facecast/directory/schema.h"
#include "facecast/protocol/token.h"

namespace facecast::testing {

class Cluster {
 public:
  // `start_tokens` false: the token service's port is chosen but nothing listens there until
  // StartTokenService() (a service that comes up after the tools that ask it).
  Cluster(const std::string& name, int servers, int ttl_ms = 3000, bool start_tokens = true)
      : dir_(fs::temp_directory_path() / (name + "_" + std::to_string(::getpid()))),
        redis_((fs::remove_all(dir_), fs::create_directories(dir_), dir_)),
        ttl_ms_(ttl_ms) {
    if (!redis_.ready()) return;
    EXPECT_TRUE(protocol::InitCrypto());
    EXPECT_TRUE(protocol::WriteKeyFile(dir_ / "server.key", protocol::RandomKey()).ok());
    for (int i = 0; i < servers; ++i) StartServer();
    token_port_ = FreePort(SOCK_STREAM);
    if (start_tokens) StartTokenService();
  }
  ~Cluster() {
    servers_.clear();
    tokens_.reset();
    std::error_code ignored;
    fs::remove_all(dir_, ignored);
  }

  // Fails the test with what to do when redis-server is missing (CI installs it: never a skip).
  bool Ready() {
    if (RedisServerPath().empty()) {
      ADD_FAILURE() << "redis-server is not installed: the directory tests start a real one "
                       "(apt-get install redis-server; deploy/install-deps.sh lists it)";
      return false;
    }
    if (!redis_.ready()) {
      ADD_FAILURE() << "redis-server did not answer PING: " << ReadText(dir_ / "redis.log");
      return false;
    }
    directory::RedisConnection redis = redis_.Connect();
    const bool registered = WaitUntil(
        [&] {
          int alive = 0;
          for (const std::string& a : addresses_)
            if (auto r = redis.Command({"EXISTS", "facecast:alive:" + a}); r.ok() && r->integer)
              ++alive;
          return alive == static_cast<int>(addresses_.size());
        },
        10000);
    if (!registered) {
      ADD_FAILURE() << "the servers did not register in the directory: "
                    << ReadText(servers_[0]->log());
      return false;
    }
    if (tokens_ && !TokenServiceListens(10000)) {
      ADD_FAILURE() << "the token service did not listen: " << ReadText(dir_ / "tokens.log");
      return false;
    }
    return true;
  }

  // `facecast-token serve` on token_port(), issuing for the servers registered in the directory.
  void StartTokenService() {
    tokens_ = std::make_unique<Child>(
        std::vector<std::string>{Bin("facecast-token"), "serve", "--listen",
                                 "127.0.0.1:" + std::to_string(token_port_), "--key",
                                 (dir_ / "server.key").string(), "--directory", redis_.url()},
        dir_ / "tokens.log");
  }
  // True once something accepts connections on token_port() (within `timeout_ms`).
  bool TokenServiceListens(int timeout_ms) const {
    return WaitUntil(
        [&] {
          const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
          sockaddr_in addr{};
          addr.sin_family = AF_INET;
          addr.sin_port = htons(static_cast<std::uint16_t>(token_port_));
          addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
          const bool ok = ::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0;
          ::close(fd);
          return ok;
        },
        timeout_ms);
  }

  void StartServer() {
    const int port = FreePort(SOCK_DGRAM);
    const std::string address = "127.0.0.1:" + std::to_string(port);
    const int metrics = FreePort(SOCK_STREAM);
    metrics_ports_.push_back(metrics);
    // The second server relays on two threads, so the directory's snapshot comes in parts and a
    // drain, a move and a failover cross relay threads too.
    const std::string threads = servers_.size() == 1 ? "2" : "1";
    servers_.push_back(std::make_unique<Child>(
        std::vector<std::string>{
            Bin("facecast-server"), "--listen", address, "--key", (dir_ / "server.key").string(),
            "--directory", redis_.url(), "--directory-ttl-ms", std::to_string(ttl_ms_),
            "--stats-interval-s", "0", "--drain-timeout-ms", "10000", "--threads", threads,
            "--metrics", "127.0.0.1:" + std::to_string(metrics)},
        dir_ / ("server" + std::to_string(servers_.size()) + ".log")));
    addresses_.push_back(address);
  }

  std::string TokenUrl(const std::string& session) const {
    return "http://127.0.0.1:" + std::to_string(token_port_) + "/v1/sessions/" + session +
           "/tokens";
  }
  // The server a session is assigned to now ("" when none).
  std::string ServerOf(const std::string& session) {
    directory::RedisConnection redis = redis_.Connect();
    auto r =
        redis.Command({"GET", "facecast:session:" +
                                  directory::SessionKeyId(protocol::SessionIdFromName(session))});
    return r.ok() && r->kind == directory::RedisReply::kString ? r->text : "";
  }
  int IndexOf(const std::string& address) const {
    for (std::size_t i = 0; i < addresses_.size(); ++i)
      if (addresses_[i] == address) return static_cast<int>(i);
    return -1;
  }
  // Every command Redis ran so far (INFO commandstats, the INFO calls excepted).
  std::uint64_t RedisCommands() {
    directory::RedisConnection redis = redis_.Connect();
    auto r = redis.Command({"INFO", "commandstats"});
    if (!r.ok()) return 0;
    std::uint64_t total = 0;
    std::size_t at = 0;
    while ((at = r->text.find("cmdstat_", at)) != std::string::npos) {
      const std::size_t colon = r->text.find(':', at);
      const std::string name = r->text.substr(at + 8, colon - at - 8);
      const std::size_t calls = r->text.find("calls=", colon);
      if (name != "info") total += std::strtoull(r->text.c_str() + calls + 6, nullptr, 10);
      at = colon;
    }
    return total;
  }
  std::uint64_t RedisCalls(const std::string& command) {
    directory::RedisConnection redis = redis_.Connect();
    auto r = redis.Command({"INFO", "commandstats"});
    if (!r.ok()) return 0;
    const std::size_t at = r->text.find("cmdstat_" + command + ":calls=");
    return at == std::string::npos
               ? 0
               : std::strtoull(r->text.c_str() + at + 15 + command.size(), nullptr, 10);
  }

  // The value of one metric line ("name value") of server `i`, or -1.
  double Metric(int i, const std::string& name) {
    httplib::Client http("127.0.0.1", metrics_ports_[static_cast<std::size_t>(i)]);
    auto r = http.Get("/metrics");
    if (!r) return -1;
    const std::size_t at = r->body.find("\n" + name + " ");
    return at == std::string::npos ? -1
                                   : std::strtod(r->body.c_str() + at + name.size() + 2, nullptr);
  }
  Child& server(int i) { return *servers_[static_cast<std::size_t>(i)]; }
  const std::string& address(int i) const { return addresses_[static_cast<std::size_t>(i)]; }
  TestRedis& redis() { return redis_; }
  const fs::path& dir() const { return dir_; }
  int ttl_ms() const { return ttl_ms_; }
  int token_port() const { return token_port_; }

 private:
  fs::path dir_;
  TestRedis redis_;
  int ttl_ms_;
  std::vector<std::unique_ptr<Child>> servers_;
  std::vector<std::string> addresses_;
  std::vector<int> metrics_ports_;
  std::unique_ptr<Child> tokens_;
  int token_port_ = 0;
};

// sessions x participants clients from the token service, all publishing at 60 Hz.
class Mesh {
 public:
  struct Member {
    std::string session;
    std::uint32_t id = 0;
    std::unique_ptr<client::Client> client;
    std::atomic<std::uint64_t> accepted{0};  // Publish() returned true.
  };

  Mesh(Cluster& cluster, int sessions, int participants) : participants_(participants) {
    for (int s = 0; s < sessions; ++s) {
      for (int p = 1; p <= participants; ++p) {
        auto m = std::make_unique<Member>();
        m->session = "room" + std::to_string(s);
        m->id = static_cast<std::uint32_t>(p);
        client::TokenSource source;
        source.url = cluster.TokenUrl(m->session);
        source.participant_id = m->id;
        auto c = client::Client::Create({}, source);
        EXPECT_TRUE(c.ok()) << c.message();
        if (!c.ok()) return;
        m->client = std::move(*c);
        members_.push_back(std::move(m));
      }
    }
    const std::size_t n = members_.size();
    first_after_.assign(n * n, 0);
    moved_at_.assign(n, 0);
    running_ = true;
    publisher_ = std::thread([this] { Publish(); });
    sampler_ = std::thread([this] { Sample(); });
  }
  ~Mesh() {
    running_ = false;
    if (publisher_.joinable()) publisher_.join();
    if (sampler_.joinable()) sampler_.join();
  }

  // From now on, record each member's first frame from each other member. With `leaving` (a
  // server that is drained or killed), only frames a member gets once it talks to another server
  // count: a drained server relays on until its members have moved, so a frame through it proves
  // nothing.
  void Mark(std::uint64_t at_us, const std::string& leaving = "") {
    std::lock_guard lock(mutex_);
    mark_us_ = at_us;
    leaving_ = leaving;
    std::fill(first_after_.begin(), first_after_.end(), 0);
    std::fill(moved_at_.begin(), moved_at_.end(), 0);
  }
  // Per member of `only` sessions (all when empty): when it had heard every other member of its
  // session since the mark, in seconds after it; -1 while it has not.
  std::vector<double> BackAfter(const std::vector<std::string>& only = {}) {
    std::lock_guard lock(mutex_);
    std::vector<double> out;
    for (std::size_t i = 0; i < members_.size(); ++i) {
      if (!only.empty() && std::find(only.begin(), only.end(), members_[i]->session) == only.end())
        continue;
      double worst = 0;
      for (std::size_t j = 0; j < members_.size(); ++j) {
        if (i == j || members_[j]->session != members_[i]->session) continue;
        const std::uint64_t t = first_after_[i * members_.size() + j];
        if (t == 0) {
          worst = -1;
          break;
        }
        worst = std::max(worst, (static_cast<double>(t) - static_cast<double>(mark_us_)) / 1e6);
      }
      out.push_back(worst);
    }
    return out;
  }
  bool AllBack(const std::vector<std::string>& only = {}) {
    for (double t : BackAfter(only))
      if (t < 0) return false;
    return true;
  }
  // Frames accepted by publishers and frames received, summed over everyone: each accepted frame
  // should reach participants-1 others.
  std::uint64_t ExpectedDeliveries() const {
    std::uint64_t n = 0;
    for (const auto& m : members_) n += m->accepted.load() * (participants_ - 1);
    return n;
  }
  std::uint64_t Received() const {
    std::uint64_t n = 0;
    for (const auto& m : members_) n += m->client->stats().frames_received;
    return n;
  }
  std::vector<std::unique_ptr<Member>>& members() { return members_; }

 private:
  void Publish() {
    std::uint32_t seq = 0;
    auto next = std::chrono::steady_clock::now();
    while (running_) {
      ++seq;
      for (auto& m : members_) {
        if (m->client->Publish(TestFrame(m->id, seq, NowUs(), 0.5f))) m->accepted.fetch_add(1);
      }
      next += std::chrono::microseconds(16667);
      std::this_thread::sleep_until(next);
    }
  }
  void Sample() {
    while (running_) {
      {
        std::lock_guard lock(mutex_);
        for (std::size_t i = 0; i < members_.size(); ++i) {
          // Frames count after the mark or, with a server leaving, after i is off it.
          std::uint64_t since = mark_us_;
          if (!leaving_.empty()) {
            if (moved_at_[i] == 0 && members_[i]->client->server_address() != leaving_)
              moved_at_[i] = std::max(NowUs(), mark_us_);
            if (moved_at_[i] == 0) continue;
            since = moved_at_[i];
          }
          for (std::size_t j = 0; j < members_.size(); ++j) {
            if (i == j || members_[j]->session != members_[i]->session) continue;
            std::uint64_t& first = first_after_[i * members_.size() + j];
            client::MemberStats ms;
            if (first == 0 && members_[i]->client->Stats(members_[j]->id, &ms) &&
                ms.last_arrival_us > since) {
              first = ms.last_arrival_us;
            }
          }
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }

  int participants_;
  std::vector<std::unique_ptr<Member>> members_;
  std::mutex mutex_;
  std::uint64_t mark_us_ = 0;
  std::string leaving_;
  std::vector<std::uint64_t> first_after_;
  std::vector<std::uint64_t> moved_at_;  // Per member: when first seen off `leaving_` (0: not yet).
  std::atomic<bool> running_{false};
  std::thread publisher_, sampler_;
};

inline double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5)];
}

}  // namespace facecast::testing
