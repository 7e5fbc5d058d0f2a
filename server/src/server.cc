#include "facecast/server/server.h"

#include <netinet/in.h>
#include <pthread.h>
#include <sched.h>
#include <sys/socket.h>
#include <time.h>

#include <algorithm>
#include <asio.hpp>
#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include "agones.h"
#include "directory.h"
#include "facecast/shared/clock.h"
#include "facecast/shared/endpoint.h"
#include "facecast/shared/log.h"
#include "metrics.h"
#include "relay_core.h"
#include "session_directory.h"
#include "steering.h"
#include "udp_batch.h"

namespace facecast::server {

std::uint64_t Counters::Dropped() const {
  std::uint64_t total = 0;
  for (const Counter& c : drops) total += c.Get();
  return total;
}

namespace {

struct RelayThread;

// What every relay thread reads: the config, the keys, which thread owns which session, and each
// other (for hand-offs and the summed counters).
struct Shared {
  Config config;
  HandshakeKeys keys;
  int threads = 1;
  int sessions_per_thread = 0;
  SessionDirectory owners;
  // The session directory on Redis (directory.h), when configured: each relay thread hands it its
  // part of the snapshot; its own thread does all Redis I/O.
  std::unique_ptr<Directory> directory;
  std::unique_ptr<AgonesSdk> agones;  // --agones: the SDK sidecar (agones.h); relay 0 feeds it.
  // SIGTERM with a directory or Agones: no handshakes, members told to move, exit once they have
  // gone.
  std::atomic<bool> draining{false};
  std::atomic<std::uint64_t> drain_deadline_us{0};
  std::vector<std::unique_ptr<RelayThread>> relays;
  std::function<void()> stop_all;  // Tells every relay thread to stop.

  Shared(const Config& c, const protocol::Key& key, int n)
      : config(c),
        keys{key, {}},
        threads(n),
        sessions_per_thread((c.max_sessions + n - 1) / n),
        owners(c.max_sessions, n, (c.max_sessions + n - 1) / n) {}
  // The sum of every relay thread's counters (allocates nothing).
  void Total(Counters* out) const;
};

// One relay thread: its own UDP socket (one of the SO_REUSEPORT group when there are several), its
// own io_context and timer, and its RelayCore (relay_core.h: its share of the sessions, the
// handshake, the relay path, the control channel and the timers). Everything here is touched by
// this thread only, except the counters (relaxed atomics, read by anyone) and the io_context
// (hand-offs are posted to it). It is its core's sink (the socket's send batch) and its timers'
// links to the other threads.
struct RelayThread final : DatagramSink, TimerLinks {
  Shared& shared;
  const int index;
  asio::io_context io{1};
  asio::ip::udp::socket socket{io};
  asio::steady_timer timer{io};
  bool stopping = false;
  // recvmmsg/sendmmsg buffers: a received batch can fan out to every other member of a session,
  // plus control and handshakes.
  UdpBatch udp;
  std::uint64_t batch_recv_us = 0;
  RelayCore core;
  std::atomic<clockid_t> cpu_clock{-1};  // The CPU-time clock of the thread running it.
  std::uint64_t told = 0;                // Members told "server stopping".

  RelayThread(Shared& s, int i)
      : shared(s),
        index(i),
        udp(s.config.recv_batch, s.config.recv_batch * (s.config.max_participants + 2) + 64),
        core(s.config, i, s.threads, s.sessions_per_thread, *this,
             RelayLinks{s.owners, s.keys, s.draining,
                        [this](int owner, const Handoff& h) { Forward(owner, h); }, *this}) {}

  // --- DatagramSink: the socket's send batch
  std::span<std::uint8_t> Begin() override {
    FlushResult r;
    std::span<std::uint8_t> buffer = udp.BeginSend(socket.native_handle(), &r);
    Count(r);
    return buffer;
  }
  void Commit(const RawAddress& to, std::size_t size) override { udp.CommitSend(to, size); }
  void Flush() override {
    Count(udp.Flush(socket.native_handle()));
    if (const std::uint64_t copies = core.relay.TakeRelayedCopies(); copies > 0)
      ObserveRelayLatency(core.state.counters, NowUs() - batch_recv_us, copies);
  }
  void Count(const FlushResult& r) {
    Counters& counters = core.state.counters;
    counters.packets_out.Add(static_cast<std::uint64_t>(r.sent));
    counters.bytes_out.Add(r.bytes);
    counters.drops[static_cast<int>(protocol::DropReason::kSendFailed)].Add(
        static_cast<std::uint64_t>(r.failed));
  }

  // --- TimerLinks: the other threads, the directory, Agones
  void Total(Counters* out) const override { shared.Total(out); }
  Directory* directory() override { return shared.directory.get(); }
  bool has_agones() const override { return shared.agones != nullptr; }
  void AgonesAlive(std::uint64_t now) override { shared.agones->Alive(now); }
  void AgonesLoad(int sessions, int participants) override {
    shared.agones->SetLoad(sessions, participants);
  }
  bool draining() const override { return shared.draining.load(); }
  std::uint64_t drain_deadline_us() const override { return shared.drain_deadline_us.load(); }
  void StopAll() override { shared.stop_all(); }
  void MoveElsewhereOn(int owner, std::uint64_t id) override {
    RelayThread& r = *shared.relays[static_cast<std::size_t>(owner)];
    asio::post(r.io, [&r, id] { r.core.timers.MoveElsewhere(id, NowUs()); });
  }

  // Hands a verified handshake to the relay thread that owns (or will own) its session.
  void Forward(int owner, const Handoff& h) {
    RelayThread* to = shared.relays[static_cast<std::size_t>(owner)].get();
    asio::post(to->io, [to, h] { to->Receive(h); });
  }
  void Receive(const Handoff& h) {
    if (stopping) return;
    core.Receive(h, NowUs());
  }

  void Drain() {
    for (int round = 0; round < 16; ++round) {
      const int n = udp.Receive(socket.native_handle());
      if (n <= 0) break;
      const std::uint64_t now = NowUs();
      batch_recv_us = now;
      for (int i = 0; i < n; ++i)
        core.HandleDatagram(udp.datagram(i), udp.truncated(i), udp.from(i), now);
      core.EndBatch(now);
      if (n < udp.receive_batch()) break;
    }
  }

  void WaitForDatagrams() {
    socket.async_wait(asio::ip::udp::socket::wait_read, [this](const std::error_code& ec) {
      if (ec || stopping) return;
      Drain();
      WaitForDatagrams();
    });
  }

  void StartTimer() {
    timer.expires_after(std::chrono::milliseconds(10));
    timer.async_wait([this](const std::error_code& ec) {
      if (ec || stopping) return;
      core.timers.Tick(NowUs(), stopping);
      StartTimer();
    });
  }

  void Start() {
    WaitForDatagrams();
    StartTimer();
  }
  // Runs this thread's io_context on the calling thread until DoStop().
  void RunHere() {
    // "relay-N" in top -H, perf and gdb.
    const std::string name = "relay-" + std::to_string(index);
    ::pthread_setname_np(::pthread_self(), name.c_str());
    clockid_t id;
    if (::pthread_getcpuclockid(::pthread_self(), &id) == 0) cpu_clock.store(id);
    io.run();
  }

  // Tells this thread's members the server is stopping and ends its io_context.
  void DoStop() {
    if (stopping) return;
    const std::uint64_t now = NowUs();
    for (Connection& c : core.state.connections) {
      if (!c.used) continue;
      core.outbox.SendDisconnect(c, protocol::DisconnectReason::kServerStopping, now, 3);
      ++told;
    }
    Flush();
    stopping = true;
    std::error_code ignored;
    timer.cancel();
    socket.cancel(ignored);
    io.stop();
  }
};

void Shared::Total(Counters* out) const {
  ClearCounters(out);
  for (const auto& r : relays) AddCounters(r->core.state.counters, out);
}

}  // namespace

struct Server::Impl {
  Shared shared;
  asio::io_context setup_io;                  // For the port probe only.
  std::unique_ptr<asio::signal_set> signals;  // On relay 0's io_context.
  std::unique_ptr<MetricsEndpoint> metrics;   // Likewise.
  mutable std::mutex total_mutex;
  mutable Counters total;  // counters(): the sum at the last call.

  Impl(const Config& c, const protocol::Key& key, int threads) : shared(c, key, threads) {}
  RelayThread& first() { return *shared.relays[0]; }

  // SIGTERM with a directory: the relay threads publish "draining" to the directory (which then
  // assigns no new session here), tell their members to move, and relay 0 stops the server once
  // they have gone or after --drain-timeout-ms.
  void BeginDrain() {
    if (shared.draining.load()) return;
    shared.drain_deadline_us.store(NowUs() + std::uint64_t(shared.config.drain_timeout_ms) * 1000);
    shared.draining.store(true);
    FACECAST_LOG_INFO("draining: no new sessions; members move once the directory knows");
  }
};

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Server::~Server() = default;

int Server::ThreadsFor(const Config& config) {
  if (config.threads > 0) return config.threads;
  cpu_set_t set;
  CPU_ZERO(&set);
  if (::sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1u, std::thread::hardware_concurrency());
}

namespace {

// Binds relay `r`'s socket to `endpoint`; with several threads, all of them into one SO_REUSEPORT
// group (in index order: the group's socket index is the order of binding).
Status BindRelay(RelayThread& r, const asio::ip::udp::endpoint& endpoint, bool reuse_port,
                 const std::string& listen) {
  std::error_code ec;
  r.socket.open(endpoint.protocol(), ec);
  if (!ec && reuse_port) {
    r.socket.set_option(asio::detail::socket_option::boolean<SOL_SOCKET, SO_REUSEPORT>(true), ec);
  }
  if (!ec) r.socket.bind(endpoint, ec);
  if (ec) return Status::Error("listen " + listen + ": " + ec.message());
  r.socket.non_blocking(true, ec);
  r.socket.set_option(asio::socket_base::receive_buffer_size(4 << 20), ec);
  r.socket.set_option(asio::socket_base::send_buffer_size(4 << 20), ec);
  return Status::Ok();
}

// Binds every relay thread's socket to `listen` (all into one SO_REUSEPORT group behind the
// steering filter when there are several).
Status BindRelays(Shared& shared, asio::io_context& setup_io, const Endpoint& listen) {
  const Config& config = shared.config;
  const int threads = shared.threads;
  std::error_code ec;
  const asio::ip::address address = asio::ip::make_address(listen.host, ec);
  if (ec) return Status::Error("listen: '" + listen.host + "' is not an IP address");
  asio::ip::udp::endpoint endpoint(address, listen.port);
  if (threads > 1) {
    // A port another process holds must fail as it does with one thread, not silently join (or
    // share) its SO_REUSEPORT group: bind it alone once first (this also picks the free port when
    // the port is 0), then let go and bind the group to it.
    asio::ip::udp::socket probe(setup_io);
    probe.open(endpoint.protocol(), ec);
    if (!ec) probe.bind(endpoint, ec);
    if (ec) return Status::Error("listen " + config.listen + ": " + ec.message());
    endpoint.port(probe.local_endpoint(ec).port());
    probe.close(ec);
  }
  for (int t = 0; t < threads; ++t)
    FACECAST_RETURN_IF_ERROR(BindRelay(*shared.relays[static_cast<std::size_t>(t)], endpoint,
                                       threads > 1, config.listen));
  if (threads > 1) {
    Status s = AttachSteeringFilter(shared.relays[0]->socket.native_handle(), threads);
    if (!s.ok())
      return Status::Error("--threads " + std::to_string(threads) + ": " + s.message() +
                           " (the kernel cannot steer sessions; use --threads 1)");
  }
  return Status::Ok();
}

// --agones: the SDK (and, with a directory, the public address from it); --directory: the
// server's side of the session directory.
Status OpenDirectoryAndAgones(Shared& shared, const Endpoint& listen) {
  const Config& config = shared.config;
  std::error_code ec;
  std::string public_address = config.public_address;
  if (config.agones) {
    Result<std::uint16_t> port = AgonesSdk::PortFromEnvironment();
    if (!port.ok()) return port.status();
    shared.agones = std::make_unique<AgonesSdk>(*port);
    // Under Agones the address players reach is the node's and a port Agones picked.
    if (!config.directory.empty() && public_address.empty()) {
      Result<std::string> a = AgonesSdk::PublicAddress(*port, 10000);
      if (!a.ok()) return a.status();
      public_address = *a;
    }
  }
  if (!config.directory.empty()) {
    DirectoryOptions d;
    d.url = config.directory;
    // Without --public-address: the bound address (so port 0 works), as clients must write it.
    d.public_address =
        public_address.empty()
            ? Endpoint{listen.host, shared.relays[0]->socket.local_endpoint(ec).port(), listen.ipv6}
                  .ToString()
            : public_address;
    d.capacity = config.capacity > 0 ? config.capacity : config.max_connections();
    d.heartbeat_ttl_ms = config.directory_ttl_ms;
    FACECAST_RETURN_IF_ERROR(Directory::Validate(d));
    shared.directory = std::make_unique<Directory>(d, shared.sessions_per_thread,
                                                   config.max_participants, shared.threads);
  }
  return Status::Ok();
}

}  // namespace

Result<std::unique_ptr<Server>> Server::Create(const Config& config, const protocol::Key& key) {
  std::string why;
  if (!config.IsValid(&why)) return Status::Error("config: " + why);
  if (!protocol::InitCrypto()) return Status::Error("libsodium failed to initialise");
  const int threads = ThreadsFor(config);
  if (!config.IsValidFor(threads, &why)) return Status::Error("config: " + why);
  auto impl = std::make_unique<Impl>(config, key, threads);
  Shared& shared = impl->shared;
  shared.keys.challenge_key = protocol::RandomKey();
  for (int t = 0; t < threads; ++t) {
    shared.relays.push_back(std::make_unique<RelayThread>(shared, t));
  }
  // Config::IsValid has parsed both addresses already.
  const Endpoint listen = *ParseHostPort(config.listen, PortZero::kAllowed);
  FACECAST_RETURN_IF_ERROR(BindRelays(shared, impl->setup_io, listen));
  FACECAST_RETURN_IF_ERROR(OpenDirectoryAndAgones(shared, listen));
  Impl* m = impl.get();
  m->signals = std::make_unique<asio::signal_set>(m->first().io);
  shared.stop_all = [m] {
    for (auto& r : m->shared.relays) {
      RelayThread* relay = r.get();
      asio::post(relay->io, [m, relay] {
        if (relay->index == 0) {
          std::error_code ignored;
          m->signals->cancel(ignored);
          if (m->metrics) m->metrics->Close();
          // Deregisters: tokens stop naming this server at once.
          if (m->shared.directory) m->shared.directory->Stop();
          if (m->shared.agones) m->shared.agones->Shutdown();
        }
        relay->DoStop();
      });
    }
  };
  if (!config.metrics.empty()) {
    const Endpoint metrics = *ParseHostPort(config.metrics, PortZero::kAllowed);
    m->metrics = std::make_unique<MetricsEndpoint>(m->first().io, [m] {
      Counters sum;
      m->shared.Total(&sum);
      return server::PrometheusText(sum);
    });
    FACECAST_RETURN_IF_ERROR(m->metrics->Open(metrics.host, metrics.port));
  }
  return std::unique_ptr<Server>(new Server(std::move(impl)));
}

void Server::Run(bool handle_signals) {
  Impl& m = *impl_;
  if (handle_signals) {
    m.signals->add(SIGINT);
    m.signals->add(SIGTERM);
    m.signals->async_wait([&m](const std::error_code& ec, int signal) {
      if (ec) return;
      if ((m.shared.directory || m.shared.agones) && signal == SIGTERM) {
        FACECAST_LOG_INFO("signal %d: draining (a second signal stops at once)", signal);
        m.BeginDrain();
        m.signals->async_wait([&m](const std::error_code& ec2, int) {
          if (!ec2) m.shared.stop_all();
        });
        return;
      }
      FACECAST_LOG_INFO("signal %d: stopping", signal);
      m.shared.stop_all();
    });
  }
  for (auto& r : m.shared.relays) r->Start();
  if (m.shared.directory) m.shared.directory->Start();
  if (m.shared.agones) m.shared.agones->Start();  // Ready: the sockets are bound, the loops start.
  if (m.metrics && m.metrics->is_open()) m.metrics->Start();
  // One line that says where it listens and with which key, so a "no answer" elsewhere can be
  // checked against it (a token made with another key is answered with nothing).
  FACECAST_LOG_INFO(
      "serving on UDP %s (port %u), metrics %s, key %s (fingerprint %s), %d sessions x %d "
      "participants, %d relay thread%s",
      m.shared.config.listen.c_str(), port(),
      m.shared.config.metrics.empty() ? "off"
                                      : ("http://" + m.shared.config.metrics + "/metrics").c_str(),
      m.shared.config.key_file.c_str(), protocol::KeyFingerprint(m.shared.keys.shared_key).c_str(),
      m.shared.config.max_sessions, m.shared.config.max_participants, m.shared.threads,
      m.shared.threads == 1 ? "" : "s");
  std::vector<std::thread> others;
  for (std::size_t t = 1; t < m.shared.relays.size(); ++t)
    others.emplace_back([r = m.shared.relays[t].get()] { r->RunHere(); });
  m.first().RunHere();
  for (std::thread& t : others) t.join();
  std::uint64_t told = 0;
  for (auto& r : m.shared.relays) told += r->told;
  FACECAST_LOG_INFO("server stopped: told %llu members", static_cast<unsigned long long>(told));
}

void Server::Stop() { impl_->shared.stop_all(); }

std::uint16_t Server::port() const {
  std::error_code ec;
  return impl_->shared.relays[0]->socket.local_endpoint(ec).port();
}

std::uint16_t Server::metrics_port() const { return impl_->metrics ? impl_->metrics->port() : 0; }

int Server::threads() const { return impl_->shared.threads; }

double Server::relay_cpu_seconds() const {
  double total = 0;
  for (const auto& r : impl_->shared.relays) {
    const clockid_t id = r->cpu_clock.load();
    timespec ts{};
    if (id != -1 && ::clock_gettime(id, &ts) == 0)
      total += static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
  }
  return total;
}
int Server::sessions_on(int thread) const { return impl_->shared.owners.sessions_on(thread); }

const Counters& Server::counters() const {
  std::lock_guard lock(impl_->total_mutex);
  impl_->shared.Total(&impl_->total);
  return impl_->total;
}

void Server::InjectForTest(std::span<const std::uint8_t> datagram, std::uint16_t source_port) {
  RelayThread& r = impl_->first();
  const RawAddress from = RawAddress::Loopback4(source_port);
  const std::uint64_t now = NowUs();
  r.batch_recv_us = now;
  r.core.HandleDatagram(datagram, false, from, now);
  r.core.EndBatch(now);
}
std::string Server::PrometheusText() const {
  Counters sum;
  impl_->shared.Total(&sum);
  return server::PrometheusText(sum);
}

}  // namespace facecast::server
