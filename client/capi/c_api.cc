// libfacecast: the C API (facecast/facecast.h) over the C++ client library.
//
// Every entry point runs its body inside Guard(), which turns any exception into a status and a
// message, so none reaches C. Messages go into a fixed per-thread buffer: a failing call
// allocates nothing either, and publish/sample/dispatch stay allocation-free on every path.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdarg>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <mutex>
#include <new>
#include <span>
#include <thread>
#include <vector>

#include "facecast/client/client.h"
#include "facecast/facecast.h"
#include "facecast/protocol/drop_reason.h"
#include "facecast/protocol/token.h"
#include "facecast/shared/channels.h"
#include "facecast/shared/frame.h"

namespace fc = facecast;
namespace fcc = facecast::client;

// The C layout is the wire schema's: if channels.h changes, the header must change with it.
static_assert(FACECAST_CHANNEL_COUNT == fc::kChannelCount);
static_assert(FACECAST_UPPER_CHANNEL_COUNT == fc::kUpperChannelCount);
static_assert(FACECAST_SCHEMA_ID == fc::kFace28Schema.id);
static_assert(FACECAST_SCHEMA_VERSION == fc::kFace28Schema.version);
static_assert(FACECAST_CHANNEL_JAW_OPEN == fc::ChannelIndex("jawOpen"));
static_assert(FACECAST_CHANNEL_MOUTH_ROLL_UPPER == fc::ChannelIndex("mouthRollUpper"));
static_assert(FACECAST_CHANNEL_CHEEK_PUFF == fc::ChannelIndex("cheekPuff"));
static_assert(int{FACECAST_FLAG_UPPER_FACE_NO_CONTACT} == int{fc::kUpperFaceNoContact});
static_assert(int{FACECAST_FLAG_LOWER_FACE_LOST} == int{fc::kLowerFaceLost});
static_assert(int{FACECAST_FLAG_HEAD_POSE_LOST} == int{fc::kHeadPoseLost});
static_assert(int{FACECAST_FLAG_CALIBRATING} == int{fc::kCalibrating});
static_assert(int{FACECAST_FLAG_SIMULATED} == int{fc::kSimulated});
static_assert(int{FACECAST_FLAG_LIPS_NOT_FOUND} == int{fc::kLipsNotFound});
static_assert(FACECAST_ROLE_PUBLISH == static_cast<int>(fc::protocol::Role::kPublish));
static_assert(FACECAST_ROLE_SUBSCRIBE == static_cast<int>(fc::protocol::Role::kSubscribe));
static_assert(FACECAST_DISCONNECT_REPLACED ==
              static_cast<int>(fc::protocol::DisconnectReason::kReplaced));
static_assert(FACECAST_DENY_SERVER_FULL == static_cast<int>(fc::protocol::DenyReason::kServerFull));
static_assert(int{FACECAST_EVENT_NEED_TOKEN} == int{fcc::Event::kNeedToken});
static_assert(FACECAST_STATE_CLOSED == static_cast<int>(fcc::State::kClosed));
static_assert(FACECAST_SAMPLE_NEUTRAL == static_cast<int>(fcc::SampleState::kNeutral));
static_assert(FACECAST_DROP_REASON_SLOTS >= fc::protocol::kDropReasonCount);
// The layouts the header promises (and the C# declarations in client/README.md repeat).
static_assert(sizeof(facecast_frame) == 168);
static_assert(offsetof(facecast_frame, weights) == 16);
static_assert(offsetof(facecast_frame, position_m) == 128);
static_assert(offsetof(facecast_frame, rotation_wxyz) == 140);
static_assert(offsetof(facecast_frame, confidence) == 156);
static_assert(offsetof(facecast_frame, flags) == 160);
static_assert(sizeof(facecast_event) == 32);
static_assert(sizeof(facecast_member) == 8);
static_assert(sizeof(facecast_stats) == 344);
static_assert(sizeof(facecast_member_stats) == 40);
static_assert(sizeof(facecast_options) == 40);

struct facecast_client {
  std::unique_ptr<fcc::Client> client;
  fc::protocol::Role role = fc::protocol::Role::kPublish;
  std::uint32_t participant_id = 0;

  // Publishing: frame numbers advance only for frames that went out, so receivers' loss
  // estimates see no gaps that are not losses.
  std::mutex publish_mutex;
  std::uint32_t next_sequence = 1;

  // Callbacks, and the roster dispatch samples (its capacity is kept: no allocation per call).
  std::mutex dispatch_mutex;
  facecast_event_callback event_callback = nullptr;
  void* event_user = nullptr;
  facecast_frame_callback frame_callback = nullptr;
  void* frame_user = nullptr;
  std::vector<fcc::Member> dispatch_roster;

  // The library's dispatch thread (options.dispatch_hz > 0).
  std::thread dispatch_thread;
  std::mutex stop_mutex;
  std::condition_variable stop_cv;
  bool dispatching = false;
};

namespace {

thread_local char t_error[1024] = "";
// The handle whose callback this thread is running, if any (see CALLBACKS in the header).
thread_local const facecast_client* t_in_callback = nullptr;

facecast_status Fail(facecast_status status, const char* format, ...)
    __attribute__((format(printf, 2, 3)));
facecast_status Fail(facecast_status status, const char* format, ...) {
  va_list args;
  va_start(args, format);
  std::vsnprintf(t_error, sizeof t_error, format, args);
  va_end(args);
  return status;
}

// Runs `body`, turning every exception into a status: nothing unwinds into C.
template <typename Body>
facecast_status Guard(const char* function, Body&& body) noexcept {
  try {
    return body();
  } catch (const std::bad_alloc&) {
    return Fail(FACECAST_ERR_OUT_OF_MEMORY, "%s: out of memory", function);
  } catch (const std::exception& e) {
    return Fail(FACECAST_ERR_INTERNAL, "%s: internal error: %s", function, e.what());
  } catch (...) {
    return Fail(FACECAST_ERR_INTERNAL, "%s: internal error (an unknown exception)", function);
  }
}

class CallbackScope {
 public:
  explicit CallbackScope(const facecast_client* c) : saved_(t_in_callback) { t_in_callback = c; }
  ~CallbackScope() { t_in_callback = saved_; }
  CallbackScope(const CallbackScope&) = delete;
  CallbackScope& operator=(const CallbackScope&) = delete;

 private:
  const facecast_client* saved_;
};

bool Finite(float v) { return std::isfinite(v); }

fc::Frame FromC(const facecast_frame& in) {
  fc::Frame f;
  f.participant_id = in.participant_id;
  f.sequence = in.sequence;
  f.capture_time_us = in.capture_time_us;
  std::copy(std::begin(in.weights), std::end(in.weights), f.weights.begin());
  std::copy(std::begin(in.position_m), std::end(in.position_m), f.head.position_m.begin());
  std::copy(std::begin(in.rotation_wxyz), std::end(in.rotation_wxyz), f.head.rotation_wxyz.begin());
  f.confidence = in.confidence;
  f.flags = in.flags;
  return f;
}

void ToC(const fc::Frame& in, facecast_frame* out) {
  std::memset(out, 0, sizeof *out);
  out->participant_id = in.participant_id;
  out->sequence = in.sequence;
  out->capture_time_us = in.capture_time_us;
  std::copy(in.weights.begin(), in.weights.end(), out->weights);
  std::copy(in.head.position_m.begin(), in.head.position_m.end(), out->position_m);
  std::copy(in.head.rotation_wxyz.begin(), in.head.rotation_wxyz.end(), out->rotation_wxyz);
  out->confidence = in.confidence;
  out->flags = in.flags;
}

void ToC(const fcc::Event& in, facecast_event* out) {
  std::memset(out, 0, sizeof *out);
  out->kind = static_cast<std::int32_t>(in.kind);
  out->participant_id = in.participant_id;
  out->role = static_cast<std::int32_t>(in.role);
  out->reason = static_cast<std::int32_t>(in.reason);
  out->deny_reason = static_cast<std::int32_t>(in.deny_reason);
  out->time_us = in.time_us;
}

// The options a C caller gave, checked, as EngineOptions (without the token).
facecast_status ReadOptions(const facecast_options* in, fcc::EngineOptions* out, double* hz) {
  facecast_options o;
  facecast_options_init(&o);
  if (in != nullptr) {
    if (in->struct_size < sizeof(facecast_options)) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT,
                  "options.struct_size is %u, expected %zu: fill the options with "
                  "facecast_options_init() first",
                  static_cast<unsigned>(in->struct_size), sizeof(facecast_options));
    }
    o = *in;  // A newer caller's larger struct: the fields this version knows come first.
  }
  if (!(o.dispatch_hz >= 0.0 && o.dispatch_hz <= 10000.0)) {
    return Fail(FACECAST_ERR_INVALID_ARGUMENT,
                "options.dispatch_hz is %g: expected 0 (dispatch on your thread) or a rate in "
                "(0, 10000] Hz",
                o.dispatch_hz);
  }
  if (o.server_override != nullptr) out->server_override = o.server_override;
  out->auto_reconnect = o.auto_reconnect != 0;
  out->jitter.min_delay_ms = o.min_delay_ms;
  out->jitter.max_delay_ms = o.max_delay_ms;
  std::string why;
  if (!out->jitter.IsValid(&why)) {
    return Fail(FACECAST_ERR_INVALID_ARGUMENT, "options: %s", why.c_str());
  }
  *hz = o.dispatch_hz;
  return FACECAST_OK;
}

facecast_status TokenFromFile(const char* function, const char* path,
                              fc::protocol::ConnectToken* out) {
  if (path == nullptr)
    return Fail(FACECAST_ERR_INVALID_ARGUMENT, "%s: token_path is NULL", function);
  auto token = fc::protocol::ReadTokenFile(path);
  if (!token.ok()) return Fail(FACECAST_ERR_TOKEN, "%s: %s", function, token.message().c_str());
  *out = *token;
  return FACECAST_OK;
}

facecast_status TokenFromBytes(const char* function, const void* bytes, std::size_t size,
                               fc::protocol::ConnectToken* out) {
  if (bytes == nullptr) return Fail(FACECAST_ERR_INVALID_ARGUMENT, "%s: token is NULL", function);
  if (size != fc::protocol::kConnectTokenBytes && size != fc::protocol::kConnectTokenBytesV1) {
    return Fail(FACECAST_ERR_TOKEN,
                "%s: a token is %zu bytes (the file facecast-token writes; %zu for an older "
                "FCTOKEN1 token), these are %zu",
                function, fc::protocol::kConnectTokenBytes, fc::protocol::kConnectTokenBytesV1,
                size);
  }
  auto token = fc::protocol::ParseToken(std::span(static_cast<const std::uint8_t*>(bytes), size));
  if (!token.ok()) return Fail(FACECAST_ERR_TOKEN, "%s: %s", function, token.message().c_str());
  *out = *token;
  return FACECAST_OK;
}

facecast_status Dispatch(facecast_client* c, std::size_t* calls) {
  if (t_in_callback == c) {
    return Fail(FACECAST_ERR_BUSY, "facecast_dispatch: called from one of its own callbacks");
  }
  std::lock_guard lock(c->dispatch_mutex);
  CallbackScope scope(c);
  std::size_t n = 0;
  if (c->event_callback != nullptr) {
    fcc::Event e;
    facecast_event ce;
    while (c->client->PollEvent(&e)) {
      ToC(e, &ce);
      c->event_callback(c->event_user, &ce);
      ++n;
    }
  }
  if (c->frame_callback != nullptr) {
    c->client->Roster(&c->dispatch_roster);
    const std::uint64_t now = fcc::Client::NowUs();
    fc::Frame f;
    fcc::SampleState state;
    facecast_frame cf;
    for (const fcc::Member& m : c->dispatch_roster) {
      if (!c->client->Sample(m.participant_id, now, &f, &state)) continue;
      ToC(f, &cf);
      c->frame_callback(c->frame_user, &cf, static_cast<facecast_sample_state>(state));
      ++n;
    }
  }
  if (calls != nullptr) *calls = n;
  return FACECAST_OK;
}

void DispatchLoop(facecast_client* c, double hz) {
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(1.0 / hz));
  auto next = std::chrono::steady_clock::now();
  std::unique_lock lock(c->stop_mutex);
  for (;;) {
    next = std::max(next + period, std::chrono::steady_clock::now());
    if (c->stop_cv.wait_until(lock, next, [c] { return !c->dispatching; })) return;
    lock.unlock();
    Guard("facecast dispatch thread", [c] { return Dispatch(c, nullptr); });
    lock.lock();
  }
}

facecast_status Connect(const char* function, const fc::protocol::ConnectToken& token,
                        const facecast_options* options, facecast_client** out) {
  fcc::EngineOptions engine;
  double hz = 0;
  if (const facecast_status s = ReadOptions(options, &engine, &hz); s != FACECAST_OK) return s;
  engine.token = token;
  auto created = fcc::Client::Create(engine);
  if (!created.ok()) {
    const std::string& why = created.message();
    const bool token_problem = why.rfind("token", 0) == 0;
    return Fail(token_problem ? FACECAST_ERR_TOKEN : FACECAST_ERR_NETWORK, "%s: %s", function,
                why.c_str());
  }
  auto c = std::make_unique<facecast_client>();
  c->client = std::move(created.value());
  c->role = token.role;
  c->participant_id = token.participant_id;
  c->dispatch_roster.reserve(64);
  if (hz > 0) {
    c->dispatching = true;
    facecast_client* raw = c.get();
    c->dispatch_thread = std::thread([raw, hz] { DispatchLoop(raw, hz); });
  }
  *out = c.release();
  return FACECAST_OK;
}

bool InitCrypto(const char* function, facecast_status* status) {
  if (fc::protocol::InitCrypto()) return true;
  *status =
      Fail(FACECAST_ERR_INTERNAL, "%s: libsodium cannot initialise on this machine", function);
  return false;
}

const char* StateName(fcc::State s) { return fcc::ToString(s); }

}  // namespace

extern "C" {

// Every function returning a status runs inside Guard(). The five that return a string or the
// clock (last_error, status_name, channel_name, drop_reason_name, now_us) only read constants and
// the clock: nothing in them can throw, and noexcept would end the process before an exception
// reached C anyway.

const char* facecast_last_error(void) noexcept { return t_error; }

const char* facecast_status_name(int status) noexcept {
  switch (status) {
    case FACECAST_OK:
      return "FACECAST_OK";
    case FACECAST_EMPTY:
      return "FACECAST_EMPTY";
    case FACECAST_ERR_INVALID_ARGUMENT:
      return "FACECAST_ERR_INVALID_ARGUMENT";
    case FACECAST_ERR_TOKEN:
      return "FACECAST_ERR_TOKEN";
    case FACECAST_ERR_NOT_CONNECTED:
      return "FACECAST_ERR_NOT_CONNECTED";
    case FACECAST_ERR_ROLE:
      return "FACECAST_ERR_ROLE";
    case FACECAST_ERR_NOT_FOUND:
      return "FACECAST_ERR_NOT_FOUND";
    case FACECAST_ERR_NETWORK:
      return "FACECAST_ERR_NETWORK";
    case FACECAST_ERR_BUSY:
      return "FACECAST_ERR_BUSY";
    case FACECAST_ERR_OUT_OF_MEMORY:
      return "FACECAST_ERR_OUT_OF_MEMORY";
    case FACECAST_ERR_INTERNAL:
      return "FACECAST_ERR_INTERNAL";
    default:
      return "unknown status";
  }
}

facecast_status facecast_version(int* major, int* minor, int* patch) noexcept {
  return Guard("facecast_version", [&] {
    if (major == nullptr || minor == nullptr || patch == nullptr) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT, "facecast_version: NULL output pointer");
    }
    *major = FACECAST_VERSION_MAJOR;
    *minor = FACECAST_VERSION_MINOR;
    *patch = FACECAST_VERSION_PATCH;
    return FACECAST_OK;
  });
}

facecast_status facecast_schema(int* id, int* version, int* channel_count) noexcept {
  return Guard("facecast_schema", [&] {
    if (id == nullptr || version == nullptr || channel_count == nullptr) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT, "facecast_schema: NULL output pointer");
    }
    *id = fc::kFace28Schema.id;
    *version = fc::kFace28Schema.version;
    *channel_count = fc::kChannelCount;
    return FACECAST_OK;
  });
}

const char* facecast_channel_name(int index) noexcept {
  if (index < 0 || index >= fc::kChannelCount) return nullptr;
  // The names are string literals (channels.h), so they end in a NUL.
  return fc::kChannels[index].name.data();
}

const char* facecast_drop_reason_name(int index) noexcept {
  if (index < 0 || index >= fc::protocol::kDropReasonCount) return nullptr;
  return fc::protocol::ToString(static_cast<fc::protocol::DropReason>(index));
}

uint64_t facecast_now_us(void) noexcept { return fcc::Client::NowUs(); }

facecast_status facecast_options_init(facecast_options* options) noexcept {
  return Guard("facecast_options_init", [&] {
    if (options == nullptr) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT, "facecast_options_init: options is NULL");
    }
    const fc::client::JitterOptions jitter;
    std::memset(options, 0, sizeof *options);
    options->struct_size = sizeof *options;
    options->auto_reconnect = 1;
    options->server_override = nullptr;
    options->dispatch_hz = 0.0;
    options->min_delay_ms = jitter.min_delay_ms;
    options->max_delay_ms = jitter.max_delay_ms;
    return FACECAST_OK;
  });
}

facecast_status facecast_frame_init(facecast_frame* frame) noexcept {
  return Guard("facecast_frame_init", [&] {
    if (frame == nullptr) return Fail(FACECAST_ERR_INVALID_ARGUMENT, "facecast_frame_init: NULL");
    ToC(fc::Frame{}, frame);
    return FACECAST_OK;
  });
}

facecast_status facecast_connect_file(const char* token_path, const facecast_options* options,
                                      facecast_client** out) noexcept {
  return Guard("facecast_connect_file", [&] {
    constexpr const char* kFn = "facecast_connect_file";
    if (out == nullptr) return Fail(FACECAST_ERR_INVALID_ARGUMENT, "%s: out is NULL", kFn);
    *out = nullptr;
    facecast_status s;
    if (!InitCrypto(kFn, &s)) return s;
    fc::protocol::ConnectToken token;
    if ((s = TokenFromFile(kFn, token_path, &token)) != FACECAST_OK) return s;
    return Connect(kFn, token, options, out);
  });
}

facecast_status facecast_connect_bytes(const void* token_bytes, size_t size,
                                       const facecast_options* options,
                                       facecast_client** out) noexcept {
  return Guard("facecast_connect_bytes", [&] {
    constexpr const char* kFn = "facecast_connect_bytes";
    if (out == nullptr) return Fail(FACECAST_ERR_INVALID_ARGUMENT, "%s: out is NULL", kFn);
    *out = nullptr;
    facecast_status s;
    if (!InitCrypto(kFn, &s)) return s;
    fc::protocol::ConnectToken token;
    if ((s = TokenFromBytes(kFn, token_bytes, size, &token)) != FACECAST_OK) return s;
    return Connect(kFn, token, options, out);
  });
}

facecast_status facecast_set_token_file(facecast_client* client, const char* token_path) noexcept {
  return Guard("facecast_set_token_file", [&] {
    constexpr const char* kFn = "facecast_set_token_file";
    if (client == nullptr) return Fail(FACECAST_ERR_INVALID_ARGUMENT, "%s: client is NULL", kFn);
    fc::protocol::ConnectToken token;
    if (const facecast_status s = TokenFromFile(kFn, token_path, &token); s != FACECAST_OK) {
      return s;
    }
    client->client->SetToken(token);
    return FACECAST_OK;
  });
}

facecast_status facecast_set_token_bytes(facecast_client* client, const void* token_bytes,
                                         size_t size) noexcept {
  return Guard("facecast_set_token_bytes", [&] {
    constexpr const char* kFn = "facecast_set_token_bytes";
    if (client == nullptr) return Fail(FACECAST_ERR_INVALID_ARGUMENT, "%s: client is NULL", kFn);
    fc::protocol::ConnectToken token;
    if (const facecast_status s = TokenFromBytes(kFn, token_bytes, size, &token);
        s != FACECAST_OK) {
      return s;
    }
    client->client->SetToken(token);
    return FACECAST_OK;
  });
}

facecast_status facecast_disconnect(facecast_client* client) noexcept {
  return Guard("facecast_disconnect", [&] {
    if (client == nullptr) return FACECAST_OK;
    if (t_in_callback == client) {
      return Fail(FACECAST_ERR_BUSY, "facecast_disconnect: called from one of its own callbacks");
    }
    std::unique_ptr<facecast_client> owned(client);
    {
      std::lock_guard lock(owned->stop_mutex);
      owned->dispatching = false;
    }
    owned->stop_cv.notify_all();
    if (owned->dispatch_thread.joinable()) owned->dispatch_thread.join();
    owned->client->Close();
    return FACECAST_OK;
  });
}

facecast_status facecast_publish(facecast_client* client, const facecast_frame* frame) noexcept {
  return Guard("facecast_publish", [&] {
    if (client == nullptr || frame == nullptr) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT, "facecast_publish: %s is NULL",
                  client == nullptr ? "client" : "frame");
    }
    if (client->role != fc::protocol::Role::kPublish) {
      return Fail(FACECAST_ERR_ROLE,
                  "facecast_publish: this token (participant %u) is subscribe-only; publishing "
                  "needs a token issued with --role publish",
                  client->participant_id);
    }
    fc::Frame f = FromC(*frame);
    if (f.capture_time_us == 0) f.capture_time_us = fcc::Client::NowUs();
    if (!std::all_of(f.weights.begin(), f.weights.end(), Finite) || !Finite(f.confidence)) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT,
                  "facecast_publish: weights and confidence must be finite numbers in [0, 1]");
    }
    std::lock_guard lock(client->publish_mutex);
    f.sequence = client->next_sequence;
    if (!client->client->Publish(f)) {
      return Fail(FACECAST_ERR_NOT_CONNECTED, "facecast_publish: not connected (state %s)",
                  StateName(client->client->state()));
    }
    ++client->next_sequence;
    return FACECAST_OK;
  });
}

facecast_status facecast_poll_event(facecast_client* client, facecast_event* out) noexcept {
  return Guard("facecast_poll_event", [&] {
    if (client == nullptr || out == nullptr) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT, "facecast_poll_event: NULL argument");
    }
    fcc::Event e;
    if (!client->client->PollEvent(&e)) return FACECAST_EMPTY;
    ToC(e, out);
    return FACECAST_OK;
  });
}

facecast_status facecast_roster(facecast_client* client, facecast_member* out, size_t capacity,
                                size_t* count) noexcept {
  return Guard("facecast_roster", [&] {
    if (client == nullptr || count == nullptr || (out == nullptr && capacity > 0)) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT,
                  "facecast_roster: NULL argument (out may be NULL only with capacity 0)");
    }
    const std::vector<fcc::Member> roster = client->client->Roster();
    *count = roster.size();
    for (std::size_t i = 0; i < roster.size() && i < capacity; ++i) {
      out[i].participant_id = roster[i].participant_id;
      out[i].role = static_cast<std::int32_t>(roster[i].role);
    }
    return FACECAST_OK;
  });
}

facecast_status facecast_sample(facecast_client* client, uint32_t participant_id, uint64_t now_us,
                                facecast_frame* out, facecast_sample_state* state) noexcept {
  return Guard("facecast_sample", [&] {
    if (client == nullptr || out == nullptr) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT, "facecast_sample: NULL argument");
    }
    fc::Frame f;
    fcc::SampleState s;
    if (!client->client->Sample(participant_id, now_us, &f, &s)) {
      return Fail(FACECAST_ERR_NOT_FOUND,
                  "facecast_sample: participant %u is not in the roster or has sent nothing yet",
                  participant_id);
    }
    ToC(f, out);
    if (state != nullptr) *state = static_cast<facecast_sample_state>(s);
    return FACECAST_OK;
  });
}

facecast_status facecast_set_event_callback(facecast_client* client,
                                            facecast_event_callback callback, void* user) noexcept {
  return Guard("facecast_set_event_callback", [&] {
    if (client == nullptr) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT, "facecast_set_event_callback: client is NULL");
    }
    if (t_in_callback == client) {
      return Fail(FACECAST_ERR_BUSY, "facecast_set_event_callback: called from a callback");
    }
    std::lock_guard lock(client->dispatch_mutex);
    client->event_callback = callback;
    client->event_user = user;
    return FACECAST_OK;
  });
}

facecast_status facecast_set_frame_callback(facecast_client* client,
                                            facecast_frame_callback callback, void* user) noexcept {
  return Guard("facecast_set_frame_callback", [&] {
    if (client == nullptr) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT, "facecast_set_frame_callback: client is NULL");
    }
    if (t_in_callback == client) {
      return Fail(FACECAST_ERR_BUSY, "facecast_set_frame_callback: called from a callback");
    }
    std::lock_guard lock(client->dispatch_mutex);
    client->frame_callback = callback;
    client->frame_user = user;
    return FACECAST_OK;
  });
}

facecast_status facecast_dispatch(facecast_client* client, size_t* calls) noexcept {
  return Guard("facecast_dispatch", [&] {
    if (client == nullptr) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT, "facecast_dispatch: client is NULL");
    }
    return Dispatch(client, calls);
  });
}

facecast_status facecast_get_stats(facecast_client* client, facecast_stats* out) noexcept {
  return Guard("facecast_get_stats", [&] {
    if (client == nullptr || out == nullptr) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT, "facecast_get_stats: NULL argument");
    }
    const fcc::EngineStats s = client->client->stats();
    const fcc::ClockEstimate clock = client->client->clock();
    std::memset(out, 0, sizeof *out);
    out->state = static_cast<std::int32_t>(client->client->state());
    out->participant_id = client->participant_id;
    out->role = static_cast<std::int32_t>(client->role);
    out->clock_valid = clock.valid ? 1 : 0;
    out->clock_offset_us = clock.offset_us;
    out->clock_rtt_us = clock.rtt_us;
    out->packets_in = s.packets_in;
    out->packets_out = s.packets_out;
    out->frames_sent = s.frames_sent;
    out->frames_received = s.frames_received;
    out->dropped = s.dropped;
    std::copy(s.dropped_by_reason.begin(), s.dropped_by_reason.end(), out->dropped_by_reason);
    out->connects = s.connects;
    out->events_dropped = s.events_dropped;
    return FACECAST_OK;
  });
}

facecast_status facecast_get_member_stats(facecast_client* client, uint32_t participant_id,
                                          facecast_member_stats* out) noexcept {
  return Guard("facecast_get_member_stats", [&] {
    if (client == nullptr || out == nullptr) {
      return Fail(FACECAST_ERR_INVALID_ARGUMENT, "facecast_get_member_stats: NULL argument");
    }
    fcc::MemberStats s;
    if (!client->client->Stats(participant_id, &s)) {
      return Fail(FACECAST_ERR_NOT_FOUND,
                  "facecast_get_member_stats: participant %u is not in the roster", participant_id);
    }
    out->frames_received = s.frames_received;
    out->last_arrival_us = s.last_arrival_us;
    out->buffer_delay_ms = s.buffer_delay_ms;
    out->jitter_ms = s.jitter_ms;
    out->loss = s.loss;
    return FACECAST_OK;
  });
}

}  // extern "C"
