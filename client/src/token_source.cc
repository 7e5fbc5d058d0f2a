#include "facecast/client/token_source.h"

#include <httplib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <thread>

#include "facecast/shared/endpoint.h"
#include "facecast/shared/log.h"

namespace facecast::client {
namespace {

struct ParsedUrl {
  Endpoint endpoint;
  std::string path;
};

Result<ParsedUrl> ParseUrl(const std::string& url) {
  const auto bad = [&](const std::string& why) {
    return Status::Error("token URL: expected http://HOST:PORT/v1/sessions/NAME/tokens, got '" +
                         url + "'" + (why.empty() ? "" : ": " + why));
  };
  constexpr std::string_view kScheme = "http://";
  if (url.rfind(kScheme, 0) != 0) return bad("");
  const std::size_t slash = url.find('/', kScheme.size());
  if (slash == std::string::npos) return bad("no path");
  Result<Endpoint> endpoint = ParseHostPort(url.substr(kScheme.size(), slash - kScheme.size()));
  if (!endpoint.ok()) return bad(endpoint.message());
  const std::string path = url.substr(slash);
  if (path.rfind("/v1/sessions/", 0) != 0 || path.size() <= 20 ||
      path.substr(path.size() - 7) != "/tokens") {
    return bad("the path must be /v1/sessions/NAME/tokens");
  }
  return ParsedUrl{*endpoint, path};
}

// The "error" string of a JSON error body, without a JSON library: the service writes
// {"error":"..."}; anything else is shown as it came.
std::string ErrorText(const std::string& body) {
  const std::size_t key = body.find("\"error\":\"");
  if (key == std::string::npos) return body.substr(0, 200);
  const std::size_t start = key + 9;
  std::string out;
  for (std::size_t i = start; i < body.size() && body[i] != '"'; ++i) {
    if (body[i] == '\\' && i + 1 < body.size()) ++i;
    out += body[i];
  }
  return out;
}

}  // namespace

Status TokenSource::Validate() const {
  Result<ParsedUrl> parsed = ParseUrl(url);
  if (!parsed.ok()) return parsed.status();
  if (participant_id == 0) return Status::Error("participant: expected 1..4294967295");
  if (timeout_ms < 1) return Status::Error("token fetch timeout: expected >= 1 ms");
  if (!(wait_s >= 0.0 && wait_s <= 86400.0))
    return Status::Error("token wait: expected 0..86400 seconds");
  return Status::Ok();
}

FetchAttempt TryFetchToken(const TokenSource& source) {
  FetchAttempt attempt;
  const auto fail = [&](FetchFailure failure, std::string reason) {
    attempt.failure = failure;
    attempt.reason = std::move(reason);
    attempt.token = Status::Error("token service at " + source.url + ": " + attempt.reason);
    return attempt;
  };
  Result<ParsedUrl> parsed = ParseUrl(source.url);
  if (!parsed.ok()) {
    attempt.token = parsed.status();
    attempt.reason = parsed.message();
    return attempt;
  }
  httplib::Client http(parsed->endpoint.host, parsed->endpoint.port);
  const time_t seconds = source.timeout_ms / 1000;
  const time_t micros = static_cast<time_t>(source.timeout_ms % 1000) * 1000;
  http.set_connection_timeout(seconds, micros);
  http.set_read_timeout(seconds, micros);
  http.set_write_timeout(seconds, micros);
  httplib::Headers headers = {{"Accept", "application/octet-stream"}};
  if (!source.bearer.empty()) headers.emplace("Authorization", "Bearer " + source.bearer);
  const std::string body = "{\"participant\": " + std::to_string(source.participant_id) +
                           ", \"role\": \"" + std::string(protocol::ToString(source.role)) + "\"}";
  const auto sent = std::chrono::steady_clock::now();
  httplib::Result r = http.Post(parsed->path, headers, body, "application/json");
  if (!r) {
    // httplib says "Connection" both for a refused connect and for one that timed out: the time
    // taken tells them apart.
    const bool timed_out = std::chrono::steady_clock::now() - sent >=
                           std::chrono::milliseconds(source.timeout_ms) * 9 / 10;
    const std::string within = "within " + std::to_string(source.timeout_ms) + " ms";
    if (r.error() == httplib::Error::Connection && !timed_out)
      return fail(FetchFailure::kRefused,
                  "cannot connect (nothing listens there yet, or the host is unreachable)");
    if (r.error() == httplib::Error::Connection || r.error() == httplib::Error::ConnectionTimeout)
      return fail(FetchFailure::kNoAnswer, "no connection " + within);
    if (r.error() == httplib::Error::Read || r.error() == httplib::Error::Write)
      return fail(FetchFailure::kNoAnswer, "no answer " + within);
    return fail(FetchFailure::kFatal, "request failed: " + httplib::to_string(r.error()));
  }
  if (r->status != 200) {
    const std::string reason = "HTTP " + std::to_string(r->status) + ": " + ErrorText(r->body);
    const std::string retry_after = r->get_header_value("Retry-After");
    if (!retry_after.empty() && retry_after.find_first_not_of("0123456789") == std::string::npos &&
        retry_after.size() < 7)
      attempt.retry_after_s = std::stod(retry_after);
    switch (r->status) {
      case 502:
      case 503:
      case 504:
        return fail(FetchFailure::kUnavailable, reason);
      case 408:
        return fail(FetchFailure::kNoAnswer, reason);
      case 429:
        return fail(FetchFailure::kTooManyRequests, reason);
      default:
        return fail(FetchFailure::kFatal, reason);
    }
  }
  Result<protocol::ConnectToken> token = protocol::ParseToken(
      std::span(reinterpret_cast<const std::uint8_t*>(r->body.data()), r->body.size()));
  if (!token.ok()) return fail(FetchFailure::kFatal, token.message());
  if (token->participant_id != source.participant_id || token->role != source.role)
    return fail(FetchFailure::kFatal,
                "the token is for another participant or role than asked for");
  attempt.failure = FetchFailure::kNone;
  attempt.token = std::move(token);
  return attempt;
}

double TokenRetryDelay(int failed, double unit_random) {
  constexpr double kFirst = 0.1, kCap = 2.0;
  const double d = std::min(kCap, kFirst * std::ldexp(1.0, std::clamp(failed, 1, 30) - 1));
  return d * (0.5 + 0.5 * std::clamp(unit_random, 0.0, 1.0));
}

namespace {

// What a user can do about the last failure, once waiting has not helped.
const char* Hint(FetchFailure failure) {
  switch (failure) {
    case FetchFailure::kUnavailable:
      return "start a facecast-server with --directory on the token service's Redis (and check "
             "that Redis runs), or wait longer with --token-wait S";
    case FetchFailure::kRefused:
      return "is facecast-token serve running there? Check the URL's host and port";
    case FetchFailure::kNoAnswer:
      return "check the URL's host and port, and that no firewall drops the connection";
    case FetchFailure::kTooManyRequests:
      return "the service limits how often it may be asked; wait longer with --token-wait S";
    default:
      return "";
  }
}

// "10 s", "1.5 s", "0 s": to a tenth.
std::string Seconds(double s) {
  char text[32];
  std::snprintf(text, sizeof text, "%g s", std::round(s * 10) / 10);
  return text;
}

}  // namespace

Result<protocol::ConnectToken> WaitForToken(const TokenSource& source) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point start = Clock::now();
  const Clock::time_point deadline = start + std::chrono::duration_cast<Clock::duration>(
                                                 std::chrono::duration<double>(source.wait_s));
  std::minstd_rand random(std::random_device{}());
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  FetchFailure said = FetchFailure::kNone;
  const auto stopped = [&] { return source.stop != nullptr && source.stop->load(); };
  std::string last = "nothing asked yet";
  const auto interrupted = [&](int requests) {
    const double waited = std::chrono::duration<double>(Clock::now() - start).count();
    return Status::Error("token service at " + source.url +
                         ": interrupted while waiting for the first token (" +
                         std::to_string(requests) + (requests == 1 ? " request" : " requests") +
                         " in " + Seconds(waited) + "; the last: " + last + ")");
  };
  for (int failed = 1;; ++failed) {
    if (stopped()) return interrupted(failed - 1);
    FetchAttempt attempt = TryFetchToken(source);
    if (!Retryable(attempt.failure)) return std::move(attempt.token);
    last = attempt.reason;
    if (stopped()) return interrupted(failed);
    const Clock::time_point now = Clock::now();
    const double left = std::chrono::duration<double>(deadline - now).count();
    const std::string head = "token service at " + source.url + ": " + attempt.reason;
    const auto give_up = [&](const std::string& why) {
      const double waited = std::chrono::duration<double>(now - start).count();
      return Status::Error(head + why + "; gave up after " + Seconds(waited) + " and " +
                           std::to_string(failed) + (failed == 1 ? " request" : " requests") +
                           " (--token-wait " + Seconds(source.wait_s) +
                           "): " + Hint(attempt.failure));
    };
    if (left <= 0.0) return give_up("");
    double delay = TokenRetryDelay(failed, unit(random));
    if (attempt.failure == FetchFailure::kTooManyRequests && attempt.retry_after_s >= 0.0) {
      if (attempt.retry_after_s > left)
        return give_up(" (it asks to be asked again after " + Seconds(attempt.retry_after_s) +
                       ", beyond the " + Seconds(left) + " left)");
      delay = attempt.retry_after_s;
    }
    if (attempt.failure != said) {
      if (said == FetchFailure::kNone) {
        FACECAST_LOG_WARNING("%s; retrying for up to %s", head.c_str(),
                             Seconds(source.wait_s).c_str());
      } else {
        FACECAST_LOG_WARNING("%s; still retrying, %s left", head.c_str(), Seconds(left).c_str());
      }
      said = attempt.failure;
    }
    // In slices, so that a stop is seen within 50 ms rather than after up to 2 s (a Retry-After:
    // any length).
    const Clock::time_point wake = now + std::chrono::duration_cast<Clock::duration>(
                                             std::chrono::duration<double>(std::min(delay, left)));
    while (!stopped() && Clock::now() < wake)
      std::this_thread::sleep_for(
          std::min<Clock::duration>(wake - Clock::now(), std::chrono::milliseconds(50)));
  }
}

Status UseTokenSource(const TokenSource& source, EngineOptions* options) {
  FACECAST_RETURN_IF_ERROR(source.Validate());
  Result<protocol::ConnectToken> token = WaitForToken(source);
  if (!token.ok()) return token.status();
  options->token = *token;
  options->refresh_token_on_loss = true;
  return Status::Ok();
}

}  // namespace facecast::client
