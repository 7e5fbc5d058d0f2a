#include "session.h"

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <numeric>

#include "facecast/protocol/token.h"
#include "facecast/shared/cli.h"

namespace facecast::bridge_tool {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void RequestStop(int) { g_stop.store(true); }

// The connection once the token is known (from a file, or the first one from a service).
std::optional<Session> Connect(const char* program, client::EngineOptions options,
                               const client::TokenSource& source, const std::string& server,
                               int* exit_code);

}  // namespace

void InstallStopHandler() {
  std::signal(SIGINT, RequestStop);
  std::signal(SIGTERM, RequestStop);
}

bool StopRequested() { return g_stop.load(); }

std::optional<Session> Join(const char* program, const client::TokenChoice& choice,
                            const std::string& server, Role role, int* exit_code) {
  if (!protocol::InitCrypto()) {
    *exit_code = Fail(program, "libsodium failed to initialise");
    return std::nullopt;
  }
  client::EngineOptions options;
  client::TokenSource source;
  if (!choice.url.empty() || choice.file.empty()) {  // A token service (or neither: say so).
    bool usage_error = false;
    const protocol::Role wanted =
        role == Role::kPublish ? protocol::Role::kPublish : protocol::Role::kSubscribe;
    // A Ctrl-C while waiting for the first token ends the wait, with a message (not the default
    // action's silent death).
    InstallStopHandler();
    client::TokenChoice stoppable = choice;
    stoppable.stop = &g_stop;
    if (Status s =
            client::ResolveTokenChoice(stoppable, wanted, program, &options, &source, &usage_error);
        !s.ok()) {
      *exit_code = Fail(program, s.message(), usage_error ? 2 : 1);
      return std::nullopt;
    }
    return Connect(program, std::move(options), source, server, exit_code);
  }
  if (choice.participant != 0 || !choice.auth_file.empty() || !std::isnan(choice.wait_s)) {
    *exit_code = Fail(program,
                      "--" + choice.participant_flag +
                          ", --token-auth and --token-wait go with --token-url, not --token",
                      2);
    return std::nullopt;
  }
  const std::string& token_path = choice.file;
  Result<protocol::ConnectToken> token = protocol::ReadTokenFile(token_path);
  if (!token.ok()) {
    *exit_code = Fail(program, token.message());
    return std::nullopt;
  }
  if (role == Role::kPublish && token->role != protocol::Role::kPublish) {
    *exit_code = Fail(program,
                      token_path +
                          ": this token is for role subscribe; a bridge that brings a performer "
                          "in needs a publish token (facecast-token --role publish)",
                      2);
    return std::nullopt;
  }
  options.token = *token;
  return Connect(program, std::move(options), source, server, exit_code);
}

namespace {

std::optional<Session> Connect(const char* program, client::EngineOptions options,
                               const client::TokenSource& source, const std::string& server,
                               int* exit_code) {
  options.server_override = server;
  std::string why;
  if (!options.IsValid(&why)) {
    *exit_code = Fail(program, "token: " + why);
    return std::nullopt;
  }
  Result<std::unique_ptr<client::Client>> created = client::Client::Create(options, source);
  if (!created.ok()) {
    *exit_code = Fail(program, created.message());
    return std::nullopt;
  }
  Session session;
  session.client = std::move(created).value();
  session.watch = std::make_unique<client::ConnectionWatch>(options, client::Client::NowUs());
  session.own_id = options.token.participant_id;
  return session;
}

}  // namespace

bool Follow(const char* program, Session& session, bool quiet) {
  client::Event event;
  while (session.client->PollEvent(&event)) {
    session.watch->OnEvent(event);
    if (quiet) continue;
    switch (event.kind) {
      case client::Event::kConnected:
        std::fprintf(stderr, "%s: connected as participant %u\n", program, event.participant_id);
        break;
      case client::Event::kJoined:
      case client::Event::kLeft:
      case client::Event::kTimedOut:
        std::fprintf(stderr, "%s: participant %u %s (%s)\n", program, event.participant_id,
                     client::ToString(event.kind),
                     event.role == protocol::Role::kPublish ? "publisher" : "viewer");
        break;
      default:
        break;  // The watch says why.
    }
  }
  session.watch->Tick(client::Client::NowUs());
  std::string problem;
  if (session.watch->TakeNewProblem(&problem))
    std::fprintf(stderr, "%s: %s\n", program, problem.c_str());
  return !session.watch->fatal();
}

std::string TopWeights(const Frame& frame) {
  std::array<int, kChannelCount> order;
  std::iota(order.begin(), order.end(), 0);
  std::partial_sort(order.begin(), order.begin() + 3, order.end(),
                    [&](int a, int b) { return frame.weights[a] > frame.weights[b]; });
  std::string text;
  char item[64];
  for (int i = 0; i < 3; ++i) {
    std::snprintf(item, sizeof item, "%s%.*s %.2f", i ? " " : "",
                  static_cast<int>(kChannels[order[i]].name.size()),
                  kChannels[order[i]].name.data(), static_cast<double>(frame.weights[order[i]]));
    text += item;
  }
  return text;
}

}  // namespace facecast::bridge_tool
