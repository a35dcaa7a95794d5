# The one `anemone` binary: argument parsing over library calls, one file per command group.
file(GLOB command_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cpp"
     "${CMAKE_CURRENT_SOURCE_DIR}/commands/*.cpp")
# Without Qt (no anemone::reports) `report` and `plot` are registered by commands/without_qt.cpp,
# which says that they are not in this build; with Qt that file is left out.
if(ANEMONE_WITH_QT)
  list(REMOVE_ITEM command_sources "${CMAKE_CURRENT_SOURCE_DIR}/commands/without_qt.cpp")
else()
  list(REMOVE_ITEM command_sources "${CMAKE_CURRENT_SOURCE_DIR}/commands/report.cpp"
       "${CMAKE_CURRENT_SOURCE_DIR}/commands/plot.cpp")
endif()
add_executable(anemone ${command_sources})
target_include_directories(anemone PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(anemone PRIVATE anemone::logger anemone::analysis anemone::sweeps
                                      anemone::sample_missions
                                      CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json
                                      tomlplusplus::tomlplusplus Threads::Threads)
if(ANEMONE_WITH_QT)
  target_link_libraries(anemone PRIVATE anemone::reports)
endif()
target_compile_definitions(anemone PRIVATE ANEMONE_VERSION="${PROJECT_VERSION}")
# What the build left out, for the files that ask (`sweep run --mpi`, the demo's report steps):
# set on those files alone, so every other object is the same as in the full build (a build
# without Qt or MPI beside the full one, as CI's, compiles only these again).
set_source_files_properties("${CMAKE_CURRENT_SOURCE_DIR}/commands/sweep.cpp"
                            "${CMAKE_CURRENT_SOURCE_DIR}/commands/demo.cpp"
                            PROPERTIES COMPILE_DEFINITIONS
                                       "ANEMONE_WITH_QT=$<BOOL:${ANEMONE_WITH_QT}>;ANEMONE_WITH_MPI=$<BOOL:${ANEMONE_WITH_MPI}>")
anemone_warnings(anemone)
