#include "ratebench/estimation/segments.h"

#include <algorithm>

namespace ratebench::estimation {

std::vector<LabelRun> label_runs(std::span<const int32_t> ids, size_t begin, size_t end) {
  std::vector<LabelRun> out;
  end = std::min(end, ids.size());
  for (size_t i = begin; i < end;) {
    size_t j = i;
    while (j < end && ids[j] == ids[i]) ++j;
    out.push_back({i, j, ids[i]});
    i = j;
  }
  return out;
}

PositionSegments position_segments(std::span<const int32_t> ids, std::span<const std::string> names) {
  PositionSegments out;
  for (const LabelRun& run : label_runs(ids)) {
    if (run.id < 0) continue;
    std::optional<PositionSegment> seg;
    if (static_cast<size_t>(run.id) < names.size()) seg = parse_position_label(names[static_cast<size_t>(run.id)]);
    if (!seg) {
      out.bad = run;
      return out;
    }
    seg->begin = run.begin;
    seg->end = run.end;
    out.segments.push_back(std::move(*seg));
  }
  return out;
}

}  // namespace ratebench::estimation
