#pragma once
// The quick look after a field day (`anemone plot`): one mission's synchronized channels on a
// shared time axis, one panel per channel (controls first, in the dataset's order), every
// segment drawn as its own line so that gaps and segment cuts show as breaks, with the cuts'
// count in the caption. raw_figure draws the stored samples themselves.

#include <string>
#include <vector>

#include "anemone/logger/dataset.hpp"
#include "anemone/logger/store.hpp"
#include "anemone/reports/figure.hpp"

namespace anemone::reports {

// `channels` empty: every channel of the dataset. A name is a channel name or STREAM.CHANNEL;
// an unknown one is an anemone::Error listing the dataset's channels.
Figure dataset_figure(const logger::Dataset& dataset, const std::vector<std::string>& channels);

// The raw samples instead (`anemone plot --raw`): every stream's channels exactly as stored, no
// resampling, on the mission's timeline in seconds from its start (the axis datasets use: the
// receive clock of a live recording, the vehicle's source clock for a faster-than-real-time
// replay; logger/timeline.hpp), one panel per channel titled STREAM.CHANNEL (streams in the
// store's order). A line breaks at every recorded gap of its stream or of the whole mission and
// at every hole longer than 5 mean sample intervals of the stream; the caption counts both. A
// missing reading (NaN) is left out. Channel names as for dataset_figure; an unknown one is an
// anemone::Error listing the mission's channels.
Figure raw_figure(logger::MissionStore& store, const logger::MissionInfo& mission,
                  const std::vector<std::string>& channels);

}  // namespace anemone::reports
