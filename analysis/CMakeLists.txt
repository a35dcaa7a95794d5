# anemone::analysis: the dynamic network, trainers, evaluation, baselines and checkpoints.
# Numerics (network, trainers, metrics) use Eigen only; Boost.Serialization stays in the
# checkpoint files.
set(analysis_exclude "")
if(NOT ANEMONE_X86_64)
  list(APPEND analysis_exclude simd/layer_kernels_avx512.cpp)
endif()
anemone_library(analysis
  EXCLUDE ${analysis_exclude}
  PUBLIC anemone::logger Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE Boost::serialization fmt::fmt Threads::Threads)
if(TARGET anemone_analysis)
  if(ANEMONE_X86_64)
    # The AVX-512 build of the layer kernels is the only file built for AVX-512; it runs only
    # where the CPU has it (src/simd/layer_kernels.hpp, which ANEMONE_AVX512_KERNELS tells that
    # the file is there: on other processors the generic build is the only one).
    set_source_files_properties("${CMAKE_CURRENT_SOURCE_DIR}/src/simd/layer_kernels_avx512.cpp"
                                PROPERTIES COMPILE_OPTIONS
                                           "-mavx512f;-mfma;-mprefer-vector-width=512")
    target_compile_definitions(anemone_analysis PRIVATE ANEMONE_AVX512_KERNELS=1)
  endif()
  # The generic build lowers the kernels' 64-byte vectors to SSE2 (NEON on arm64). They never
  # cross a call boundary (all kernel functions but the entry points are internal and inlined),
  # so GCC's note that passing them would change the ABI does not apply.
  set_source_files_properties("${CMAKE_CURRENT_SOURCE_DIR}/src/simd/layer_kernels_generic.cpp"
                              PROPERTIES COMPILE_OPTIONS "-Wno-psabi")
  find_library(ANEMONE_SLEEF sleef REQUIRED)
  target_link_libraries(anemone_analysis PRIVATE ${ANEMONE_SLEEF})
endif()
