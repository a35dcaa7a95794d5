// Main of the suites that read ../shared/data: when the folder is absent every test exits 77,
// which CTest reports as skipped (SKIP_RETURN_CODE), never as passed. Listing still works so
// that catch_discover_tests can register the tests.
#include <filesystem>
#include <iostream>
#include <string_view>

#include "support.hpp"

int main(int argc, char** argv) {
  bool listing = false;
  for (int i = 1; i < argc; ++i) {
    std::string_view arg = argv[i];
    if (arg.rfind("--list", 0) == 0) listing = true;
  }
  if (!listing && !std::filesystem::is_directory(anemone::test::data_dir())) {
    std::cout << "skipped: the real data folder " << anemone::test::data_dir().string()
              << " is absent (set ANEMONE_DATA_DIR to run these tests)\n";
    return 77;
  }
  if (!listing && !std::filesystem::is_directory(anemone::test::test_vectors_dir())) {
    std::cout << "skipped: the test vectors folder " << anemone::test::test_vectors_dir().string()
              << " is absent (set ANEMONE_TEST_VECTORS to run these tests)\n";
    return 77;
  }
  return anemone::test::run_catch(argc, argv);
}
