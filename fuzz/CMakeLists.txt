# libFuzzer targets (scripts/fuzz.sh builds them with clang and -fsanitize=fuzzer-no-link,
# address,undefined on every library, and runs each). One executable per target: fuzz_<name>.
foreach(name line_protocol nmea toml_configs csv_import model_file)
  add_executable(fuzz_${name} ${name}_fuzz.cpp)
  target_link_libraries(fuzz_${name} PRIVATE anemone::logger anemone::analysis anemone::sweeps)
  target_compile_definitions(fuzz_${name} PRIVATE ANEMONE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  anemone_warnings(fuzz_${name})
endforeach()
