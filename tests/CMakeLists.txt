# Catch2 suites, one executable per library folder: tests/<lib>/*_test.cpp. Files named
# *_data_test.cpp read ../shared/data and go into a second executable whose main exits 77
# (reported by CTest as skipped, never as passed) when that folder is absent. Each executable is
# one CTest test; `anemone_<folder>_tests "[tag]"` runs a subset.
find_package(Catch2 2 REQUIRED)

add_library(anemone_test_support STATIC support/test_main.cpp support/support.cpp)
target_include_directories(anemone_test_support PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/support")
target_link_libraries(anemone_test_support PUBLIC Catch2::Catch2 anemone::schema)
target_compile_definitions(anemone_test_support PUBLIC
  ANEMONE_DATA_DIR_DEFAULT="${ANEMONE_DATA_DIR}"
  ANEMONE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ANEMONE_TEST_VECTORS_DEFAULT="${PROJECT_SOURCE_DIR}/../shared/test-vectors"
  ANEMONE_BINARY="$<TARGET_FILE:anemone>")
anemone_warnings(anemone_test_support)
add_dependencies(anemone_test_support anemone)

add_library(anemone_data_test_support STATIC support/data_test_main.cpp support/support.cpp)
target_include_directories(anemone_data_test_support PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/support")
target_link_libraries(anemone_data_test_support PUBLIC Catch2::Catch2 anemone::schema)
target_compile_definitions(anemone_data_test_support PUBLIC
  ANEMONE_DATA_DIR_DEFAULT="${ANEMONE_DATA_DIR}"
  ANEMONE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ANEMONE_TEST_VECTORS_DEFAULT="${PROJECT_SOURCE_DIR}/../shared/test-vectors"
  ANEMONE_BINARY="$<TARGET_FILE:anemone>")
anemone_warnings(anemone_data_test_support)
add_dependencies(anemone_data_test_support anemone)

# anemone_test_suite(FOLDER LIBS...): builds tests/FOLDER into anemone_FOLDER_tests (and
# anemone_FOLDER_data_tests) and registers every TEST_CASE with CTest.
function(anemone_test_suite folder)
  file(GLOB all CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*_test.cpp")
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
    target_link_libraries(anemone_${folder}_tests PRIVATE anemone_test_support ${ARGN})
    anemone_warnings(anemone_${folder}_tests)
    # One CTest entry per suite: Catch2 prints each failing case with its expansion. (Catch's
    # test discovery mangles names containing brackets or starting with "--", so it is not used.)
    add_test(NAME ${folder} COMMAND anemone_${folder}_tests --durations no)
    set_tests_properties(${folder} PROPERTIES TIMEOUT 1800 LABELS ${folder})
  endif()
  if(data)
    add_executable(anemone_${folder}_data_tests ${data})
    target_link_libraries(anemone_${folder}_data_tests PRIVATE anemone_data_test_support ${ARGN})
    anemone_warnings(anemone_${folder}_data_tests)
    add_test(NAME ${folder}_data COMMAND anemone_${folder}_data_tests --durations no)
    set_tests_properties(${folder}_data PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 1800
                                                  LABELS "${folder};data")
  endif()
endfunction()

anemone_test_suite(schema anemone::schema)
anemone_test_suite(logger anemone::logger SQLite::SQLite3)
anemone_test_suite(analysis anemone::analysis)
anemone_test_suite(sample_missions anemone::sample_missions)
anemone_test_suite(sweeps anemone::sweeps)
anemone_test_suite(reports anemone::reports Qt6::Gui)
anemone_test_suite(cli anemone::logger nlohmann_json::nlohmann_json)

# The engine's layer kernels have two builds (analysis/src/simd/layer_kernels.hpp); on a CPU with
# AVX-512 the suites above test that one, so the portable build runs the engine's tests again.
add_test(NAME analysis_generic_simd
         COMMAND anemone_analysis_tests "[network],[gradient],[batch],[online],[checkpoint]"
                 --durations no)
set_tests_properties(analysis_generic_simd PROPERTIES ENVIRONMENT "ANEMONE_SIMD=generic"
                                                      TIMEOUT 1800 LABELS analysis)
add_test(NAME analysis_data_generic_simd COMMAND anemone_analysis_data_tests --durations no)
set_tests_properties(analysis_data_generic_simd PROPERTIES ENVIRONMENT "ANEMONE_SIMD=generic"
                                                           SKIP_RETURN_CODE 77 TIMEOUT 1800
                                                           LABELS "analysis;data")

# The set-up scripts (tests/scripts/*_test.sh, shell): run with bash, 77 means skipped.
file(GLOB script_tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/scripts/*_test.sh")
foreach(t IN LISTS script_tests)
  get_filename_component(name "${t}" NAME_WE)
  add_test(NAME scripts_${name} COMMAND bash "${t}")
  set_tests_properties(scripts_${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120 LABELS scripts)
endforeach()
