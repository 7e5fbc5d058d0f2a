// The -out bridges: a session member's face, sampled from the client library's jitter buffer at a
// fixed rate, to VRChat (OSC parameters), a VMC receiver or Unreal's Live Link.
#include <chrono>
#include <cstdio>
#include <functional>
#include <string>
#include <thread>

#include "commands.h"
#include "facecast/bridge/live_link.h"
#include "facecast/bridge/udp.h"
#include "facecast/bridge/vmc.h"
#include "facecast/bridge/vrchat.h"
#include "facecast/shared/cli.h"
#include "facecast/shared/flags.h"
#include "session.h"

namespace facecast::bridge_tool {
namespace {

using bridge::UdpSocket;

const char* StateName(client::SampleState state) {
  switch (state) {
    case client::SampleState::kInterpolated:
      return "interpolated";
    case client::SampleState::kHeld:
      return "held";
    case client::SampleState::kFading:
      return "fading (no frames)";
    case client::SampleState::kNeutral:
      return "neutral (no frames)";
  }
  return "?";
}

struct OutOptions {
  std::string server, to;
  client::TokenChoice token;
  std::int64_t participant = 0;  // 0: the first publisher in the roster.
  double rate_hz = 60;
  double seconds = 0;  // 0: until stopped.
  bool quiet = false;
};

void AddOutFlags(FlagParser* flags, OutOptions* o, const char* default_to, double default_rate) {
  o->to = default_to;
  o->rate_hz = default_rate;
  // --participant is whom to follow here, so the token service's own id is --token-participant.
  client::AddTokenFlags(flags, &o->token,
                        "connect token from facecast-token (subscribe, or publish)",
                        "token-participant");
  flags->AddString("server", &o->server, "HOST:PORT",
                   "the rendezvous server (default: the token's)");
  flags->AddString("to", &o->to, "HOST:PORT",
                   std::string("where to send (default ") + default_to + ")");
  flags->AddInt("participant", &o->participant, "ID",
                "whose face to send (default: the first publisher in the session)");
  char rate_help[96];
  std::snprintf(rate_help, sizeof rate_help, "samples per second (default %g)", default_rate);
  flags->AddDouble("rate", &o->rate_hz, "HZ", rate_help);
  flags->AddDouble("seconds", &o->seconds, "T", "stop after T seconds (default: until SIGINT)");
  flags->AddBool("quiet", &o->quiet, "no status lines (errors only)");
  flags->AddLogLevel();
}

// What a bridge does with each sampled frame: returns the number of datagrams it sent.
using Sink = std::function<int(const Frame& frame, std::uint64_t now_us)>;

// Picks the participant, samples it at the rate, hands each frame to the sink, and prints the
// rates and last values once a second.
int RunOut(const char* program, const OutOptions& o, double max_rate, UdpSocket* socket,
           const Sink& sink) {
  if (!(o.rate_hz > 0 && o.rate_hz <= max_rate)) {
    std::fprintf(stderr, "%s: --rate must be in (0, %g], got %g\n", program, max_rate, o.rate_hz);
    return 2;
  }
  if (o.participant < 0 || o.participant > 0xffffffffLL) {
    std::fprintf(stderr, "%s: --participant must be a participant id (1..4294967295)\n", program);
    return 2;
  }
  int exit_code = 0;
  client::TokenChoice token = o.token;
  token.limit_s = o.seconds;  // Waiting for a token never outlasts --seconds.
  std::optional<Session> session = Join(program, token, o.server, Role::kAny, &exit_code);
  if (!session) return exit_code;
  InstallStopHandler();
  client::Client& client = *session->client;
  const auto period = std::chrono::duration<double>(1.0 / o.rate_hz);
  const auto start = std::chrono::steady_clock::now();
  EverySecond report;
  std::uint32_t chosen = 0;
  bool said_waiting = false;
  std::uint64_t samples = 0, datagrams = 0, last_received = 0;
  Frame frame;
  client::SampleState state = client::SampleState::kNeutral;
  for (std::uint64_t tick = 0; !StopRequested(); ++tick) {
    const auto due =
        start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * tick);
    std::this_thread::sleep_until(due);
    if (o.seconds > 0 && std::chrono::duration<double>(due - start).count() > o.seconds) break;
    if (!Follow(program, *session, o.quiet)) {
      client.Close();
      return 1;
    }
    // The participant: the one asked for, or the first publisher other than ourselves. The
    // roster (a vector) is read only while we have nobody to send, not per frame.
    const std::uint64_t now = client::Client::NowUs();
    std::uint32_t id = o.participant ? static_cast<std::uint32_t>(o.participant) : chosen;
    bool have = id != 0 && client.Sample(id, now, &frame, &state);
    if (!have && o.participant == 0) {
      id = 0;
      for (const client::Member& m : client.Roster()) {
        if (m.role == protocol::Role::kPublish && m.participant_id != session->own_id) {
          id = m.participant_id;
          break;
        }
      }
      have = id != 0 && client.Sample(id, now, &frame, &state);
    }
    if (have) {
      if (id != chosen && !o.quiet)
        std::fprintf(stderr, "%s: sending participant %u to %s\n", program, id,
                     socket->destination().c_str());
      chosen = id;
      said_waiting = false;
      ++samples;
      datagrams += static_cast<std::uint64_t>(sink(frame, now));
    } else if (!said_waiting && !o.quiet && session->watch->connected()) {
      std::fprintf(stderr, "%s: waiting for %s\n", program,
                   o.participant ? ("participant " + std::to_string(o.participant)).c_str()
                                 : "a publishing participant");
      said_waiting = true;
    }
    if (report.Due() && !o.quiet) {
      if (chosen == 0) {
        std::fprintf(stderr, "%s: %s, nobody to send yet\n", program,
                     client::ToString(client.state()));
        continue;
      }
      client::MemberStats stats;
      const bool known = chosen != 0 && client.Stats(chosen, &stats);
      const std::uint64_t received = known ? stats.frames_received : 0;
      std::fprintf(
          stderr,
          "%s: participant %u %s: %llu frames/s in, %llu samples/s, %llu datagrams/s "
          "out; %s\n",
          program, chosen, known ? StateName(state) : "-",
          static_cast<unsigned long long>(received >= last_received ? received - last_received
                                                                    : received),
          static_cast<unsigned long long>(samples), static_cast<unsigned long long>(datagrams),
          have ? TopWeights(frame).c_str() : "no frame");
      last_received = received;
      samples = 0;
      datagrams = 0;
    }
  }
  client.Close();
  return 0;
}

std::unique_ptr<UdpSocket> OpenDestination(const char* program, const std::string& to,
                                           int* exit_code) {
  Result<std::unique_ptr<UdpSocket>> socket = UdpSocket::SendTo(to);
  if (!socket.ok()) {
    *exit_code = Fail(program, socket.message(), 2);
    return nullptr;
  }
  return std::move(socket).value();
}

}  // namespace

int RunVrchatOut(int argc, char** argv) {
  OutOptions o;
  bridge::VrchatOptions v;
  double min_change = v.min_change;
  FlagParser flags(
      argv[0], "--token FILE [--to 127.0.0.1:9000] [--participant ID] [options]",
      "Sends a session participant's face to VRChat's OSC input as VRCFaceTracking's Unified\n"
      "Expressions parameters (/avatar/parameters/FT/v2/JawOpen ..., floats): the avatar must\n"
      "have those parameters (any VRCFT avatar). Only values that changed are sent, at most\n"
      "--rate times a second (VRChat syncs them to others at about 10 Hz), and all of them\n"
      "every --refresh seconds. Enable OSC in VRChat's action menu. Mapping table:\n"
      "client/bridge/README.md.");
  AddOutFlags(&flags, &o, "127.0.0.1:9000", 20);
  flags.AddDouble("min-change", &min_change, "W",
                  "send a parameter when it moved by at least W (default 1/254)");
  flags.AddDouble("refresh", &v.refresh_s, "S",
                  "resend every parameter every S seconds (default 5)");
  flags.AddString("prefix", &v.prefix, "ADDRESS",
                  "OSC address prefix (default /avatar/parameters/FT/v2/)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  v.min_change = static_cast<float>(min_change);
  std::string why;
  if (!v.IsValid(&why)) return Fail(argv[0], why, 2);
  int exit_code = 0;
  std::unique_ptr<UdpSocket> socket = OpenDestination(argv[0], o.to, &exit_code);
  if (!socket) return exit_code;
  bridge::VrchatEncoder encoder(v);
  return RunOut(argv[0], o, 60, socket.get(), [&](const Frame& frame, std::uint64_t now) {
    return encoder.Send(frame.weights, now, socket.get());
  });
}

int RunVmcOut(int argc, char** argv) {
  OutOptions o;
  std::string names = "arkit";
  FlagParser flags(
      argv[0], "--token FILE --to HOST:PORT [--names arkit|vrm] [--participant ID] [options]",
      "Sends a session participant as a VMC performer (/VMC/Ext/Blend/Val, Blend/Apply,\n"
      "Root/Pos, Bone/Pos Head, OK, T in MTU-sized bundles) to VSeeFace, Warudo, VNyan or\n"
      "EVMC4U (VSeeFace: General settings, OSC/VMC receiver, port 39539). One stream is one\n"
      "avatar: run one vmc-out per participant. Blend shape names: ARKit perfect-sync names, or\n"
      "the VRM presets (client/bridge/README.md has the mapping).");
  AddOutFlags(&flags, &o, "127.0.0.1:39539", 60);
  flags.AddString("names", &names, "arkit|vrm",
                  "blend shape names: arkit (perfect sync, default) or vrm (A I U E O Joy ...)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  if (names != "arkit" && names != "vrm")
    return Fail(argv[0], "--names must be arkit or vrm, got '" + names + "'", 2);
  int exit_code = 0;
  std::unique_ptr<UdpSocket> socket = OpenDestination(argv[0], o.to, &exit_code);
  if (!socket) return exit_code;
  bridge::VmcEncoder encoder(names == "vrm" ? bridge::VmcNames::kVrm
                                            : bridge::VmcNames::kPerfectSync);
  const std::uint64_t start = client::Client::NowUs();
  return RunOut(argv[0], o, 240, socket.get(), [&](const Frame& frame, std::uint64_t now) {
    return encoder.Send(frame, static_cast<double>(now - start) / 1e6, socket.get());
  });
}

int RunLiveLinkOut(int argc, char** argv) {
  OutOptions o;
  std::string subject = "Facecast", device = "facecast-bridge";
  FlagParser flags(
      argv[0], "--token FILE --to HOST:11111 [--subject NAME] [--participant ID] [options]",
      "Sends a session participant to Unreal's Live Link as the Live Link Face app does (the\n"
      "same UDP datagram, version 6, 61 values): in Unreal enable the Live Link, ARKit and\n"
      "ARKit Face Support plugins, then pick the subject (--subject) as the MetaHuman's ARKit\n"
      "face. The head angles come from the participant's head rotation.");
  AddOutFlags(&flags, &o, "127.0.0.1:11111", 60);
  flags.AddString("subject", &subject, "NAME", "the Live Link subject name (default Facecast)");
  flags.AddString("device", &device, "ID", "the device id sent (default facecast-bridge)");
  if (auto exit = flags.Parse(argc, argv)) return *exit;
  if (subject.empty() || subject.size() > bridge::kLiveLinkMaxName)
    return Fail(argv[0], "--subject must be 1..255 bytes", 2);
  if (device.size() > bridge::kLiveLinkMaxName)
    return Fail(argv[0], "--device must be at most 255 bytes", 2);
  int exit_code = 0;
  std::unique_ptr<UdpSocket> socket = OpenDestination(argv[0], o.to, &exit_code);
  if (!socket) return exit_code;
  bridge::LiveLinkPacket packet;
  packet.SetSubject(subject);
  packet.SetDeviceId(device);
  packet.rate_numerator = static_cast<std::int32_t>(o.rate_hz >= 1 ? o.rate_hz : 60);
  std::array<std::uint8_t, bridge::kLiveLinkMaxBytes> buffer{};
  const std::uint64_t start = client::Client::NowUs();
  return RunOut(argv[0], o, 240, socket.get(), [&](const Frame& frame, std::uint64_t now) {
    bridge::FrameToLiveLink(frame, static_cast<double>(now - start) / 1e6, &packet);
    const std::size_t n = bridge::EncodeLiveLink(packet, buffer);
    return socket->Send({buffer.data(), n}) ? 1 : 0;
  });
}

}  // namespace facecast::bridge_tool
