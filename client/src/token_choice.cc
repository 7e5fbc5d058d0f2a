#include "facecast/client/token_choice.h"

#include <algorithm>
#include <cmath>

#include "facecast/shared/files.h"

namespace facecast::client {

void AddTokenFlags(FlagParser* flags, TokenChoice* choice, const std::string& token_help,
                   const std::string& participant_flag) {
  choice->participant_flag = participant_flag;
  flags->AddString("token", &choice->file, "FILE", token_help);
  flags->AddString("token-url", &choice->url, "URL",
                   "instead of --token: fetch tokens from a token service, "
                   "http://HOST:PORT/v1/sessions/NAME/tokens (again by itself on expiry or "
                   "failover)");
  flags->AddInt(participant_flag, &choice->participant, "ID",
                "with --token-url: this participant's id in the session");
  flags->AddString("token-auth", &choice->auth_file, "KEY_FILE",
                   "with --token-url: the service's --auth-key file (sent as the bearer)");
  flags->AddDouble("token-wait", &choice->wait_s, "S",
                   "with --token-url: keep asking for the first token for up to S seconds while "
                   "the service cannot give one yet: no server registered, not listening, no "
                   "answer (default 10; 0: ask once; at most --seconds)");
}

Status ResolveTokenChoice(const TokenChoice& choice, protocol::Role role, const char* command,
                          EngineOptions* options, TokenSource* source, bool* usage_error) {
  *usage_error = true;
  const std::string participant = "--" + choice.participant_flag;
  if (choice.file.empty() == choice.url.empty())
    return Status::Error("give either --token FILE or --token-url URL " + participant +
                         " N (see --help)");
  const std::string role_word(protocol::ToString(role));
  if (!choice.file.empty()) {
    if (choice.participant != 0 || !choice.auth_file.empty() || !std::isnan(choice.wait_s))
      return Status::Error(participant +
                           ", --token-auth and --token-wait go with --token-url, not --token");
    *usage_error = false;
    Result<protocol::ConnectToken> token = protocol::ReadTokenFile(choice.file);
    if (!token.ok()) return token.status();
    if (token->role != role) {
      *usage_error = true;
      return Status::Error(choice.file + ": this token is for role " +
                           std::string(protocol::ToString(token->role)) + "; " + command +
                           " needs a " + role_word + " token (facecast-token --role " + role_word +
                           ")");
    }
    options->token = *token;
    return Status::Ok();
  }
  if (choice.participant < 1 || choice.participant > 0xffffffffll)
    return Status::Error(participant + ": expected 1..4294967295 with --token-url");
  source->url = choice.url;
  source->participant_id = static_cast<std::uint32_t>(choice.participant);
  source->role = role;
  source->stop = choice.stop;
  const double wait = std::isnan(choice.wait_s) ? TokenSource{}.wait_s : choice.wait_s;
  if (!(wait >= 0.0 && wait <= 86400.0))
    return Status::Error("--token-wait: expected 0..86400 seconds");
  source->wait_s = choice.limit_s > 0.0 ? std::min(wait, choice.limit_s) : wait;
  if (!choice.auth_file.empty()) {
    Result<protocol::Key> key = protocol::ReadKeyFile(choice.auth_file);
    if (!key.ok()) return Status::Error("--token-auth: " + key.message());
    static constexpr char kDigits[] = "0123456789abcdef";
    for (std::uint8_t b : *key) {
      source->bearer += kDigits[b >> 4];
      source->bearer += kDigits[b & 15];
    }
  }
  FACECAST_RETURN_IF_ERROR(source->Validate());
  *usage_error = false;
  return UseTokenSource(*source, options);
}

}  // namespace facecast::client
