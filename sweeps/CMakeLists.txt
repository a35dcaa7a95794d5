# anemone::sweeps: experiments over the analysis pipeline: sweep specs (TOML), cross-validation
# folds, the trial store (SQLite, through anemone::schema) and the scheduler and its workers
# (threads; Open MPI ranks through Boost.MPI in src/mpi_runner.cpp, the only file that includes
# MPI headers, so that MPI is initialized only by `sweep run --mpi`).
anemone_library(sweeps
  PUBLIC anemone::analysis anemone::logger anemone::schema nlohmann_json::nlohmann_json
  PRIVATE tomlplusplus::tomlplusplus Threads::Threads Boost::mpi Boost::serialization
          MPI::MPI_CXX)
