// Little-endian loads and stores of integers and IEEE floats at a byte address: every fixed binary
// layout of the project (files, datagrams) is little-endian whatever the machine. Allocation-free.
#pragma once

#include <algorithm>
#include <bit>
#include <cstring>
#include <type_traits>

namespace facecast {

template <typename T>
void StoreLittleEndian(T value, void* out) {
  static_assert(std::is_arithmetic_v<T> && !std::is_same_v<T, bool>);
  auto* bytes = static_cast<unsigned char*>(out);
  std::memcpy(bytes, &value, sizeof value);
  if constexpr (std::endian::native == std::endian::big) std::reverse(bytes, bytes + sizeof value);
}

template <typename T>
T LoadLittleEndian(const void* in) {
  static_assert(std::is_arithmetic_v<T> && !std::is_same_v<T, bool>);
  unsigned char bytes[sizeof(T)];
  std::memcpy(bytes, in, sizeof bytes);
  if constexpr (std::endian::native == std::endian::big) std::reverse(bytes, bytes + sizeof bytes);
  T value;
  std::memcpy(&value, bytes, sizeof value);
  return value;
}

}  // namespace facecast
