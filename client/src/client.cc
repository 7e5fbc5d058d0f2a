#include "facecast/client/client.h"

#include <poll.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>

#include "facecast/shared/log.h"

namespace facecast::client {

struct Client::Impl {
  Impl(const EngineOptions& options, TokenSource token_source)
      : engine(options),
        source(std::move(token_source)),
        override_address(options.server_override),
        token_server(options.token.server_address) {}
  mutable std::mutex mutex;
  Engine engine;
  std::thread thread;
  std::atomic<bool> running{false};
  // The token service (when there is one) and what the loop knows of the connection.
  const TokenSource source;
  const std::string override_address;
  std::string token_server;  // The current token's server (under `mutex`).
  std::uint64_t connects_logged = 0;
  std::uint64_t not_connected_since_us = 0, last_fetch_us = 0;
  std::uint64_t quiet_until_us = 0;  // A 429's Retry-After: no request before then.
  std::string last_fetch_error;

  static constexpr std::uint64_t kRefetchUs = 250'000;

  void Loop() {
    while (running.load()) {
      int fd;
      {
        std::lock_guard lock(mutex);
        fd = engine.fd();
      }
      pollfd p{fd, POLLIN, 0};
      ::poll(&p, 1, 5);  // Wake at least every 5 ms for the timers.
      bool fetch = false;
      {
        std::lock_guard lock(mutex);
        const std::uint64_t now = NowUs();
        engine.Update(now);
        LogConnect();
        fetch = !source.empty() && WantToken(now);
      }
      if (fetch) Refresh();
    }
  }

  // Under `mutex`.
  void LogConnect() {
    const std::uint64_t connects = engine.stats().connects;
    if (connects == connects_logged) return;
    connects_logged = connects;
    const double unix_s =
        std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    FACECAST_LOG_INFO("connected to %s at %.6f",
                      (override_address.empty() ? token_server : override_address).c_str(), unix_s);
  }

  // Under `mutex`: a token is due in kNeedToken, and every kRefetchUs while an attempt to connect
  // goes nowhere (the server died; the directory reassigns its sessions within the heartbeat TTL).
  bool WantToken(std::uint64_t now) {
    const State s = engine.state();
    if (s == State::kConnected || s == State::kClosed) {
      not_connected_since_us = 0;
      return false;
    }
    if (not_connected_since_us == 0) not_connected_since_us = now;
    if (last_fetch_us != 0 && now - last_fetch_us < kRefetchUs) return false;
    if (now < quiet_until_us) return false;
    return s == State::kNeedToken || now - not_connected_since_us >= kRefetchUs;
  }

  // Without `mutex` held across the request (it blocks up to source.timeout_ms).
  void Refresh() {
    FetchAttempt attempt = TryFetchToken(source);
    Result<protocol::ConnectToken>& token = attempt.token;
    std::lock_guard lock(mutex);
    last_fetch_us = NowUs();
    if (attempt.failure == FetchFailure::kTooManyRequests && attempt.retry_after_s > 0) {
      // Every client of a session asking four times a second is what a rate limit is against.
      constexpr double kMaxHoldS = 300.0;
      quiet_until_us = last_fetch_us +
                       static_cast<std::uint64_t>(std::min(attempt.retry_after_s, kMaxHoldS) * 1e6);
    }
    if (!token.ok()) {
      if (token.message() != last_fetch_error) {
        FACECAST_LOG_WARNING("%s; asking again", token.message().c_str());
        last_fetch_error = token.message();
      }
      return;
    }
    last_fetch_error.clear();
    // Still trying the same server: keep the attempt going; otherwise go where the service says.
    if (engine.state() == State::kNeedToken || token->server_address != token_server) {
      token_server = token->server_address;
      engine.SetToken(*token, NowUs());
    }
  }
};

std::uint64_t Client::NowUs() { return SteadyNowUs(); }

Client::Client(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Result<std::unique_ptr<Client>> Client::Create(const EngineOptions& given,
                                               const TokenSource& source) {
  EngineOptions options = given;
  if (!source.empty() && (options.token.participant_id == 0 || !options.refresh_token_on_loss)) {
    FACECAST_RETURN_IF_ERROR(UseTokenSource(source, &options));
  }
  auto impl = std::make_unique<Impl>(options, source);
  FACECAST_RETURN_IF_ERROR(impl->engine.Open(NowUs()));
  impl->running = true;
  Impl* raw = impl.get();
  impl->thread = std::thread([raw] { raw->Loop(); });
  return std::unique_ptr<Client>(new Client(std::move(impl)));
}

Client::~Client() { Close(); }

void Client::Close() {
  if (!impl_->running.exchange(false)) return;
  impl_->thread.join();
  std::lock_guard lock(impl_->mutex);
  impl_->engine.Close(NowUs());
}

bool Client::Publish(const Frame& frame) {
  std::lock_guard lock(impl_->mutex);
  return impl_->engine.Publish(frame, NowUs());
}

bool Client::Sample(std::uint32_t participant_id, std::uint64_t now_us, Frame* out,
                    SampleState* state) {
  std::lock_guard lock(impl_->mutex);
  return impl_->engine.Sample(participant_id, now_us, out, state);
}

bool Client::Stats(std::uint32_t participant_id, MemberStats* out) const {
  std::lock_guard lock(impl_->mutex);
  return impl_->engine.Stats(participant_id, out);
}

bool Client::PollEvent(Event* out) {
  std::lock_guard lock(impl_->mutex);
  return impl_->engine.PollEvent(out);
}

std::vector<Member> Client::Roster() const {
  std::vector<Member> out;
  std::lock_guard lock(impl_->mutex);
  impl_->engine.Roster(&out);
  return out;
}

void Client::Roster(std::vector<Member>* out) const {
  std::lock_guard lock(impl_->mutex);
  impl_->engine.Roster(out);
}

State Client::state() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->engine.state();
}

std::string Client::server_address() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->override_address.empty() ? impl_->token_server : impl_->override_address;
}

ClockEstimate Client::clock() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->engine.clock();
}

EngineStats Client::stats() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->engine.stats();
}

void Client::SetToken(const protocol::ConnectToken& token) {
  std::lock_guard lock(impl_->mutex);
  impl_->token_server = token.server_address;
  impl_->engine.SetToken(token, NowUs());
}

Status Client::SimulateAddressChange() {
  std::lock_guard lock(impl_->mutex);
  return impl_->engine.Rebind();
}

}  // namespace facecast::client
