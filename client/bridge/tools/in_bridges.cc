// The -in bridges: a performer application's UDP stream (VMC, Live Link Face) becomes a publishing
// participant. Every datagram is judged before it is trusted; what is wrong with one is counted and
// logged at most a few times a second, and the bridge goes on.
#include <chrono>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "commands.h"
#include "facecast/bridge/live_link.h"
#include "facecast/bridge/udp.h"
#include "facecast/bridge/vmc.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/flags.h"
#include "facecast/shared/log.h"
#include "session.h"

namespace facecast::bridge_tool {
namespace {

using bridge::UdpSocket;

struct InOptions {
  std::string listen, server;
  client::TokenChoice token;
  double seconds = 0;
  bool quiet = false;
};

void AddInFlags(FlagParser* flags, InOptions* o, const char* default_listen) {
  o->listen = default_listen;
  flags->AddString("listen", &o->listen, "HOST:PORT",
                   std::string("where the performer sends to (default ") + default_listen + ")");
  client::AddTokenFlags(flags, &o->token, "connect token from facecast-token (role publish)");
  flags->AddString("server", &o->server, "HOST:PORT",
                   "the rendezvous server (default: the token's)");
  flags->AddDouble("seconds", &o->seconds, "T", "stop after T seconds (default: until SIGINT)");
  flags->AddBool("quiet", &o->quiet, "no status lines (errors only)");
  flags->AddLogLevel();
}

// Decodes one datagram; true with *frame filled when it completes a frame to publish.
using Decode = std::function<bool(std::span<const std::uint8_t> datagram, Frame* frame)>;
// The decoder's counters for the status line: "0 rejected (...)".
using Describe = std::function<std::string()>;

int RunIn(const char* program, const InOptions& o, const Decode& decode, const Describe& describe) {
  Result<std::unique_ptr<UdpSocket>> listening = UdpSocket::Listen(o.listen);
  if (!listening.ok()) return Fail(program, listening.message());
  std::unique_ptr<UdpSocket> socket = std::move(listening).value();
  int exit_code = 0;
  client::TokenChoice token = o.token;
  token.limit_s = o.seconds;  // Waiting for a token never outlasts --seconds.
  std::optional<Session> session = Join(program, token, o.server, Role::kPublish, &exit_code);
  if (!session) return exit_code;
  InstallStopHandler();
  if (!o.quiet)
    std::fprintf(stderr, "%s: listening on %s (port %u)\n", program, o.listen.c_str(),
                 socket->port());
  client::Client& client = *session->client;
  std::vector<std::uint8_t> buffer(bridge::kMaxOscDatagram);
  const auto start = std::chrono::steady_clock::now();
  EverySecond report;
  std::uint64_t datagrams = 0, published = 0, not_connected = 0, total_published = 0;
  std::uint32_t sequence = 0;
  Frame frame, last;
  while (!StopRequested()) {
    if (o.seconds > 0 &&
        std::chrono::steady_clock::now() - start > std::chrono::duration<double>(o.seconds))
      break;
    if (!Follow(program, *session, o.quiet)) {
      client.Close();
      return 1;
    }
    const long n = socket->Receive(buffer, 20);
    if (n > 0) {
      ++datagrams;
      // MSG_TRUNC: a datagram over 64 KiB cannot be UDP over IPv4; cut to what we have.
      const std::size_t size = std::min(static_cast<std::size_t>(n), buffer.size());
      if (decode({buffer.data(), size}, &frame)) {
        frame.sequence = sequence++;
        frame.capture_time_us = client::Client::NowUs();
        if (client.Publish(frame)) {
          ++published;
          ++total_published;
        } else {
          ++not_connected;
        }
        last = frame;
      }
    }
    if (report.Due() && !o.quiet) {
      std::fprintf(stderr, "%s: %llu datagrams/s in, %llu frames/s published%s; %s; %s\n", program,
                   static_cast<unsigned long long>(datagrams),
                   static_cast<unsigned long long>(published),
                   not_connected ? " (some while not connected)" : "", describe().c_str(),
                   total_published ? TopWeights(last).c_str() : "no frame yet");
      datagrams = published = not_connected = 0;
    }
  }
  client.Close();
  return 0;
}

}  // namespace

int RunVmcIn(int argc, char** argv) {
  InOptions o;
  FlagParser flags(
      argv[0], "--token FILE [--listen HOST:PORT] [options]",
      "Listens for a VMC performer application (its 'VMC protocol send' to this address) and\n"
      "publishes it into the session: /VMC/Ext/Blend/Val values with ARKit names (any\n"
      "spelling) become our 28 channels, each /VMC/Ext/Blend/Apply one frame; /VMC/Ext/Root/Pos\n"
      "and /VMC/Ext/Bone/Pos Head become the head pose. Names that are not ours are counted\n"
      "and ignored (a performer that sends only VRM presets gets their inverse mapping);\n"
      "malformed OSC, wrong types, NaN, out-of-range values and oversized bundles\n"
      "are counted and logged, never applied.");
  AddInFlags(&flags, &o, "127.0.0.1:39539");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  bridge::VmcDecoder decoder;
  return RunIn(
      argv[0], o,
      [&](std::span<const std::uint8_t> datagram, Frame* frame) {
        if (!decoder.Handle(datagram)) return false;
        *frame = decoder.frame();
        return true;
      },
      [&] {
        const bridge::OscReadStats& s = decoder.osc_stats();
        const bridge::VmcReceiveStats& v = decoder.stats();
        char text[256];
        std::snprintf(text, sizeof text,
                      "%llu rejected in all (malformed %llu, wrong types %llu, NaN/out of range "
                      "%llu, too large %llu), %llu names not ours, %llu VRM preset values",
                      static_cast<unsigned long long>(s.rejected()),
                      static_cast<unsigned long long>(s.malformed),
                      static_cast<unsigned long long>(s.wrong_types),
                      static_cast<unsigned long long>(s.bad_values),
                      static_cast<unsigned long long>(s.too_large),
                      static_cast<unsigned long long>(v.foreign_names),
                      static_cast<unsigned long long>(v.vrm_presets));
        return std::string(text);
      });
}

int RunLiveLinkIn(int argc, char** argv) {
  InOptions o;
  std::string subject;
  FlagParser flags(
      argv[0], "--token FILE [--listen HOST:11111] [--subject NAME] [options]",
      "Listens for the Live Link Face iPhone app (Settings, Live Link, add this computer's\n"
      "address; port 11111) and publishes its face into the session: the 28 of its 52 ARKit\n"
      "blend shapes that are our channels, the head rotation from its head angles.\n"
      "Malformed datagrams (truncated, another version, a bad count...) are counted and\n"
      "logged with the field and byte offset, never applied.");
  AddInFlags(&flags, &o, "0.0.0.0:11111");
  flags.AddString("subject", &subject, "NAME",
                  "take only this subject's frames (default: every subject)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  bridge::LiveLinkPacket packet;
  std::array<std::uint64_t, bridge::kLiveLinkErrorCount> errors{};
  std::uint64_t non_finite = 0, out_of_range = 0, other_subject = 0;
  RateLimitedLog limit(5, std::chrono::seconds(1));
  auto warn = [&](const char* format, auto... args) {
    std::uint64_t suppressed = 0;
    if (!limit.Allow(&suppressed)) return;
    char line[256];
    std::snprintf(line, sizeof line, format, args...);
    FACECAST_LOG_WARNING("%s: %s%s", argv[0], line,
                         suppressed ? " (more such lines were suppressed)" : "");
  };
  return RunIn(
      argv[0], o,
      [&](std::span<const std::uint8_t> datagram, Frame* frame) {
        const bridge::LiveLinkDecodeError e = bridge::DecodeLiveLink(datagram, &packet);
        if (e.error != bridge::LiveLinkError::kNone) {
          ++errors[static_cast<int>(e.error)];
          warn(
              "dropped a %zu-byte datagram: %s in field '%s' at byte %zu (a Live Link Face "
              "version-6 datagram is %zu..%zu bytes)",
              datagram.size(), bridge::ToString(e.error), e.field, e.offset,
              bridge::kLiveLinkMinBytes, bridge::kLiveLinkMaxBytes);
          return false;
        }
        if (!subject.empty() && packet.subject_view() != subject) {
          ++other_subject;
          return false;
        }
        Frame f;
        const bridge::LiveLinkValueCheck check = bridge::LiveLinkToFrame(packet, &f);
        if (check.non_finite > 0) {
          ++non_finite;
          warn("dropped a datagram with %d NaN or infinite values", check.non_finite);
          return false;
        }
        if (check.out_of_range > 0) {
          ++out_of_range;
          warn("%d values out of range in a datagram, clamped", check.out_of_range);
        }
        *frame = f;
        return true;
      },
      [&] {
        std::uint64_t malformed = 0;
        for (std::uint64_t n : errors) malformed += n;
        char text[320];
        std::snprintf(
            text, sizeof text,
            "%llu malformed (truncated %llu, version %llu, name %llu, count %llu, rate %llu, "
            "trailing %llu), %llu with NaN, %llu clamped, %llu other subjects",
            static_cast<unsigned long long>(malformed), static_cast<unsigned long long>(errors[1]),
            static_cast<unsigned long long>(errors[2]), static_cast<unsigned long long>(errors[3]),
            static_cast<unsigned long long>(errors[4]), static_cast<unsigned long long>(errors[5]),
            static_cast<unsigned long long>(errors[6]), static_cast<unsigned long long>(non_finite),
            static_cast<unsigned long long>(out_of_range),
            static_cast<unsigned long long>(other_subject));
        return std::string(text);
      });
}

}  // namespace facecast::bridge_tool
