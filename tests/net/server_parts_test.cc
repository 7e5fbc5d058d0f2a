// The server's separable parts, each alone: batched UDP I/O on real loopback sockets, the
// Prometheus text and latency histogram, and the metrics HTTP endpoint over a real TCP connection.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "control_queue.h"
#include "metrics.h"
#include "session_directory.h"
#include "session_table.h"
#include "udp_batch.h"

namespace facecast::server {
namespace {

class Udp {
 public:
  Udp() {
    fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    address = RawAddress::Loopback4(0);
    EXPECT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&address.storage), address.length), 0);
    address.length = sizeof(sockaddr_in);
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&address.storage), &address.length);
  }
  ~Udp() { ::close(fd); }
  bool Readable(int timeout_ms = 200) const {
    pollfd p{fd, POLLIN, 0};
    return ::poll(&p, 1, timeout_ms) == 1;
  }
  int fd = -1;
  RawAddress address;
};

void Queue(UdpBatch& batch, int fd, const RawAddress& to, std::size_t size, std::uint8_t fill,
           FlushResult* result) {
  std::span<std::uint8_t> buffer = batch.BeginSend(fd, result);
  ASSERT_GE(buffer.size(), size);
  std::memset(buffer.data(), fill, size);
  batch.CommitSend(to, size);
}

TEST(UdpBatch, SendsAQueueAndReceivesItInOrderFromTheRightAddress) {
  Udp a, b;
  UdpBatch sender(4, 64), receiver(16, 4);
  FlushResult early;
  std::uint64_t bytes = 0;
  for (int i = 0; i < 40; ++i) {
    const std::size_t size = 10 + static_cast<std::size_t>(i);
    Queue(sender, a.fd, b.address, size, static_cast<std::uint8_t>(i), &early);
    bytes += size;
  }
  EXPECT_EQ(early.sent, 0);  // 40 fit the 64-datagram queue: nothing went out yet.
  EXPECT_EQ(sender.queued(), 40);
  const FlushResult r = sender.Flush(a.fd);
  EXPECT_EQ(r.sent, 40);
  EXPECT_EQ(r.failed, 0);
  EXPECT_EQ(r.bytes, bytes);
  EXPECT_EQ(sender.queued(), 0);
  int got = 0, calls = 0;
  while (got < 40 && b.Readable()) {
    const int n = receiver.Receive(b.fd);
    ASSERT_LE(n, receiver.receive_batch());
    ++calls;
    for (int i = 0; i < n; ++i, ++got) {
      ASSERT_EQ(receiver.datagram(i).size(), static_cast<std::size_t>(10 + got));
      EXPECT_EQ(receiver.datagram(i)[0], got);
      EXPECT_FALSE(receiver.truncated(i));
      EXPECT_TRUE(receiver.from(i) == a.address);
    }
  }
  EXPECT_EQ(got, 40);
  EXPECT_GE(calls, 3);                   // 16 per call at most.
  EXPECT_EQ(receiver.Receive(b.fd), 0);  // Nothing left: non-blocking, returns at once.
}

TEST(UdpBatch, AFullQueueFlushesItselfAndOversizedDatagramsAreFlagged) {
  Udp a, b;
  UdpBatch sender(4, 4), receiver(8, 4);
  FlushResult early;
  for (int i = 0; i < 10; ++i) Queue(sender, a.fd, b.address, 100, 1, &early);
  EXPECT_EQ(early.sent, 8);  // Two full queues of 4 went out on the way.
  EXPECT_EQ(sender.queued(), 2);
  EXPECT_EQ(sender.Flush(a.fd).sent, 2);
  int got = 0;
  while (got < 10 && b.Readable()) got += receiver.Receive(b.fd);
  EXPECT_EQ(got, 10);

  // 1200 bytes is the largest valid datagram; 1201 is flagged (and cut to the buffer).
  std::vector<std::uint8_t> big(protocol::kMaxDatagramBytes + 1, 7);
  for (std::size_t size : {protocol::kMaxDatagramBytes, protocol::kMaxDatagramBytes + 1}) {
    ASSERT_EQ(::sendto(a.fd, big.data(), size, 0,
                       reinterpret_cast<const sockaddr*>(&b.address.storage), b.address.length),
              static_cast<ssize_t>(size));
  }
  ASSERT_TRUE(b.Readable());
  const int n = receiver.Receive(b.fd);  // Loopback queued both before poll() returned.
  ASSERT_EQ(n, 2);
  EXPECT_FALSE(receiver.truncated(0));
  EXPECT_EQ(receiver.datagram(0).size(), protocol::kMaxDatagramBytes);
  EXPECT_TRUE(receiver.truncated(1));
}

TEST(UdpBatch, AFailedDatagramIsCountedAndTheRestStillGoOut) {
  Udp a, b;
  UdpBatch sender(4, 8);
  FlushResult early;
  RawAddress nowhere = RawAddress::Loopback4(0);  // Port 0: the kernel refuses to send there.
  Queue(sender, a.fd, b.address, 20, 1, &early);
  Queue(sender, a.fd, nowhere, 20, 2, &early);
  Queue(sender, a.fd, b.address, 20, 3, &early);
  const FlushResult r = sender.Flush(a.fd);
  EXPECT_EQ(r.sent, 2);
  EXPECT_EQ(r.failed, 1);
}

TEST(RawAddress, BytesAreTheChallengeBindingOfPROTOCOLmd) {
  // 127.0.0.1:50000 -> ::ffff:127.0.0.1, then the port big-endian (c3 50).
  const protocol::AddressBytes b = RawAddress::Loopback4(50000).Bytes();
  const protocol::AddressBytes expected = {0, 0,    0,    0,   0, 0, 0, 0,    0,
                                           0, 0xff, 0xff, 127, 0, 0, 1, 0xc3, 0x50};
  EXPECT_EQ(b, expected);
  EXPECT_TRUE(RawAddress::Loopback4(5) == RawAddress::Loopback4(5));
  EXPECT_FALSE(RawAddress::Loopback4(5) == RawAddress::Loopback4(6));
}

protocol::RosterMessage Join(std::uint32_t participant) {
  return {protocol::RosterKind::kJoin, static_cast<std::uint8_t>(participant % 16),
          protocol::Role::kPublish, participant};
}

TEST(ControlQueue, IdsStartAtZeroAndAcksRemoveOnlyWhatArrived) {
  std::vector<protocol::RosterMessage> storage(4);
  ControlQueue q(storage);
  EXPECT_EQ(q.first_id(), 0);
  for (std::uint32_t p = 1; p <= 4; ++p) EXPECT_TRUE(q.Push(Join(p)));
  EXPECT_FALSE(q.Push(Join(5)));  // Full: the server drops such a member (it does not ack).
  std::array<protocol::RosterMessage, 16> out{};
  ASSERT_EQ(q.Oldest(out), 4);
  EXPECT_EQ(out[0].participant_id, 1u);
  EXPECT_EQ(out[3].participant_id, 4u);
  ASSERT_EQ(q.Oldest(std::span(out).first(2)), 2);  // At most what fits one packet.
  EXPECT_EQ(q.Ack(2), 2);                           // Ids 0 and 1 arrived.
  EXPECT_EQ(q.first_id(), 2);
  EXPECT_EQ(q.Ack(2), 0);  // Nothing new.
  EXPECT_EQ(q.Ack(7), 0);  // More than was sent: bogus, ignored.
  EXPECT_EQ(q.Ack(1), 0);  // Stale (an old ack arriving late).
  EXPECT_EQ(q.count(), 2);
  EXPECT_TRUE(q.Push(Join(5)));  // The ring wraps in its storage.
  ASSERT_EQ(q.Oldest(out), 3);
  EXPECT_EQ(out[0].participant_id, 3u);
  EXPECT_EQ(out[2].participant_id, 5u);
  EXPECT_EQ(q.Ack(5), 3);
  EXPECT_EQ(q.count(), 0);
  q.Reset();  // A new connection: ids start again at 0.
  EXPECT_EQ(q.first_id(), 0);
  EXPECT_EQ(q.count(), 0);
}

TEST(ControlQueue, IdsWrapAt65536) {
  std::vector<protocol::RosterMessage> storage(8);
  ControlQueue q(storage);
  // 65534 messages sent and acked one by one: the next id is 65534.
  for (int i = 0; i < 65534; ++i) {
    ASSERT_TRUE(q.Push(Join(1)));
    ASSERT_EQ(q.Ack(static_cast<std::uint16_t>(q.first_id() + 1)), 1);
  }
  EXPECT_EQ(q.first_id(), 65534);
  for (std::uint32_t p = 1; p <= 4; ++p) q.Push(Join(p));  // Ids 65534, 65535, 0, 1.
  EXPECT_EQ(q.Ack(0), 2);                                  // Acks 65534 and 65535 across the wrap.
  EXPECT_EQ(q.first_id(), 0);
  EXPECT_EQ(q.Ack(2), 2);
  EXPECT_EQ(q.count(), 0);
}

TEST(SessionTable, SessionsOpenFillAndCloseWhenEmpty) {
  SessionTable t(2, 3);
  EXPECT_EQ(t.Find(100), -1);
  const int a = t.Open(100);
  const int b = t.Open(200);
  ASSERT_GE(a, 0);
  ASSERT_GE(b, 0);
  EXPECT_NE(a, b);
  EXPECT_FALSE(t.HasFree());
  EXPECT_EQ(t.Open(300), -1);  // Table full: the server answers Denied(3 server full).
  EXPECT_EQ(t.Find(200), b);
  EXPECT_EQ(t.open_count(), 2);
  // Slots fill lowest first; a participant is found by id, in its own session only.
  for (int i = 0; i < 3; ++i) {
    const int slot = t.FreeSlot(a);
    ASSERT_EQ(slot, i);
    t.Join(a, slot, 10 + i, 1000 + static_cast<std::uint32_t>(i));
  }
  EXPECT_EQ(t.FreeSlot(a), -1);  // Session full: Denied(2 session full).
  EXPECT_EQ(t.members(a), 3);
  EXPECT_EQ(t.FindMember(a, 1001), 11);
  EXPECT_EQ(t.FindMember(b, 1001), -1);
  EXPECT_EQ(t.connection(a, 2), 12);
  // A leave frees its slot (reused next) and keeps the session open until it is empty.
  t.Leave(a, 1);
  EXPECT_EQ(t.connection(a, 1), -1);
  EXPECT_EQ(t.FindMember(a, 1001), -1);
  EXPECT_EQ(t.FreeSlot(a), 1);
  t.CloseIfEmpty(a);
  EXPECT_TRUE(t.open(a));
  t.Leave(a, 0);
  t.Leave(a, 2);
  EXPECT_EQ(t.members(a), 0);
  t.CloseIfEmpty(a);
  EXPECT_FALSE(t.open(a));
  EXPECT_EQ(t.Find(100), -1);
  EXPECT_TRUE(t.HasFree());
  // A session reopened in that place starts empty.
  const int c = t.Open(300);
  EXPECT_EQ(c, a);
  EXPECT_EQ(t.members(c), 0);
  for (int slot = 0; slot < 3; ++slot) EXPECT_EQ(t.connection(c, slot), -1);
  EXPECT_EQ(t.id(c), 300u);
}

// Log lines name a session by its name (escaped) and id, by its id alone while no member's token
// carried the name; a reopened slot forgets the old session's name.
TEST(SessionTable, LabelsNameTheSessionOnceATokenCarriedTheName) {
  SessionTable t(2, 2);
  const int a = t.Open(0x0123456789abcdefull, protocol::SessionName::From("standup"));
  EXPECT_STREQ(t.label(a).text, "'standup' (0123456789abcdef)");
  t.LearnName(a, protocol::SessionName::From("other"));  // The first name stays.
  EXPECT_STREQ(t.label(a).text, "'standup' (0123456789abcdef)");
  const int b = t.Open(42);
  EXPECT_STREQ(t.label(b).text, "000000000000002a");
  t.LearnName(b, protocol::SessionName::From("it's\n"));
  EXPECT_STREQ(t.label(b).text, "'it\\x27s\\x0a' (000000000000002a)");
  t.CloseIfEmpty(a);
  const int c = t.Open(7);
  EXPECT_EQ(c, a);
  EXPECT_STREQ(t.label(c).text, "0000000000000007");
}

std::string Sample(const std::string& text, const std::string& name) {
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(name + " ", 0) == 0) return line.substr(name.size() + 1);
  }
  return "(absent)";
}

TEST(SessionDirectory, NewSessionsGoToTheLeastLoadedThreadAndStayThereUntilReleased) {
  SessionDirectory d(/*max_sessions=*/5, /*threads=*/3, /*per_thread=*/2);
  EXPECT_EQ(d.Owner(100), -1);
  EXPECT_TRUE(d.HasRoom());
  EXPECT_EQ(d.Place(100), 0);  // Ties: the lowest index.
  EXPECT_EQ(d.Place(101), 1);
  EXPECT_EQ(d.Place(102), 2);
  EXPECT_EQ(d.Place(100), 0);  // Placed once: the same owner every time.
  EXPECT_EQ(d.Owner(101), 1);
  EXPECT_EQ(d.Place(103), 0);
  EXPECT_EQ(d.Place(104), 1);
  EXPECT_EQ(d.sessions_on(0), 2);
  EXPECT_EQ(d.sessions_on(1), 2);
  EXPECT_EQ(d.sessions_on(2), 1);
  // Five sessions in all: full although thread 2 has room for one more.
  EXPECT_FALSE(d.HasRoom());
  EXPECT_EQ(d.Place(105), -1);
  // Only the owner can give a session up.
  d.Release(102, 0);
  EXPECT_EQ(d.Owner(102), 2);
  d.Release(102, 2);
  EXPECT_EQ(d.Owner(102), -1);
  EXPECT_EQ(d.sessions_on(2), 0);
  EXPECT_EQ(d.Place(105), 2);
  // Threads at their own limit take no more, even with free entries.
  SessionDirectory small(/*max_sessions=*/8, /*threads=*/2, /*per_thread=*/1);
  EXPECT_EQ(small.Place(1), 0);
  EXPECT_EQ(small.Place(2), 1);
  EXPECT_FALSE(small.HasRoom());
  EXPECT_EQ(small.Place(3), -1);
}

TEST(Metrics, CountersSumOverRelayThreadsFieldByField) {
  Counters a, b, total;
  a.packets_in.Add(3);
  b.packets_in.Add(4);
  a.drops[static_cast<int>(protocol::DropReason::kReplayed)].Add(2);
  b.relay_latency[1].Add(5);
  b.relay_latency_sum_us.Add(50);
  a.participants.Set(7);
  b.participants.Set(1);
  b.control_retransmits.Add(9);
  total.packets_in.Add(1000);  // Cleared first.
  ClearCounters(&total);
  AddCounters(a, &total);
  AddCounters(b, &total);
  EXPECT_EQ(total.packets_in.Get(), 7u);
  EXPECT_EQ(total.drops[static_cast<int>(protocol::DropReason::kReplayed)].Get(), 2u);
  EXPECT_EQ(total.Dropped(), 2u);
  EXPECT_EQ(total.relay_latency[1].Get(), 5u);
  EXPECT_EQ(total.relay_latency_sum_us.Get(), 50u);
  EXPECT_EQ(total.participants.Get(), 8u);
  EXPECT_EQ(total.control_retransmits.Get(), 9u);
  EXPECT_EQ(total.frames_relayed.Get(), 0u);
}

TEST(Metrics, PrometheusTextHasEveryFamilyAndACumulativeHistogram) {
  Counters c;
  c.packets_in.Add(12);
  c.drops[static_cast<int>(protocol::DropReason::kReplayed)].Add(3);
  c.participants.Set(7);
  ObserveRelayLatency(c, 5, 2);          // le=5 (bounds are inclusive)
  ObserveRelayLatency(c, 6, 1);          // le=10
  ObserveRelayLatency(c, 50000, 4);      // le=50000
  ObserveRelayLatency(c, 1'000'000, 3);  // +Inf
  const std::string t = PrometheusText(c);
  EXPECT_EQ(Sample(t, "facecast_packets_in_total"), "12");
  EXPECT_EQ(Sample(t, "facecast_participants"), "7");
  EXPECT_EQ(Sample(t, "facecast_dropped_total{reason=\"replayed\"}"), "3");
  for (int r = 1; r < protocol::kDropReasonCount; ++r) {
    const std::string name = std::string("facecast_dropped_total{reason=\"") +
                             protocol::ToString(static_cast<protocol::DropReason>(r)) + "\"}";
    EXPECT_NE(Sample(t, name), "(absent)") << name;
  }
  EXPECT_EQ(Sample(t, "facecast_relay_latency_us_bucket{le=\"5\"}"), "2");
  EXPECT_EQ(Sample(t, "facecast_relay_latency_us_bucket{le=\"10\"}"), "3");
  EXPECT_EQ(Sample(t, "facecast_relay_latency_us_bucket{le=\"10000\"}"), "3");
  EXPECT_EQ(Sample(t, "facecast_relay_latency_us_bucket{le=\"50000\"}"), "7");
  EXPECT_EQ(Sample(t, "facecast_relay_latency_us_bucket{le=\"+Inf\"}"), "10");
  EXPECT_EQ(Sample(t, "facecast_relay_latency_us_count"), "10");
  EXPECT_EQ(Sample(t, "facecast_relay_latency_us_sum"),
            std::to_string(5 * 2 + 6 + 50000 * 4 + 1'000'000 * 3));
  // Every sample belongs to a family announced by HELP and TYPE lines before it.
  std::istringstream in(t);
  std::string family;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("# TYPE ", 0) == 0) family = line.substr(7, line.find(' ', 7) - 7);
    if (line.empty() || line[0] == '#') continue;
    EXPECT_EQ(line.rfind(family, 0), 0u) << line << " outside family " << family;
  }
}

TEST(Metrics, TheEndpointAnswersOneHttpRequestWithTheText) {
  asio::io_context io;
  int calls = 0;
  MetricsEndpoint endpoint(io,
                           [&calls] { return "facecast_test " + std::to_string(++calls) + "\n"; });
  EXPECT_FALSE(endpoint.Open("not-an-ip", 0).ok());
  ASSERT_TRUE(endpoint.Open("127.0.0.1", 0).ok());
  ASSERT_NE(endpoint.port(), 0);
  endpoint.Start();
  std::thread runner([&io] { io.run(); });
  for (int request = 1; request <= 2; ++request) {
    const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(endpoint.port());
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    const std::string get = "GET /metrics HTTP/1.0\r\n\r\n";
    ASSERT_EQ(::send(fd, get.data(), get.size(), 0), static_cast<ssize_t>(get.size()));
    std::string response;
    char chunk[512];
    for (ssize_t n; (n = ::recv(fd, chunk, sizeof chunk, 0)) > 0;) response.append(chunk, n);
    ::close(fd);
    const std::string body = "facecast_test " + std::to_string(request) + "\n";
    EXPECT_EQ(response.rfind("HTTP/1.0 200 OK\r\n", 0), 0u) << response;
    EXPECT_NE(response.find("Content-Length: " + std::to_string(body.size()) + "\r\n"),
              std::string::npos);
    EXPECT_EQ(response.substr(response.find("\r\n\r\n") + 4), body);
  }
  asio::post(io, [&endpoint] { endpoint.Close(); });
  runner.join();  // Close() leaves no pending work: run() returns by itself.
  EXPECT_FALSE(endpoint.is_open());
}

}  // namespace
}  // namespace facecast::server
