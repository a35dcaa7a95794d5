# Benchmarks (Google Benchmark). Results and how to reproduce them: bench/RESULTS.md.
find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp")
# The report benchmark draws figures (anemone::reports, so Qt); the training benchmark measures
# its peak against x86 FMA instructions (AVX-512, AVX2).
if(NOT ANEMONE_WITH_QT)
  list(REMOVE_ITEM bench_sources "${CMAKE_CURRENT_SOURCE_DIR}/report_bench.cpp")
endif()
if(NOT ANEMONE_X86_64)
  list(REMOVE_ITEM bench_sources "${CMAKE_CURRENT_SOURCE_DIR}/train_bench.cpp")
endif()
foreach(source IN LISTS bench_sources)
  get_filename_component(name "${source}" NAME_WE)
  add_executable(${name} "${source}")
  target_link_libraries(${name} PRIVATE anemone::logger anemone::analysis benchmark::benchmark)
  target_compile_definitions(${name} PRIVATE ANEMONE_DATA_DIR_DEFAULT="${ANEMONE_DATA_DIR}"
                                             ANEMONE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  anemone_warnings(${name})
endforeach()

if(TARGET report_bench)
  target_link_libraries(report_bench PRIVATE anemone::reports)
endif()
