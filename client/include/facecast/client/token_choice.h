// How a tool that connects gets its token, the same flags everywhere: `--token FILE` (from
// facecast-token), or `--token-url http://HOST:PORT/v1/sessions/NAME/tokens --participant N
// [--token-auth KEY_FILE]` (from a token service; the role follows from the tool).
//
// Thread-safety: none needed (command-line parsing).
#pragma once

#include <atomic>
#include <cstdint>
#include <limits>
#include <string>

#include "facecast/client/engine.h"
#include "facecast/client/token_source.h"
#include "facecast/shared/flags.h"

namespace facecast::client {

struct TokenChoice {
  std::string file;
  std::string url;
  std::int64_t participant = 0;
  std::string auth_file;  // The service's --auth-key file, for its bearer.
  // --token-wait: how long the first fetch keeps asking; NaN when not given (TokenSource's
  // default).
  double wait_s = std::numeric_limits<double>::quiet_NaN();
  // The tool's own time limit (--seconds) when it has one: the wait never outlasts it.
  double limit_s = 0.0;
  // The tool's stop flag (its SIGINT/SIGTERM handler sets it), or null: a Ctrl-C during the wait
  // for the first token ends the wait at once (TokenSource::stop).
  const std::atomic<bool>* stop = nullptr;
  // The flag that gives `participant` (a tool whose --participant means something else, such as
  // the -out bridges' "whom to follow", uses another name).
  std::string participant_flag = "participant";
};

// Adds --token, --token-url, --PARTICIPANT_FLAG, --token-auth and --token-wait; `token_help`
// describes --token.
void AddTokenFlags(FlagParser* flags, TokenChoice* choice, const std::string& token_help,
                   const std::string& participant_flag = "participant");

// Exactly one of the two ways, checked; reads the token file (refusing a token of another role
// than `role`, naming `command`) or waits for the first token from the service (WaitForToken, for
// up to --token-wait, or the tool's limit_s when shorter). Fills
// `options->token` and, for a service, `*source` (and options->refresh_token_on_loss).
// `*usage_error` tells the caller to exit 2 (a wrong flag) rather than 1.
Status ResolveTokenChoice(const TokenChoice& choice, protocol::Role role, const char* command,
                          EngineOptions* options, TokenSource* source, bool* usage_error);

}  // namespace facecast::client
