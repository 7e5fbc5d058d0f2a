#include "facecast/viewer/session_subscription.h"

#include <algorithm>
#include <cstdio>

#include "facecast/protocol/token.h"
#include "facecast/shared/log.h"

namespace facecast::viewer {

using client::Event;

bool ReconcileRoster(std::span<const std::uint32_t> publishers, ParticipantRoster* roster) {
  bool changed = false;
  std::vector<std::uint32_t> gone;
  for (const auto& entry : roster->entries()) {
    if (std::find(publishers.begin(), publishers.end(), entry.participant_id) == publishers.end())
      gone.push_back(entry.participant_id);
  }
  for (std::uint32_t id : gone) {
    roster->Leave(id);
    FACECAST_LOG_INFO("participant %u left", id);
    changed = true;
  }
  for (std::uint32_t id : publishers) {
    if (!roster->Join(id)) continue;
    FACECAST_LOG_INFO("participant %u joined", id);
    changed = true;
  }
  return changed;
}

Result<std::unique_ptr<SessionSubscription>> SessionSubscription::Open(
    const SessionSubscriptionOptions& options) {
  if (!protocol::InitCrypto()) return Status::Error("libsodium failed to initialise");
  client::EngineOptions engine = options.engine;
  client::TokenSource source;
  if (!options.token_url.empty()) {
    source.url = options.token_url;
    source.participant_id = options.participant;
    source.role = protocol::Role::kSubscribe;
    source.wait_s = options.token_wait_s;
    FACECAST_RETURN_IF_ERROR(client::UseTokenSource(source, &engine));
  } else {
    Result<protocol::ConnectToken> read = protocol::ReadTokenFile(options.token_path);
    if (!read.ok()) return read.status();
    if (read->role != protocol::Role::kSubscribe) {
      FACECAST_LOG_WARNING("%s: the token's role is publish; the viewer only subscribes",
                           options.token_path.c_str());
    }
    engine.token = *read;
  }
  const protocol::ConnectToken* token = &engine.token;
  engine.server_override = options.server;
  std::string why;
  if (!engine.IsValid(&why)) return Status::Error(options.token_path + ": " + why);
  Result<std::unique_ptr<client::Client>> created = client::Client::Create(engine, source);
  if (!created.ok()) return created.status();
  SessionSubscriptionOptions resolved = options;
  if (resolved.server.empty()) resolved.server = token->server_address;
  FACECAST_LOG_INFO("joining session '%s' at %s as participant %u", token->session_name.c_str(),
                    resolved.server.c_str(), token->participant_id);
  return std::unique_ptr<SessionSubscription>(new SessionSubscription(
      resolved, std::move(created).value(), client::Client::NowUs(), engine));
}

SessionSubscription::SessionSubscription(SessionSubscriptionOptions options,
                                         std::unique_ptr<client::Client> client,
                                         std::uint64_t opened_us,
                                         const client::EngineOptions& engine)
    : options_(std::move(options)),
      client_(std::move(client)),
      server_(options_.server),
      watch_(engine, opened_us) {}

SessionSubscription::~SessionSubscription() { client_->Close(); }

bool SessionSubscription::Poll(std::uint64_t now_us, ParticipantRoster* roster) {
  bool changed = false;
  Event event;
  while (client_->PollEvent(&event)) OnEvent(event, roster, &changed);
  watch_.Tick(now_us);
  std::string problem;
  if (watch_.TakeNewProblem(&problem)) {
    if (watch_.fatal()) {
      FACECAST_LOG_ERROR("%s", problem.c_str());
    } else {
      FACECAST_LOG_WARNING("%s", problem.c_str());
    }
  }
  return changed;
}

void SessionSubscription::OnEvent(const Event& event, ParticipantRoster* roster, bool* changed) {
  watch_.OnEvent(event);
  switch (event.kind) {
    case Event::kConnected: {
      // After a failover or a drain the client is on another server: say which.
      if (std::string now = client_->server_address(); now != server_) {
        FACECAST_LOG_INFO("session moved from %s to %s", server_.c_str(), now.c_str());
        server_ = std::move(now);
      }
      FACECAST_LOG_INFO("connected to %s as participant %u", server_.c_str(), event.participant_id);
      // The session as we find it: on the first connect, and after a reconnect, when it may have
      // changed while we were away.
      publishers_.clear();
      for (const auto& member : client_->Roster()) {
        if (member.role == protocol::Role::kPublish) publishers_.push_back(member.participant_id);
      }
      *changed |= ReconcileRoster(publishers_, roster);
      break;
    }
    case Event::kJoined:
      if (event.role != protocol::Role::kPublish) break;  // Other viewers have no face to show.
      if (roster->Join(event.participant_id)) {
        FACECAST_LOG_INFO("participant %u joined", event.participant_id);
        *changed = true;
      }
      break;
    case Event::kLeft:
    case Event::kTimedOut:
      if (roster->Leave(event.participant_id)) {
        FACECAST_LOG_INFO("participant %u %s", event.participant_id,
                          event.kind == Event::kLeft ? "left" : "timed out");
        *changed = true;
      }
      break;
    case Event::kDisconnected:
      if (event.reason != protocol::DisconnectReason::kReplaced)
        FACECAST_LOG_WARNING("disconnected from %s; reconnecting", server_.c_str());
      break;
    case Event::kDenied:
    case Event::kNeedToken:
      break;  // The watch says why.
  }
}

bool SessionSubscription::Sample(std::uint32_t participant_id, std::uint64_t now_us, Frame* frame,
                                 client::SampleState* state) {
  return client_->Sample(participant_id, now_us, frame, state);
}

void FormatParticipantStats(const ParticipantStatsView& v, char* out, std::size_t size) {
  if (size == 0) return;
  if (!v.have_frame) {
    std::snprintf(out, size, "no frames yet");
    return;
  }
  int n = 0;
  auto put = [&](const char* format, auto... args) {
    if (n < 0 || static_cast<std::size_t>(n) >= size) return;
    const int wrote = std::snprintf(out + n, size - static_cast<std::size_t>(n), format, args...);
    if (wrote > 0) n += wrote;
  };
  if (v.state == client::SampleState::kFading || v.state == client::SampleState::kNeutral) {
    put("no frames for %.1f s: %s", v.silent_s,
        v.state == client::SampleState::kFading ? "fading" : "faded out");
    return;
  }
  put("latency %.0f ms (buffer %.0f ms), loss %.0f%%, confidence %.2f", v.latency_ms, v.buffer_ms,
      100.0 * v.loss, static_cast<double>(v.confidence));
  const char* separator = "; ";
  auto flag = [&](std::uint8_t bit, const char* text) {
    if (!(v.flags & bit)) return;
    put("%s%s", separator, text);
    separator = ", ";
  };
  flag(kUpperFaceNoContact, "upper face not in contact");
  flag(kLowerFaceLost, "mouth tracking lost");
  flag(kLipsNotFound, "lips not found");
  flag(kHeadPoseLost, "head pose lost");
  flag(kCalibrating, "calibrating");
}

}  // namespace facecast::viewer
