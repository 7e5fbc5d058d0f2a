// Small pieces every command-line front end shares.
#pragma once

#include <string_view>

namespace facecast {

// Prints "PROGRAM: REASON" and a newline to stderr and returns `code`, so a command ends with
// `return Fail(argv[0], "cannot read " + path);`. The reason says what went wrong in words a user
// can act on (file, field, what was expected).
int Fail(const char* program, std::string_view reason, int code = 1);

}  // namespace facecast
