// Runs a libFuzzer target without libFuzzer: for compilers that lack it (g++) and for the default
// test run. Feeds the target its seed inputs, every truncation of each, single-byte and single-bit
// mutations of each, and seeded random byte strings, so that the sanitizer build (`dev` preset)
// exercises every parser on hostile input in every run. The real coverage-guided run is the
// `slow`-labelled libFuzzer test (tests/fuzz/run-libfuzzer.sh).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);
// Each target supplies a few well-formed inputs to mutate (may be empty).
std::vector<std::vector<std::uint8_t>> FuzzSeeds();

int main(int argc, char** argv) {
  std::uint32_t seed =
      argc > 1 ? static_cast<std::uint32_t>(std::strtoul(argv[1], nullptr, 10)) : 1;
  long random_inputs = argc > 2 ? std::strtol(argv[2], nullptr, 10) : 200000;
  std::printf("fuzz replay: seed %u, %ld random inputs\n", seed, random_inputs);
  std::mt19937 rng(seed);
  long runs = 0;
  auto run = [&runs](const std::vector<std::uint8_t>& input) {
    LLVMFuzzerTestOneInput(input.data(), input.size());
    ++runs;
  };
  for (const auto& input : FuzzSeeds()) {
    run(input);
    for (std::size_t cut = 0; cut < input.size(); ++cut) {
      run(std::vector<std::uint8_t>(input.begin(), input.begin() + static_cast<long>(cut)));
    }
    for (std::size_t i = 0; i < input.size(); ++i) {
      std::vector<std::uint8_t> mutated = input;
      for (int bit = 0; bit < 8; ++bit) {
        mutated[i] = static_cast<std::uint8_t>(input[i] ^ (1u << bit));
        run(mutated);
      }
      for (int value : {0x00, 0x7f, 0x80, 0xff}) {
        mutated[i] = static_cast<std::uint8_t>(value);
        run(mutated);
      }
    }
  }
  std::vector<std::uint8_t> input;
  for (long n = 0; n < random_inputs; ++n) {
    input.resize(rng() % 160);
    for (auto& byte : input) byte = static_cast<std::uint8_t>(rng());
    run(input);
  }
  std::printf("%ld inputs run, no crash\n", runs);
  return 0;
}
