# anemone::sweeps: experiments over the analysis pipeline: sweep specs (TOML), cross-validation
# folds, the trial store (SQLite, through anemone::schema) and the scheduler and its workers
# (threads; Open MPI ranks through Boost.MPI in src/mpi_runner.cpp, the only file that includes
# MPI headers, so that MPI is initialized only by `sweep run --mpi`).
# Without MPI (ANEMONE_WITH_MPI=OFF) that file is left out: mpi_runner.hpp's functions are then
# not defined, and the CLI does not call them.
set(sweeps_exclude "")
set(sweeps_mpi Boost::mpi Boost::serialization MPI::MPI_CXX)
if(NOT ANEMONE_WITH_MPI)
  set(sweeps_exclude mpi_runner.cpp)
  set(sweeps_mpi "")
endif()
anemone_library(sweeps
  EXCLUDE ${sweeps_exclude}
  PUBLIC anemone::analysis anemone::logger anemone::schema nlohmann_json::nlohmann_json
  PRIVATE tomlplusplus::tomlplusplus Threads::Threads ${sweeps_mpi})
