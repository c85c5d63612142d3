#pragma once
// How a labelled record is cut into segments: one place for the runner, the
// CLI and the report. A record's samples carry a label id each (an index
// into its list of label names; -1 = outside any record: motion, settling).

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "ratebench/estimation/multiposition.h"

namespace ratebench::estimation {

// A run of consecutive samples [begin, end) with one label id.
struct LabelRun {
  size_t begin = 0, end = 0;
  int32_t id = -1;
};

// The runs of ids[begin, end), in order; runs with id -1 included.
std::vector<LabelRun> label_runs(std::span<const int32_t> ids, size_t begin = 0, size_t end = SIZE_MAX);

// Known-orientation segments: every labelled run parsed as a position
// ("+x", "-z@90") or a turn ("rot:z:-360"); unlabelled runs are transitions.
// On a label that is neither, `bad` is the first such run (the caller names
// where it is) and `segments` holds those before it.
struct PositionSegments {
  std::vector<PositionSegment> segments;
  std::optional<LabelRun> bad;
};
PositionSegments position_segments(std::span<const int32_t> ids, std::span<const std::string> names);

}  // namespace ratebench::estimation
