// Catch2's implementation (the single header's part behind CATCH_CONFIG_RUNNER), compiled once
// for every suite instead of once in each of the two mains: it is the largest file the tests
// compile. The mains (test_main.cpp, data_test_main.cpp) call run_catch(), declared in
// support.hpp, because Catch::Session is only declared where the implementation is.
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include "support.hpp"

int anemone::test::run_catch(int argc, char** argv) { return Catch::Session().run(argc, argv); }
