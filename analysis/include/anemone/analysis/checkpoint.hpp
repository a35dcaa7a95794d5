#pragma once
// Checkpoints and model files: everything needed to use a trained network or to resume its
// training, in one Boost.Serialization archive (Boost stays in checkpoint.cpp).
//
// File layout: one ASCII header line, then the archive payload:
//   anemone-checkpoint <format version> <binary|text|xml> <payload bytes> <payload SHA-256 hex>\n
// The header is checked before the payload is decoded: a file that is not a checkpoint, has
// another format version, is shorter or longer than announced (truncated) or whose payload
// hash differs (corrupted) is refused with an anemone::Error naming the file and the problem;
// decoding errors are translated likewise. A crash on a bad file is a bug.
//
// Archives: binary (the default: compact, exact, tied to this platform's Boost and word size),
// text or XML (for inspection; doubles are written as their shortest round-trip decimal text,
// so NaN and infinities survive and every value reads back bit for bit).
//
// Writing is atomic: the file is written to a temporary name in the same directory, fsync'ed,
// renamed over the target and the directory fsync'ed, so a crash leaves the old file or the
// new one, never a mix.

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "anemone/analysis/batch_trainer.hpp"
#include "anemone/analysis/network.hpp"
#include "anemone/analysis/normalization.hpp"
#include "anemone/analysis/online_trainer.hpp"

namespace anemone::analysis {

// Version 2 added TrainOptions::anchor_stride; version 1 files read with anchor_stride 0 (what
// they were trained with). Version 3 added the bypass stack (NetworkSpec::bypass) and
// TrainOptions::init_kind and linear_epochs; older files read with no bypass and a random start.
// Version 4 added the step budgets and restarts (TrainOptions::min_steps, patience_steps,
// restarts, val_blocks; TrainerState::best_start, start_losses); older files read with none
// (0, 0, 1, 1). Version 5 added TrainOptions::cv_folds; older files read with 0 (off). Version
// 6 added TrainOptions::max_steps and linear_poles; older files read with 0 (no cap) and false.
// Version 7 added TrainOptions::random_outputs; older files read with none (every output linear).
// Version 8 added TrainOptions::weight_decay; older files read with 0 (off).
constexpr int kCheckpointFormatVersion = 8;
constexpr int kOldestCheckpointFormatVersion = 1;

enum class ArchiveFormat { Binary, Text, Xml };
std::string_view to_string(ArchiveFormat format);
ArchiveFormat parse_archive_format(std::string_view text);  // "binary" | "text" | "xml"

enum class TrainerKind { Batch, Online };
std::string_view to_string(TrainerKind kind);
TrainerKind parse_trainer_kind(std::string_view text);  // "batch" | "online"

struct Checkpoint {
  NetworkSpec spec;
  Vector parameters;            // the model (for a finished training: the best parameters)
  Normalization normalization;  // means/stds and channel names, units, angle flags
  TrainerKind trainer = TrainerKind::Batch;
  TrainOptions train_options;
  OnlineOptions online_options;
  TrainerState state;            // optimizer state, epoch, generator state, learning curve,
                                 // current parameters: what train_batch() resumes from
  std::string dataset_settings;  // opaque JSON supplied by the caller (rate, channels, clocks...)
  std::string metadata;          // opaque JSON supplied by the caller (summary, baselines...)

  // The network with `parameters`. Error when they do not fit the spec.
  DynamicNetwork network() const;
};

// Writes atomically (see above). Error (naming the path) when the file cannot be written.
void save_checkpoint(const std::filesystem::path& path, const Checkpoint& checkpoint,
                     ArchiveFormat format = ArchiveFormat::Binary);

// Reads a checkpoint in any of the formats (the header says which). Error when the file is
// missing, not a checkpoint, of another format version, truncated, corrupted, or inconsistent
// (parameters that do not fit the architecture).
Checkpoint load_checkpoint(const std::filesystem::path& path);

// The bytes of a checkpoint file (header line and payload) and back: what save_checkpoint()
// writes and load_checkpoint() reads, for checkpoints kept elsewhere (model BLOBs in a sweep's
// database, messages between processes). checkpoint_from_bytes() makes every check that
// load_checkpoint() makes, in the same order, and names `name` (where the bytes came from) in
// its errors.
std::string checkpoint_to_bytes(const Checkpoint& checkpoint,
                                ArchiveFormat format = ArchiveFormat::Binary);
Checkpoint checkpoint_from_bytes(const std::string& bytes, const std::string& name);

}  // namespace anemone::analysis
