// Where a client gets its connect tokens when they come from a token service (`facecast-token
// serve`, server/README.md "Token service") instead of a file: it POSTs
// {"participant": N, "role": ...} to the session's token URL and gets the 448-byte token back
// (Accept: application/octet-stream). Client asks again by itself whenever it lands in
// State::kNeedToken (expiry, server lost, server draining).
//
// The first token is waited for as a user would (WaitForToken): a script that starts Redis, a
// server, the token service and a participant at once must not fail because the participant asked
// a second too early. What can fix itself (503: no server registered yet or the directory not up;
// nothing listening yet; no answer; 408; 429) is asked again with capped exponential backoff and
// jitter for up to `wait_s`; what cannot (any other 4xx: a wrong session name, bearer or body;
// a malformed token) fails at once.
//
// Thread-safety: free functions on caller-owned data; FetchToken blocks up to timeout_ms,
// WaitForToken up to wait_s plus one timeout_ms.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

#include "facecast/client/engine.h"
#include "facecast/protocol/token.h"
#include "facecast/shared/status.h"

namespace facecast::client {

struct TokenSource {
  std::string url;  // http://HOST:PORT/v1/sessions/NAME/tokens
  std::uint32_t participant_id = 0;
  protocol::Role role = protocol::Role::kPublish;
  std::string bearer;     // Sent as "Authorization: Bearer ..." when not empty.
  int timeout_ms = 1000;  // Of one request (connect, send, answer).
  // How long WaitForToken keeps asking while the service cannot give a token yet (the tools'
  // --token-wait); 0: one request.
  double wait_s = 10.0;
  // A tool's stop flag (set by its SIGINT/SIGTERM handler), or null: once it is true WaitForToken
  // asks no more and returns "interrupted", within 50 ms of a pause between requests or as the
  // request in flight ends (at most timeout_ms). Must outlive the wait.
  const std::atomic<bool>* stop = nullptr;
  bool empty() const { return url.empty(); }
  // The URL's form, the participant id, the timeouts; errors say what was expected.
  Status Validate() const;
};

// What became of one request, as far as asking again goes.
enum class FetchFailure {
  kNone,             // A token.
  kUnavailable,      // HTTP 502/503/504: no server registered yet, the directory not reachable.
  kRefused,          // Could not connect: nothing listens there (yet), or the host is unreachable.
  kNoAnswer,         // Connected (or tried) but no answer within timeout_ms; HTTP 408.
  kTooManyRequests,  // HTTP 429: ask again after its Retry-After.
  kFatal,            // Anything else (other 4xx, 500, a malformed token): asking again won't help.
};

// Whether asking again can help.
inline bool Retryable(FetchFailure f) {
  return f != FetchFailure::kNone && f != FetchFailure::kFatal;
}

struct FetchAttempt {
  // The token, or "token service at URL: REASON".
  Result<protocol::ConnectToken> token = Status::Error("not fetched");
  FetchFailure failure = FetchFailure::kFatal;
  std::string reason;           // REASON alone: "HTTP 503: no live facecast-server ...".
  double retry_after_s = -1.0;  // The answer's Retry-After in seconds, when it had one.
};

// One request. Errors name the URL and quote the service's reason ({"error": ...}).
FetchAttempt TryFetchToken(const TokenSource& source);
inline Result<protocol::ConnectToken> FetchToken(const TokenSource& source) {
  return TryFetchToken(source).token;
}

// The pause before the next request after `failed` (>= 1) failed ones: 100 ms doubling up to a
// cap of 2 s, then scaled into [d/2, d] by `unit_random` in [0, 1) (jitter, so that participants
// started together do not ask in step).
double TokenRetryDelay(int failed, double unit_random);

// The first token, asked for until it comes, a failure that asking again cannot fix, or
// source.wait_s has passed. Each time the kind of failure changes it logs one warning such as
// "token service at URL: no server registered yet (HTTP 503: ...); retrying for up to 10 s". A
// 429's Retry-After is honoured (and fails at once when it is beyond the wait). The final error
// names the URL, the last reason, how long it waited, and what to check. source.stop set stops
// it: "token service at URL: interrupted while waiting for the first token (N requests in S s; the
// last: REASON)".
Result<protocol::ConnectToken> WaitForToken(const TokenSource& source);

// Waits for the first token (WaitForToken) into `options` and turns on refresh_token_on_loss: what
// a tool does before Client::Create(options, source) and its ConnectionWatch(options).
Status UseTokenSource(const TokenSource& source, EngineOptions* options);

}  // namespace facecast::client
