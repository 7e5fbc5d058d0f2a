// Relay benchmark: facecast-server's relay path against a bare recvmmsg/sendmmsg forwarder, on the
// same traffic, in the same process and run. Prints medians and our throughput as a ratio of the
// bare forwarder's.
//
// Traffic: S sessions x P members on loopback; every member sends max-size frame datagrams (96
// bytes: header + 72-byte payload + tag); each is delivered to the P-1 other members of its
// session. The load thread keeps a bounded window of datagrams in flight (closed loop), so the
// figure is the sustained relay rate without drops. The bare forwarder does the same fan-out with
// no parsing, crypto, replay checks or rate limits: the upper bound for one thread on this machine.
//
//   net_relay_bench [--sessions 4] [--participants 4] [--packets 40000] [--repeats 5] [--window
//   256]
#include <poll.h>
#include <pthread.h>
#include <sys/socket.h>
#include <time.h>

#include <algorithm>
#include <cstring>
#include <thread>

#include "facecast/shared/flags.h"
#include "facecast/shared/log.h"
#include "net_test_util.h"

using namespace facecast;
using namespace facecast::testing;

namespace {

struct Member {
  int fd = -1;
  std::uint16_t connection_id = 0;
  protocol::ConnectionKeys keys;
  int session = 0;
};

// A minimal handshake with wire functions, so the bench owns the keys and can pregenerate
// datagrams.
bool Handshake(Member* m, const protocol::ConnectToken& t, std::uint16_t port) {
  const sockaddr_in server = Loopback(port);
  auto send = [&](const std::uint8_t* b, std::size_t n) {
    ::sendto(m->fd, b, n, 0, reinterpret_cast<const sockaddr*>(&server), sizeof server);
  };
  protocol::ConnectionRequest r{t.expire_unix_s, t.nonce, t.sealed, {}};
  protocol::RandomBytes(r.client_salt);
  std::uint8_t buf[protocol::kMaxDatagramBytes], in[2048], plain[2048];
  send(buf, protocol::WriteConnectionRequest(r, buf));
  protocol::ChallengeNonce nonce;
  std::array<std::uint8_t, protocol::kSealedChallengeBytes> sealed;
  for (int i = 0; i < 200; ++i) {
    pollfd p{m->fd, POLLIN, 0};
    ::poll(&p, 1, 10);
    const ssize_t n = ::recv(m->fd, in, sizeof in, MSG_DONTWAIT);
    if (n <= 0) continue;
    const auto d = std::span<const std::uint8_t>(in, static_cast<std::size_t>(n));
    if (in[0] == static_cast<std::uint8_t>(protocol::PacketType::kChallenge)) {
      protocol::ReadChallengeBytes(d, protocol::PacketType::kChallenge, &nonce, &sealed);
      m->keys = protocol::DeriveConnectionKeys(t.client_to_server_key, t.server_to_client_key,
                                               r.client_salt, nonce);
      send(buf, protocol::WriteChallengeResponse(nonce, sealed, buf));
      continue;
    }
    protocol::Header h;
    if (protocol::ReadHeader(d, false, &h) != protocol::DropReason::kNone ||
        h.type != protocol::PacketType::kWelcome)
      continue;
    const int k = protocol::OpenEncrypted(d, h, m->keys.server_to_client, plain);
    protocol::Welcome w;
    protocol::PlaintextCodec codec;
    if (k > 0 && Ok(codec.ReadWelcome(std::span(plain, k), &w))) {
      m->connection_id = w.connection_id;
      return true;
    }
  }
  return false;
}

// The baseline: receive a batch, send each datagram to the other members of the sender's group.
class BareForwarder {
 public:
  BareForwarder() : fd_(BindLoopback()) {
    const int size = 4 << 20;  // As facecast-server sets its own.
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &size, sizeof size);
    ::setsockopt(fd_, SOL_SOCKET, SO_SNDBUF, &size, sizeof size);
  }
  ~BareForwarder() {
    running_ = false;
    if (thread_.joinable()) thread_.join();
    ::close(fd_);
  }
  std::uint16_t port() const { return PortOf(fd_); }
  std::thread& thread() { return thread_; }
  void AddMember(std::uint16_t member_port, int group) { members_.push_back({member_port, group}); }
  void Start() {
    running_ = true;
    thread_ = std::thread([this] { Loop(); });
  }

 private:
  void Loop() {
    constexpr int kBatch = 32;
    std::uint8_t bufs[kBatch][1500];
    sockaddr_in from[kBatch];
    iovec iov[kBatch];
    mmsghdr msgs[kBatch];
    std::vector<sockaddr_in> to(kBatch * members_.size());
    std::vector<iovec> out_iov(to.size());
    std::vector<mmsghdr> out(to.size());
    while (running_) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 5) <= 0) continue;
      for (int i = 0; i < kBatch; ++i) {
        iov[i] = {bufs[i], sizeof bufs[i]};
        msgs[i] = {};
        msgs[i].msg_hdr.msg_name = &from[i];
        msgs[i].msg_hdr.msg_namelen = sizeof from[i];
        msgs[i].msg_hdr.msg_iov = &iov[i];
        msgs[i].msg_hdr.msg_iovlen = 1;
      }
      const int n = ::recvmmsg(fd_, msgs, kBatch, MSG_DONTWAIT, nullptr);
      if (n <= 0) continue;

      int k = 0;
      for (int i = 0; i < n; ++i) {
        const std::uint16_t src = ntohs(from[i].sin_port);
        int group = -1;
        for (const auto& m : members_) {
          if (m.port == src) group = m.group;
        }
        for (const auto& m : members_) {
          if (m.group != group || m.port == src) continue;
          to[k] = Loopback(m.port);
          out_iov[k] = {bufs[i], msgs[i].msg_len};
          out[k] = {};
          out[k].msg_hdr.msg_name = &to[k];
          out[k].msg_hdr.msg_namelen = sizeof to[k];
          out[k].msg_hdr.msg_iov = &out_iov[k];
          out[k].msg_hdr.msg_iovlen = 1;
          ++k;
        }
      }

      for (int sent = 0; sent < k;) {
        const int r = ::sendmmsg(fd_, &out[sent], static_cast<unsigned>(k - sent), 0);

        sent += r > 0 ? r : 1;
      }
    }
  }
  struct Entry {
    std::uint16_t port;
    int group;
  };
  int fd_;
  std::vector<Entry> members_;
  std::atomic<bool> running_{false};
  std::thread thread_;
};

// Sends every member's pregenerated datagrams to `port` in sendmmsg batches, round-robin over the
// members, keeping at most `window` datagrams' deliveries outstanding, and drains the members with
// recvmmsg; returns delivered datagrams per second.
double Blast(std::vector<Member>& members,
             const std::vector<std::vector<std::vector<std::uint8_t>>>& traffic, std::uint16_t port,
             int fanout, int window, std::uint64_t* delivered_out, std::uint64_t* lost_out) {
  constexpr int kBatch = 8;
  sockaddr_in to = Loopback(port);
  std::uint64_t sent = 0, delivered = 0, lost = 0;
  const std::size_t per_member = traffic[0].size();
  std::size_t next_index = 0;
  std::size_t member = 0;
  mmsghdr out[kBatch];
  iovec out_iov[kBatch];
  constexpr int kRecv = 64;
  static std::uint8_t in[kRecv][256];
  mmsghdr rmsgs[kRecv];
  iovec riov[kRecv];
  std::uint64_t last_progress = NowUs();
  const std::uint64_t t0 = NowUs();
  auto drain = [&] {
    for (auto& m : members) {
      for (;;) {
        for (int i = 0; i < kRecv; ++i) {
          riov[i] = {in[i], sizeof in[i]};
          rmsgs[i] = {};
          rmsgs[i].msg_hdr.msg_iov = &riov[i];
          rmsgs[i].msg_hdr.msg_iovlen = 1;
        }
        const int n = ::recvmmsg(m.fd, rmsgs, kRecv, MSG_DONTWAIT, nullptr);
        if (n <= 0) break;
        for (int i = 0; i < n; ++i) {
          if (rmsgs[i].msg_len >= 80)
            ++delivered;  // Not the server's keepalives or roster messages.
        }
        last_progress = NowUs();
        if (n < kRecv) break;
      }
    }
  };
  while (next_index < per_member) {
    while ((sent * fanout) - delivered - lost < static_cast<std::uint64_t>(window) * fanout &&
           next_index < per_member) {
      const int n = static_cast<int>(std::min<std::size_t>(kBatch, per_member - next_index));
      for (int i = 0; i < n; ++i) {
        const auto& d = traffic[member][next_index + i];
        out_iov[i] = {const_cast<std::uint8_t*>(d.data()), d.size()};
        out[i] = {};
        out[i].msg_hdr.msg_name = &to;
        out[i].msg_hdr.msg_namelen = sizeof to;
        out[i].msg_hdr.msg_iov = &out_iov[i];
        out[i].msg_hdr.msg_iovlen = 1;
      }
      for (int done = 0; done < n;) {
        const int r =
            ::sendmmsg(members[member].fd, out + done, static_cast<unsigned>(n - done), 0);
        done += r > 0 ? r : n - done;
      }
      sent += n;
      if (++member == members.size()) {
        member = 0;
        next_index += n;
      }
    }
    drain();
    if (NowUs() - last_progress > 20'000) {  // Something was dropped: write it off and go on.
      lost = sent * fanout - delivered;
      last_progress = NowUs();
    }
  }
  const std::uint64_t settle = NowUs() + 50'000;
  while (NowUs() < settle && sent * fanout > delivered) drain();
  const double seconds = static_cast<double>(NowUs() - t0) / 1e6;
  *delivered_out = delivered;
  *lost_out = sent * fanout > delivered ? sent * fanout - delivered : 0;
  return static_cast<double>(delivered) / seconds;
}

// CPU seconds a thread has used: throughput per CPU second is what contention on a shared machine
// does not distort.
double ThreadCpuSeconds(std::thread& t) {
  clockid_t id;
  if (pthread_getcpuclockid(t.native_handle(), &id) != 0) return 0;
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  std::int64_t sessions = 4, participants = 4, packets = 40000, repeats = 5, window = 256;
  FlagParser flags(
      "net_relay_bench",
      "[--sessions S] [--participants P] [--packets N] [--repeats R] [--window W]",
      "Relay throughput of facecast-server against a bare recvmmsg/sendmmsg forwarder on the "
      "same loopback traffic (96-byte frame datagrams); prints medians and the ratio.");
  flags.AddInt("sessions", &sessions, "S", "sessions (default 4)");
  flags.AddInt("participants", &participants, "P", "members per session (default 4)");
  flags.AddInt("packets", &packets, "N", "datagrams sent per run (default 40000)");
  flags.AddInt("repeats", &repeats, "R", "runs of each forwarder, alternating (default 5)");
  flags.AddInt("window", &window, "W", "datagrams in flight (default 256)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  if (sessions < 1 || participants < 2 || packets < 100 || repeats < 1 || window < 1) {
    std::fprintf(stderr, "net_relay_bench: out of range (see --help)\n");
    return 2;
  }
  protocol::InitCrypto();
  SetLogLevel(LogLevel::kWarning);
  const protocol::Key key = protocol::RandomKey();
  server::Config config;
  config.participant_rate = 1e6;  // Measure the relay, not the rate limiter.
  config.participant_burst = 1e6;
  config.source_rate = 1e6;
  config.source_burst = 1e6;
  config.timeout_ms = 600000;  // The bench sends no keepalives between runs.
  TestServer ours(key, config);
  ours.Start();
  const int total = static_cast<int>(sessions * participants);
  std::vector<Member> members(total);
  BareForwarder bare;
  for (int i = 0; i < total; ++i) {
    members[i].fd = BindLoopback();
    const int size = 1 << 20;
    ::setsockopt(members[i].fd, SOL_SOCKET, SO_RCVBUF, &size, sizeof size);
    members[i].session = i / static_cast<int>(participants);
    const auto token =
        MakeToken(key, ours.address(), "bench-" + std::to_string(members[i].session),
                  static_cast<std::uint32_t>(i % participants + 1), protocol::Role::kPublish, 60);
    if (!Handshake(&members[i], token, ours.port())) {
      std::fprintf(stderr, "net_relay_bench: handshake %d failed\n", i);
      return 1;
    }
    bare.AddMember(PortOf(members[i].fd), members[i].session);
  }
  // Drain the roster traffic and ack nothing (the control queue is large enough for this run).
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::uint8_t junk[2048];
  for (auto& m : members) {
    while (::recv(m.fd, junk, sizeof junk, MSG_DONTWAIT) > 0) {
    }
  }
  // Pregenerate max-size frame datagrams (enough for every run: sequences must never repeat).
  const std::size_t per_member_per_run = static_cast<std::size_t>(packets / total + 1);
  std::uint8_t payload[protocol::kMaxFramePayload];
  for (std::size_t i = 0; i < sizeof payload; ++i) payload[i] = static_cast<std::uint8_t>(i);
  auto generate = [&](std::uint64_t first_sequence) {
    std::vector<std::vector<std::vector<std::uint8_t>>> t(total);
    std::uint8_t buf[protocol::kMaxDatagramBytes];
    for (int i = 0; i < total; ++i) {
      for (std::size_t k = 0; k < per_member_per_run; ++k) {
        const std::size_t n = protocol::WriteEncrypted(
            protocol::PacketType::kFrame, true, members[i].connection_id, first_sequence + k,
            payload, members[i].keys.client_to_server, buf);
        t[i].emplace_back(buf, buf + n);
      }
    }
    return t;
  };
  bare.Start();
  const int fanout = static_cast<int>(participants - 1);
  std::printf(
      "relay bench: %lld sessions x %lld members, fan-out %d, %zu-byte datagrams, %lld "
      "datagrams/run, window %lld\n",
      static_cast<long long>(sessions), static_cast<long long>(participants), fanout,
      generate(1)[0][0].size(), static_cast<long long>(packets), static_cast<long long>(window));
  std::vector<double> ours_rates, bare_rates, ours_cpu, bare_cpu;
  std::uint64_t ours_lost = 0, bare_lost = 0;
  for (int r = 0; r < repeats; ++r) {
    auto traffic = generate(1000 + static_cast<std::uint64_t>(r) * per_member_per_run);
    std::uint64_t delivered, lost;
    double c0 = ThreadCpuSeconds(ours.thread());
    ours_rates.push_back(
        Blast(members, traffic, ours.port(), fanout, static_cast<int>(window), &delivered, &lost));
    ours_cpu.push_back(static_cast<double>(delivered) / (ThreadCpuSeconds(ours.thread()) - c0));
    ours_lost += lost;
    c0 = ThreadCpuSeconds(bare.thread());
    bare_rates.push_back(
        Blast(members, traffic, bare.port(), fanout, static_cast<int>(window), &delivered, &lost));
    bare_cpu.push_back(static_cast<double>(delivered) / (ThreadCpuSeconds(bare.thread()) - c0));
    bare_lost += lost;
    std::fprintf(stderr, "run %d: facecast %.0f/s (%.0f per CPU s), bare %.0f/s (%.0f per CPU s)\n",
                 r + 1, ours_rates.back(), ours_cpu.back(), bare_rates.back(), bare_cpu.back());
  }
  const double mo = Median(ours_rates), mb = Median(bare_rates);
  const double co = Median(ours_cpu), cb = Median(bare_cpu);
  std::printf(
      "                        wall clock: deliveries/s    per forwarder-thread CPU second\n");
  std::printf("facecast-server relay   median %10.0f            median %10.0f   (lost %llu)\n", mo,
              co, static_cast<unsigned long long>(ours_lost));
  std::printf("bare recvmmsg/sendmmsg  median %10.0f            median %10.0f   (lost %llu)\n", mb,
              cb, static_cast<unsigned long long>(bare_lost));
  std::printf("ratio facecast/bare            %10.3f                   %10.3f\n", mo / mb, co / cb);
  std::printf(
      "(per CPU second is the stable figure on a shared machine: the forwarder's own cost per "
      "datagram)\n");
  const auto& c = ours.get().counters();
  std::printf("server: frames relayed %llu, dropped %llu\n",
              static_cast<unsigned long long>(c.frames_relayed.Get()),
              static_cast<unsigned long long>(c.Dropped()));
  return 0;
}
