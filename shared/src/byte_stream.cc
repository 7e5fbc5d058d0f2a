#include "facecast/shared/byte_stream.h"

namespace facecast {

std::string_view ToString(StreamError error) {
  switch (error) {
    case StreamError::kNone:
      return "ok";
    case StreamError::kTruncated:
      return "truncated";
    case StreamError::kBadVarint:
      return "bad varint";
    case StreamError::kMismatch:
      return "unexpected bytes";
    case StreamError::kOutOfRange:
      return "value out of range";
    case StreamError::kTrailing:
      return "trailing bytes";
  }
  return "unknown error";
}

std::string ByteStream::ErrorMessage() const {
  std::string message = "byte " + std::to_string(error_offset_);
  if (*error_field_ != '\0') message += std::string(" (") + error_field_ + ")";
  return message + ": " + std::string(ToString(error_));
}

}  // namespace facecast
