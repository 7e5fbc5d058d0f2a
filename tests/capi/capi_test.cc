// The C API (client/include/facecast/facecast.h) through libfacecast.so, against a real
// facecast-server process with tokens from the real facecast-token: queries, every error path a
// caller can hit, a session (publish, roster, interpolated receive, stats), and both callback
// modes with their threading rules.
#include <atomic>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <mutex>
#include <thread>
#include <vector>

#include "capi_test_util.h"

namespace facecast::capi_testing {
namespace {

// Frames carry weights[c] = (c + 1) / 29 for c >= 1 and a sequence-dependent weights[0], so a
// receiver can check each channel against what was sent. On the wire weights are 10-bit.
constexpr float kWireStep = 1.0f / 1023.0f;
float Pattern(int channel) { return static_cast<float>(channel + 1) / 29.0f; }

facecast_frame PatternFrame(float first) {
  facecast_frame f;
  EXPECT_EQ(facecast_frame_init(&f), FACECAST_OK);
  for (int c = 0; c < FACECAST_CHANNEL_COUNT; ++c) f.weights[c] = Pattern(c);
  f.weights[0] = first;
  f.position_m[1] = 1.5f;
  f.confidence = 0.75f;
  f.flags = FACECAST_FLAG_SIMULATED;
  return f;
}

TEST(CApi, LibraryQueriesAgreeWithTheHeader) {
  int major = -1, minor = -1, patch = -1;
  ASSERT_EQ(facecast_version(&major, &minor, &patch), FACECAST_OK);
  EXPECT_EQ(major, FACECAST_VERSION_MAJOR);
  EXPECT_EQ(minor, FACECAST_VERSION_MINOR);
  EXPECT_EQ(patch, FACECAST_VERSION_PATCH);
  int id = 0, version = 0, count = 0;
  ASSERT_EQ(facecast_schema(&id, &version, &count), FACECAST_OK);
  EXPECT_EQ(id, FACECAST_SCHEMA_ID);
  EXPECT_EQ(version, FACECAST_SCHEMA_VERSION);
  EXPECT_EQ(count, FACECAST_CHANNEL_COUNT);
  // Names against the header's index constants (and so the ARKit spellings).
  EXPECT_STREQ(facecast_channel_name(FACECAST_CHANNEL_BROW_INNER_UP), "browInnerUp");
  EXPECT_STREQ(facecast_channel_name(FACECAST_CHANNEL_CHEEK_PUFF), "cheekPuff");
  EXPECT_STREQ(facecast_channel_name(FACECAST_CHANNEL_JAW_OPEN), "jawOpen");
  EXPECT_STREQ(facecast_channel_name(FACECAST_CHANNEL_MOUTH_ROLL_UPPER), "mouthRollUpper");
  for (int c = 0; c < FACECAST_CHANNEL_COUNT; ++c) {
    ASSERT_NE(facecast_channel_name(c), nullptr) << c;
    EXPECT_GT(std::strlen(facecast_channel_name(c)), 4u) << c;
  }
  EXPECT_EQ(facecast_channel_name(-1), nullptr);
  EXPECT_EQ(facecast_channel_name(FACECAST_CHANNEL_COUNT), nullptr);
  EXPECT_STREQ(facecast_drop_reason_name(0), "none");
  EXPECT_NE(facecast_drop_reason_name(1), nullptr);
  EXPECT_EQ(facecast_drop_reason_name(FACECAST_DROP_REASON_SLOTS), nullptr);
  EXPECT_STREQ(facecast_status_name(FACECAST_ERR_TOKEN), "FACECAST_ERR_TOKEN");
  EXPECT_STREQ(facecast_status_name(12345), "unknown status");
  EXPECT_EQ(facecast_version(nullptr, &minor, &patch), FACECAST_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(facecast_last_error(), "facecast_version"), nullptr);
  // The clock is monotonic and in microseconds.
  const std::uint64_t t0 = facecast_now_us();
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  const std::uint64_t dt = facecast_now_us() - t0;
  EXPECT_GE(dt, 19'000u);
  EXPECT_LT(dt, 2'000'000u);
}

TEST(CApi, BadTokensAndOptionsSayWhatIsWrong) {
  facecast_client* c = reinterpret_cast<facecast_client*>(0x1);
  EXPECT_EQ(facecast_connect_file("/nonexistent/me.token", nullptr, &c), FACECAST_ERR_TOKEN);
  EXPECT_EQ(c, nullptr);  // Never a dangling handle on failure.
  EXPECT_NE(std::strstr(facecast_last_error(), "/nonexistent/me.token"), nullptr)
      << facecast_last_error();
  EXPECT_EQ(facecast_connect_file(nullptr, nullptr, &c), FACECAST_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(facecast_connect_file("x", nullptr, nullptr), FACECAST_ERR_INVALID_ARGUMENT);

  const unsigned char short_token[10] = {};
  EXPECT_EQ(facecast_connect_bytes(short_token, sizeof short_token, nullptr, &c),
            FACECAST_ERR_TOKEN);
  EXPECT_NE(std::strstr(facecast_last_error(), "448"), nullptr) << facecast_last_error();

  ServerProcess server;  // Not started: a token needs only the key and an address.
  const std::string path = server.Token("room", 1);
  std::ifstream in(path, std::ios::binary);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), {});
  ASSERT_EQ(bytes.size(), 448u);
  std::vector<char> corrupt = bytes;
  corrupt[0] ^= 0x20;  // The magic "FCTOKEN2".
  EXPECT_EQ(facecast_connect_bytes(corrupt.data(), corrupt.size(), nullptr, &c),
            FACECAST_ERR_TOKEN);
  EXPECT_GT(std::strlen(facecast_last_error()), 20u);

  facecast_options o;
  std::memset(&o, 0, sizeof o);  // Forgot facecast_options_init().
  EXPECT_EQ(facecast_connect_file(path.c_str(), &o, &c), FACECAST_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(facecast_last_error(), "facecast_options_init"), nullptr);
  ASSERT_EQ(facecast_options_init(&o), FACECAST_OK);
  o.dispatch_hz = -1;
  EXPECT_EQ(facecast_connect_file(path.c_str(), &o, &c), FACECAST_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(facecast_last_error(), "dispatch_hz"), nullptr);
  o.dispatch_hz = std::nan("");
  EXPECT_EQ(facecast_connect_file(path.c_str(), &o, &c), FACECAST_ERR_INVALID_ARGUMENT);
  ASSERT_EQ(facecast_options_init(&o), FACECAST_OK);
  o.min_delay_ms = 500;  // Above max_delay_ms.
  EXPECT_EQ(facecast_connect_file(path.c_str(), &o, &c), FACECAST_ERR_INVALID_ARGUMENT);
  EXPECT_NE(std::strstr(facecast_last_error(), "delay"), nullptr) << facecast_last_error();
  EXPECT_EQ(c, nullptr);

  // Handle-taking calls refuse NULL; disconnect accepts it.
  facecast_frame f;
  facecast_event e;
  facecast_stats s;
  std::size_t n = 0;
  EXPECT_EQ(facecast_publish(nullptr, &f), FACECAST_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(facecast_poll_event(nullptr, &e), FACECAST_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(facecast_sample(nullptr, 1, 0, &f, nullptr), FACECAST_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(facecast_get_stats(nullptr, &s), FACECAST_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(facecast_roster(nullptr, nullptr, 0, &n), FACECAST_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(facecast_dispatch(nullptr, &n), FACECAST_ERR_INVALID_ARGUMENT);
  EXPECT_EQ(facecast_disconnect(nullptr), FACECAST_OK);
}

TEST(CApi, LastErrorIsPerThread) {
  facecast_client* c = nullptr;
  EXPECT_EQ(facecast_connect_file("/nonexistent/a.token", nullptr, &c), FACECAST_ERR_TOKEN);
  std::string other;
  std::thread([&] {
    other = facecast_last_error();  // Nothing failed on this thread yet.
    EXPECT_EQ(facecast_connect_file("/nonexistent/b.token", nullptr, &c), FACECAST_ERR_TOKEN);
  }).join();
  EXPECT_EQ(other, "");
  EXPECT_NE(std::strstr(facecast_last_error(), "a.token"), nullptr) << facecast_last_error();
}

class CApiSession : public ::testing::Test {
 protected:
  void SetUp() override { server_.Start(); }
  void TearDown() override {
    for (facecast_client* c : clients_) EXPECT_EQ(facecast_disconnect(c), FACECAST_OK);
  }
  facecast_client* Connect(const std::string& token, const facecast_options* o = nullptr) {
    facecast_client* c = nullptr;
    EXPECT_EQ(facecast_connect_file(token.c_str(), o, &c), FACECAST_OK) << facecast_last_error();
    if (c != nullptr) clients_.push_back(c);
    return c;
  }
  void Forget(facecast_client* c) { std::erase(clients_, c); }
  static bool Connected(facecast_client* c) { return StateOf(c) == FACECAST_STATE_CONNECTED; }
  // Publishes PatternFrame()s from `c` every 5 ms for `ms`.
  static int PublishFor(facecast_client* c, int ms) {
    int sent = 0;
    const std::uint64_t end = facecast_now_us() + static_cast<std::uint64_t>(ms) * 1000;
    while (facecast_now_us() < end) {
      const facecast_frame f = PatternFrame(static_cast<float>(sent % 100) / 100.0f);
      if (facecast_publish(c, &f) == FACECAST_OK) ++sent;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return sent;
  }
  ServerProcess server_;
  std::vector<facecast_client*> clients_;
};

TEST_F(CApiSession, PublishRosterAndInterpolatedReceive) {
  facecast_client* alice = Connect(server_.Token("room", 1));
  facecast_client* viewer = Connect(server_.Token("room", 9, "subscribe"));
  facecast_client* other = Connect(server_.Token("elsewhere", 5));
  ASSERT_TRUE(alice && viewer && other);
  ASSERT_TRUE(
      WaitFor([&] { return Connected(alice) && Connected(viewer) && Connected(other); }, 10000));
  ASSERT_TRUE(WaitFor([&] { return RosterSize(viewer) == 1; }, 5000));

  facecast_member members[4];
  std::size_t n = 0;
  ASSERT_EQ(facecast_roster(viewer, members, 4, &n), FACECAST_OK);
  ASSERT_EQ(n, 1u);
  EXPECT_EQ(members[0].participant_id, 1u);
  EXPECT_EQ(members[0].role, FACECAST_ROLE_PUBLISH);
  // A roster larger than the room given: the count says so, nothing is written past it.
  ASSERT_EQ(facecast_roster(alice, members, 0, &n), FACECAST_OK);
  EXPECT_EQ(n, 1u);  // Alice sees the viewer.
  EXPECT_EQ(RosterSize(other), 0u);

  facecast_frame f;
  EXPECT_EQ(facecast_sample(viewer, 1, facecast_now_us(), &f, nullptr), FACECAST_ERR_NOT_FOUND);
  EXPECT_EQ(facecast_sample(viewer, 77, facecast_now_us(), &f, nullptr), FACECAST_ERR_NOT_FOUND);
  EXPECT_NE(std::strstr(facecast_last_error(), "77"), nullptr);
  const facecast_frame mine = PatternFrame(0.5f);
  EXPECT_EQ(facecast_publish(viewer, &mine), FACECAST_ERR_ROLE);
  EXPECT_NE(std::strstr(facecast_last_error(), "subscribe"), nullptr) << facecast_last_error();
  facecast_frame bad = mine;
  bad.weights[3] = std::nanf("");
  EXPECT_EQ(facecast_publish(alice, &bad), FACECAST_ERR_INVALID_ARGUMENT);

  std::atomic<bool> stop{false};
  std::atomic<int> sent{0};
  std::thread publisher([&] {
    while (!stop) sent += PublishFor(alice, 50);
  });
  bool interpolated = false;
  int checked = 0;
  ASSERT_TRUE(WaitFor(
      [&] {
        facecast_sample_state state;
        if (facecast_sample(viewer, 1, facecast_now_us(), &f, &state) != FACECAST_OK) return false;
        EXPECT_EQ(f.participant_id, 1u);
        for (int c = 1; c < FACECAST_CHANNEL_COUNT; ++c) {
          EXPECT_NEAR(f.weights[c], Pattern(c), kWireStep) << facecast_channel_name(c);
        }
        EXPECT_NEAR(f.position_m[1], 1.5f, 0.002f);
        EXPECT_NEAR(f.rotation_wxyz[0], 1.0f, 1e-3f);
        EXPECT_NEAR(f.confidence, 0.75f, 1.0f / 255.0f);
        EXPECT_EQ(f.flags, FACECAST_FLAG_SIMULATED);
        interpolated = interpolated || state == FACECAST_SAMPLE_INTERPOLATED;
        return ++checked > 40 && interpolated;
      },
      8000));
  // Capture times come back on our clock: the frame shown is recent (playout delay + loopback).
  const std::uint64_t now = facecast_now_us();
  EXPECT_LT(now - f.capture_time_us, 500'000u);
  stop = true;
  publisher.join();

  facecast_stats sa, sv;
  ASSERT_EQ(facecast_get_stats(alice, &sa), FACECAST_OK);
  ASSERT_EQ(facecast_get_stats(viewer, &sv), FACECAST_OK);
  EXPECT_EQ(sa.participant_id, 1u);
  EXPECT_EQ(sa.role, FACECAST_ROLE_PUBLISH);
  EXPECT_EQ(sv.role, FACECAST_ROLE_SUBSCRIBE);
  EXPECT_EQ(sa.frames_sent, static_cast<std::uint64_t>(sent.load()));
  EXPECT_GT(sv.frames_received, sa.frames_sent * 9 / 10);  // Loopback: (almost) nothing lost.
  EXPECT_LE(sv.frames_received, sa.frames_sent);
  EXPECT_EQ(sv.dropped, 0u);
  EXPECT_EQ(sa.clock_valid, 1);
  facecast_member_stats ms;
  ASSERT_EQ(facecast_get_member_stats(viewer, 1, &ms), FACECAST_OK);
  EXPECT_EQ(ms.frames_received, sv.frames_received);
  EXPECT_GT(ms.buffer_delay_ms, 0.0);
  EXPECT_EQ(facecast_get_member_stats(viewer, 42, &ms), FACECAST_ERR_NOT_FOUND);
  facecast_stats so;
  ASSERT_EQ(facecast_get_stats(other, &so), FACECAST_OK);
  EXPECT_EQ(so.frames_received, 0u);  // Another session hears nothing.

  // Frames stopped: held, then faded to neutral (weights 0, head pose kept), 150 + 350 ms.
  ASSERT_TRUE(WaitFor(
      [&] {
        facecast_sample_state state;
        return facecast_sample(viewer, 1, facecast_now_us(), &f, &state) == FACECAST_OK &&
               state == FACECAST_SAMPLE_NEUTRAL;
      },
      3000));
  for (int c = 0; c < FACECAST_CHANNEL_COUNT; ++c) EXPECT_EQ(f.weights[c], 0.0f) << c;
  EXPECT_NEAR(f.position_m[1], 1.5f, 0.002f);

  // The events: connected (our id), then the join of alice.
  std::vector<facecast_event> events;
  facecast_event e;
  while (facecast_poll_event(viewer, &e) == FACECAST_OK) events.push_back(e);
  EXPECT_EQ(facecast_poll_event(viewer, &e), FACECAST_EMPTY);
  ASSERT_GE(events.size(), 2u);
  EXPECT_EQ(events[0].kind, FACECAST_EVENT_CONNECTED);
  EXPECT_EQ(events[0].participant_id, 9u);
  EXPECT_EQ(events[1].kind, FACECAST_EVENT_JOINED);
  EXPECT_EQ(events[1].participant_id, 1u);
  EXPECT_EQ(events[1].role, FACECAST_ROLE_PUBLISH);

  // Alice leaves: the viewer hears it and she leaves the roster.
  ASSERT_EQ(facecast_disconnect(alice), FACECAST_OK);
  Forget(alice);
  ASSERT_TRUE(WaitFor([&] { return RosterSize(viewer) == 0; }, 5000));
  bool left = false;
  while (facecast_poll_event(viewer, &e) == FACECAST_OK) {
    left = left || (e.kind == FACECAST_EVENT_LEFT && e.participant_id == 1);
  }
  EXPECT_TRUE(left);
}

TEST_F(CApiSession, TokenAsBytesAndReplacingTheToken) {
  const std::string path = server_.Token("room", 3);
  std::ifstream in(path, std::ios::binary);
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), {});
  facecast_client* c = nullptr;
  ASSERT_EQ(facecast_connect_bytes(bytes.data(), bytes.size(), nullptr, &c), FACECAST_OK)
      << facecast_last_error();
  clients_.push_back(c);
  ASSERT_TRUE(WaitFor([&] { return Connected(c); }, 10000));
  // A bad replacement is refused and changes nothing.
  EXPECT_EQ(facecast_set_token_file(c, "/nonexistent/new.token"), FACECAST_ERR_TOKEN);
  EXPECT_EQ(facecast_set_token_bytes(c, bytes.data(), 100), FACECAST_ERR_TOKEN);
  EXPECT_TRUE(Connected(c));
  // A token for another participant: the handle reconnects as that one.
  ASSERT_EQ(facecast_set_token_file(c, server_.Token("room", 4).c_str()), FACECAST_OK);
  facecast_stats s;
  ASSERT_TRUE(WaitFor(
      [&] {
        return facecast_get_stats(c, &s) == FACECAST_OK && s.state == FACECAST_STATE_CONNECTED &&
               s.connects >= 2;
      },
      10000));
  facecast_event e;
  std::uint32_t last_connected_as = 0;
  while (facecast_poll_event(c, &e) == FACECAST_OK) {
    if (e.kind == FACECAST_EVENT_CONNECTED) last_connected_as = e.participant_id;
  }
  EXPECT_EQ(last_connected_as, 4u);
}

TEST_F(CApiSession, AnExpiredTokenAsksForANewOne) {
  const std::string expired = server_.Token("room", 5, "publish", "--ttl 1");
  std::this_thread::sleep_for(std::chrono::milliseconds(2100));  // Expiry is in whole seconds.
  facecast_client* c = Connect(expired);
  ASSERT_NE(c, nullptr);
  facecast_event e;
  ASSERT_TRUE(WaitFor([&] { return facecast_poll_event(c, &e) == FACECAST_OK; }, 5000));
  EXPECT_EQ(e.kind, FACECAST_EVENT_NEED_TOKEN);
  EXPECT_EQ(StateOf(c), FACECAST_STATE_NEED_TOKEN);
  facecast_frame f;
  ASSERT_EQ(facecast_frame_init(&f), FACECAST_OK);
  EXPECT_EQ(facecast_publish(c, &f), FACECAST_ERR_NOT_CONNECTED);
  EXPECT_NE(std::strstr(facecast_last_error(), "need_token"), nullptr) << facecast_last_error();
  // A fresh token from the back end: it connects.
  ASSERT_EQ(facecast_set_token_file(c, server_.Token("room", 5).c_str()), FACECAST_OK);
  ASSERT_TRUE(WaitFor([&] { return Connected(c); }, 10000));
  EXPECT_EQ(facecast_publish(c, &f), FACECAST_OK);
}

TEST_F(CApiSession, CallsFromManyThreadsAtOnce) {
  // The header: every call but disconnect may run concurrently on one handle. Two threads
  // publish through one handle while three sample, poll, list and count through another.
  facecast_client* alice = Connect(server_.Token("room", 1));
  facecast_client* viewer = Connect(server_.Token("room", 9, "subscribe"));
  ASSERT_TRUE(alice && viewer);
  ASSERT_TRUE(WaitFor([&] { return Connected(alice) && RosterSize(viewer) == 1; }, 10000));
  std::atomic<bool> stop{false};
  std::atomic<int> published{0}, sampled{0}, bad{0};
  std::vector<std::thread> threads;
  threads.reserve(5);
  for (int t = 0; t < 2; ++t) {
    threads.emplace_back([&] {
      while (!stop) {
        const facecast_frame f = PatternFrame(0.5f);
        if (facecast_publish(alice, &f) == FACECAST_OK) ++published;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    });
  }
  for (int t = 0; t < 3; ++t) {
    threads.emplace_back([&, t] {
      facecast_frame f;
      facecast_event e;
      facecast_stats s;
      facecast_member m[4];
      std::size_t n;
      while (!stop) {
        if (facecast_sample(viewer, 1, facecast_now_us(), &f, nullptr) == FACECAST_OK) {
          ++sampled;
          if (std::fabs(f.weights[5] - Pattern(5)) > kWireStep) ++bad;
        }
        if (t == 0) (void)facecast_poll_event(viewer, &e);
        if (t == 1 && facecast_roster(viewer, m, 4, &n) != FACECAST_OK) ++bad;
        if (t == 2 && facecast_get_stats(viewer, &s) != FACECAST_OK) ++bad;
      }
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  stop = true;
  for (std::thread& t : threads) t.join();
  facecast_stats sa;
  ASSERT_EQ(facecast_get_stats(alice, &sa), FACECAST_OK);
  EXPECT_EQ(sa.frames_sent, static_cast<std::uint64_t>(published.load()));
  EXPECT_GT(published, 100);
  EXPECT_GT(sampled, 100);
  EXPECT_EQ(bad, 0);
}

struct CallbackLog {
  std::mutex mutex;
  std::vector<facecast_event> events;
  std::vector<std::uint32_t> frames_from;
  std::vector<std::thread::id> threads;
  facecast_client* self = nullptr;
  std::atomic<int> busy_refusals{0};
  std::atomic<int> frames{0};
};

void OnEvent(void* user, const facecast_event* e) {
  auto* log = static_cast<CallbackLog*>(user);
  std::lock_guard lock(log->mutex);
  log->events.push_back(*e);
  log->threads.push_back(std::this_thread::get_id());
}

void OnFrame(void* user, const facecast_frame* f, facecast_sample_state) {
  auto* log = static_cast<CallbackLog*>(user);
  // The rules of the header: no re-entrant dispatch, no disconnect, no callback change.
  std::size_t n = 0;
  if (facecast_dispatch(log->self, &n) == FACECAST_ERR_BUSY) ++log->busy_refusals;
  if (facecast_disconnect(log->self) == FACECAST_ERR_BUSY) ++log->busy_refusals;
  if (facecast_set_frame_callback(log->self, nullptr, nullptr) == FACECAST_ERR_BUSY) {
    ++log->busy_refusals;
  }
  // ... but other calls are fine.
  facecast_stats s;
  EXPECT_EQ(facecast_get_stats(log->self, &s), FACECAST_OK);
  std::lock_guard lock(log->mutex);
  log->frames_from.push_back(f->participant_id);
  log->threads.push_back(std::this_thread::get_id());
  ++log->frames;
}

TEST_F(CApiSession, CallbacksRunInDispatchOnTheCallersThread) {
  facecast_client* alice = Connect(server_.Token("room", 1));
  facecast_client* viewer = Connect(server_.Token("room", 9, "subscribe"));
  ASSERT_TRUE(alice && viewer);
  CallbackLog log;
  log.self = viewer;
  ASSERT_EQ(facecast_set_event_callback(viewer, OnEvent, &log), FACECAST_OK);
  ASSERT_EQ(facecast_set_frame_callback(viewer, OnFrame, &log), FACECAST_OK);
  ASSERT_TRUE(WaitFor([&] { return Connected(alice) && RosterSize(viewer) == 1; }, 10000));
  std::atomic<bool> stop{false};
  std::thread publisher([&] {
    while (!stop) PublishFor(alice, 50);
  });
  std::size_t total = 0;
  ASSERT_TRUE(WaitFor(
      [&] {
        std::size_t calls = 0;
        EXPECT_EQ(facecast_dispatch(viewer, &calls), FACECAST_OK);
        total += calls;
        return log.frames > 20;
      },
      8000));
  stop = true;
  publisher.join();
  std::lock_guard lock(log.mutex);
  EXPECT_EQ(total, log.events.size() + log.frames_from.size());
  for (std::uint32_t id : log.frames_from) EXPECT_EQ(id, 1u);
  for (std::thread::id t : log.threads) EXPECT_EQ(t, std::this_thread::get_id());
  EXPECT_EQ(log.busy_refusals, 3 * log.frames);
  ASSERT_GE(log.events.size(), 2u);
  EXPECT_EQ(log.events[0].kind, FACECAST_EVENT_CONNECTED);
  EXPECT_EQ(log.events[1].kind, FACECAST_EVENT_JOINED);
  // With an event callback registered, dispatch took the events: none left to poll.
  facecast_event e;
  EXPECT_EQ(facecast_poll_event(viewer, &e), FACECAST_EMPTY);
}

TEST_F(CApiSession, ALibraryThreadDispatchesAtTheRateAsked) {
  facecast_client* alice = Connect(server_.Token("room", 1));
  ASSERT_NE(alice, nullptr);
  facecast_options o;
  ASSERT_EQ(facecast_options_init(&o), FACECAST_OK);
  o.dispatch_hz = 100;
  facecast_client* viewer = Connect(server_.Token("room", 9, "subscribe"), &o);
  ASSERT_NE(viewer, nullptr);
  CallbackLog log;
  log.self = viewer;
  ASSERT_EQ(facecast_set_frame_callback(viewer, OnFrame, &log), FACECAST_OK);
  ASSERT_TRUE(WaitFor([&] { return Connected(alice) && RosterSize(viewer) == 1; }, 10000));
  std::atomic<bool> stop{false};
  std::thread publisher([&] {
    while (!stop) PublishFor(alice, 50);
  });
  ASSERT_TRUE(WaitFor([&] { return log.frames > 0; }, 5000));
  const int before = log.frames;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  const int in_half_second = log.frames - before;
  // 100 Hz for 0.5 s is 50 calls; a loaded machine may run late, never much early.
  EXPECT_GE(in_half_second, 15);
  EXPECT_LE(in_half_second, 60);
  // Disconnecting stops the thread: no callback after facecast_disconnect() returns.
  ASSERT_EQ(facecast_disconnect(viewer), FACECAST_OK);
  Forget(viewer);
  const int at_disconnect = log.frames;
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(log.frames, at_disconnect);
  stop = true;
  publisher.join();
  std::lock_guard lock(log.mutex);
  for (std::thread::id t : log.threads) EXPECT_NE(t, std::this_thread::get_id());
  EXPECT_EQ(log.busy_refusals, 3 * at_disconnect);
}

}  // namespace
}  // namespace facecast::capi_testing
