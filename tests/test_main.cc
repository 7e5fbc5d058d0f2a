// The main() of every test binary: GoogleTest's, plus the environment that tests find their files
// through. ctest's ENVIRONMENT property cannot carry several variables through
// gtest_discover_tests, so the build bakes in defaults here; a variable already set in the
// environment wins.
#include <gtest/gtest.h>

#include <cstdlib>

int main(int argc, char** argv) {
  setenv("FACECAST_ASSETS_REF", FACECAST_TEST_ASSETS_REF, 0);
  setenv("FACECAST_SOURCE_DIR", FACECAST_TEST_SOURCE_DIR, 0);
  setenv("FACECAST_BIN_DIR", FACECAST_TEST_BIN_DIR, 0);
  testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
