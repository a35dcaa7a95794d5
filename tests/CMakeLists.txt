# Catch2 suites, one executable per library folder: tests/<lib>/*_test.cpp. Files named
# *_data_test.cpp read ../shared/data and go into a second executable whose main exits 77
# (reported by CTest as skipped, never as passed) when that folder is absent. Each executable is
# one CTest test; `anemone_<folder>_tests "[tag]"` runs a subset.
find_package(Catch2 2 REQUIRED)

# The anemone binary that tests run as a separate process (run_anemone): this build's, or, in a
# build without the CLI (ANEMONE_BUILD_CLI=OFF), the one named by ANEMONE_TEST_BINARY
# (scripts/sanitize.sh names the normal build's; the child process is then not instrumented, the
# test process is).
if(TARGET anemone AND CMAKE_CROSSCOMPILING_EMULATOR)
  # A cross build (scripts/cross-check.sh): the tests exec the binary themselves, so through a
  # script that runs it under the emulator (the host runs the script; no binfmt needed).
  list(JOIN CMAKE_CROSSCOMPILING_EMULATOR " " emulator)
  set(anemone_binary "${CMAKE_CURRENT_BINARY_DIR}/anemone-emulated")
  file(GENERATE OUTPUT "${anemone_binary}"
       CONTENT "#!/bin/sh\nexec ${emulator} \"$<TARGET_FILE:anemone>\" \"$@\"\n"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE)
elseif(TARGET anemone)
  set(anemone_binary "$<TARGET_FILE:anemone>")
else()
  set(ANEMONE_TEST_BINARY "${PROJECT_SOURCE_DIR}/build/cli/anemone"
      CACHE FILEPATH "The anemone binary the tests run in a build without the CLI")
  set(anemone_binary "${ANEMONE_TEST_BINARY}")
endif()

# A suite's time limit. Under an emulator (a cross build, scripts/cross-check.sh) the suites run
# 20 to 40 times slower: the analysis suite alone took more than 30 min under qemu-aarch64.
set(anemone_suite_timeout 1800)
if(CMAKE_CROSSCOMPILING_EMULATOR)
  set(anemone_suite_timeout 36000)
endif()

# Catch2's implementation, shared by both mains. In a sanitizer build (scripts/sanitize.sh) it is
# compiled without instrumentation and unoptimized: it is the test framework, not code under
# test, and instrumenting it cost more compile time than any test file.
add_library(anemone_catch STATIC support/catch_impl.cpp)
target_include_directories(anemone_catch PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/support")
target_link_libraries(anemone_catch PUBLIC Catch2::Catch2)
target_compile_features(anemone_catch PUBLIC cxx_std_20)
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize=")
  target_compile_options(anemone_catch PRIVATE -fno-sanitize=all -O0)
endif()

add_library(anemone_test_support STATIC support/test_main.cpp support/support.cpp)
target_include_directories(anemone_test_support PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/support")
target_link_libraries(anemone_test_support PUBLIC anemone_catch anemone::schema)
target_compile_definitions(anemone_test_support PUBLIC
  ANEMONE_DATA_DIR_DEFAULT="${ANEMONE_DATA_DIR}"
  ANEMONE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ANEMONE_TEST_VECTORS_DEFAULT="${PROJECT_SOURCE_DIR}/../shared/test-vectors"
  ANEMONE_BINARY="${anemone_binary}")
anemone_warnings(anemone_test_support)
if(TARGET anemone)
  add_dependencies(anemone_test_support anemone)
endif()

add_library(anemone_data_test_support STATIC support/data_test_main.cpp support/support.cpp)
target_include_directories(anemone_data_test_support PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/support")
target_link_libraries(anemone_data_test_support PUBLIC anemone_catch anemone::schema)
target_compile_definitions(anemone_data_test_support PUBLIC
  ANEMONE_DATA_DIR_DEFAULT="${ANEMONE_DATA_DIR}"
  ANEMONE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ANEMONE_TEST_VECTORS_DEFAULT="${PROJECT_SOURCE_DIR}/../shared/test-vectors"
  ANEMONE_BINARY="${anemone_binary}")
anemone_warnings(anemone_data_test_support)
if(TARGET anemone)
  add_dependencies(anemone_data_test_support anemone)
endif()

# anemone_test_suite(FOLDER LIBS... [EXCLUDE files...]): builds tests/FOLDER (but the EXCLUDE
# files, named relative to it) into anemone_FOLDER_tests (and anemone_FOLDER_data_tests) and
# registers every TEST_CASE with CTest.
function(anemone_test_suite folder)
  cmake_parse_arguments(ARG "" "" "EXCLUDE" ${ARGN})
  file(GLOB all CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp")
  foreach(excluded IN LISTS ARG_EXCLUDE)
    list(REMOVE_ITEM all "${CMAKE_CURRENT_SOURCE_DIR}/${folder}/${excluded}")
  endforeach()
  set(plain "")
  set(data "")
  foreach(f IN LISTS all)
    if(f MATCHES "_data_test\\.cpp$")
      list(APPEND data "${f}")
    else()
      list(APPEND plain "${f}")
    endif()
  endforeach()
  if(plain)
    add_executable(anemone_${folder}_tests ${plain})
    target_link_libraries(anemone_${folder}_tests PRIVATE anemone_test_support
                                                          ${ARG_UNPARSED_ARGUMENTS})
    anemone_warnings(anemone_${folder}_tests)
    # One CTest entry per suite: Catch2 prints each failing case with its expansion. (Catch's
    # test discovery mangles names containing brackets or starting with "--", so it is not used.)
    add_test(NAME ${folder} COMMAND anemone_${folder}_tests --durations no)
    set_tests_properties(${folder} PROPERTIES TIMEOUT ${anemone_suite_timeout} LABELS ${folder})
  endif()
  if(data)
    add_executable(anemone_${folder}_data_tests ${data})
    target_link_libraries(anemone_${folder}_data_tests PRIVATE anemone_data_test_support
                                                               ${ARG_UNPARSED_ARGUMENTS})
    anemone_warnings(anemone_${folder}_data_tests)
    add_test(NAME ${folder}_data COMMAND anemone_${folder}_data_tests --durations no)
    set_tests_properties(${folder}_data PROPERTIES SKIP_RETURN_CODE 77
                                                   TIMEOUT ${anemone_suite_timeout}
                                                  LABELS "${folder};data")
  endif()
endfunction()

anemone_test_suite(schema anemone::schema)
anemone_test_suite(logger anemone::logger SQLite::SQLite3)
anemone_test_suite(analysis anemone::analysis)
anemone_test_suite(sample_missions anemone::sample_missions)
anemone_test_suite(sweeps anemone::sweeps)
# What ThreadSanitizer runs (scripts/sanitize.sh tsan): the recorder's tests (its thread and the
# sending test thread), the sweeps suite (the sweep runner's worker threads) and the batch
# trainer's tests (its worker pool on 1 to 3 threads), in one executable so that the TSan build
# compiles no other test file. Built only when asked for by name.
file(GLOB sweeps_tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/sweeps/*_test.cpp")
list(FILTER sweeps_tests EXCLUDE REGEX "_data_test\\.cpp$")
add_executable(anemone_thread_tests EXCLUDE_FROM_ALL logger/recorder_test.cpp
                                                     analysis/batch_trainer_test.cpp ${sweeps_tests})
target_link_libraries(anemone_thread_tests PRIVATE anemone_test_support anemone::logger
                                                   anemone::sweeps SQLite::SQLite3)
anemone_warnings(anemone_thread_tests)

if(ANEMONE_WITH_QT)
  anemone_test_suite(reports anemone::reports Qt6::Gui)
endif()
# The cli suite runs this build's binary. Without Qt it leaves out the files that write reports
# or plots (the demo's among them), without MPI the MPI job's tests; build_options_test.cpp
# checks what such a build says instead (and, in the full build, that it does not say it).
if(TARGET anemone)
  set(cli_exclude "")
  if(NOT ANEMONE_WITH_QT)
    list(APPEND cli_exclude demo_test.cpp hostile_names_test.cpp model_commands_test.cpp
         report_command_test.cpp sweep_merge_test.cpp sweep_test.cpp)
  endif()
  if(NOT ANEMONE_WITH_MPI)
    list(APPEND cli_exclude sweep_mpi_test.cpp)
  endif()
  anemone_test_suite(cli anemone::logger nlohmann_json::nlohmann_json EXCLUDE ${cli_exclude})
  # On that file alone, so that the suite's other objects are the full build's (ccache hits).
  set_source_files_properties("${CMAKE_CURRENT_SOURCE_DIR}/cli/build_options_test.cpp"
                              PROPERTIES COMPILE_DEFINITIONS
                                         "ANEMONE_WITH_QT=$<BOOL:${ANEMONE_WITH_QT}>;ANEMONE_WITH_MPI=$<BOOL:${ANEMONE_WITH_MPI}>")
endif()

# The engine's layer kernels have two builds on x86-64 (analysis/src/simd/layer_kernels.hpp); on
# a CPU with AVX-512 the suites above test that one, so the portable build runs the engine's
# tests again. Elsewhere the suites above test the generic build, the only one.
if(ANEMONE_X86_64)
  add_test(NAME analysis_generic_simd
           COMMAND anemone_analysis_tests "[network],[gradient],[batch],[online],[checkpoint]"
                   --durations no)
  set_tests_properties(analysis_generic_simd PROPERTIES ENVIRONMENT "ANEMONE_SIMD=generic"
                                                        TIMEOUT 1800 LABELS analysis)
  add_test(NAME analysis_data_generic_simd COMMAND anemone_analysis_data_tests --durations no)
  set_tests_properties(analysis_data_generic_simd PROPERTIES ENVIRONMENT "ANEMONE_SIMD=generic"
                                                             SKIP_RETURN_CODE 77 TIMEOUT 1800
                                                             LABELS "analysis;data")
endif()

# The set-up scripts (tests/scripts/*_test.sh, shell): run with bash, 77 means skipped. Not in a
# build without the CLI (a sanitizer build): they test no compiled code.
if(TARGET anemone)
  file(GLOB script_tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/scripts/*_test.sh")
  foreach(t IN LISTS script_tests)
    get_filename_component(name "${t}" NAME_WE)
    add_test(NAME scripts_${name} COMMAND bash "${t}")
    set_tests_properties(scripts_${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120
                                                    LABELS scripts)
  endforeach()
endif()
