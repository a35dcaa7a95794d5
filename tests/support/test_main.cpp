// Main of the suites that need no data folder: Catch2's own default main.
#include "support.hpp"

int main(int argc, char** argv) { return anemone::test::run_catch(argc, argv); }
