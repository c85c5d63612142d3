// libFuzzer target: both IMU frame decoders on arbitrary bytes, fed in
// pieces whose sizes the input chooses. Invariants: every byte is accounted
// for (decoded as a frame or an identification, discarded, or still
// buffered: less than the longest frame), and every decoded frame comes out
// as one sample.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "ratebench/drivers/imu_frames.h"

namespace {

template <typename Decoder>
void run(const uint8_t* data, size_t size, size_t frame_bytes) {
  Decoder d;
  std::vector<ratebench::ImuSample> out;
  size_t pos = 0;
  while (pos < size) {
    const size_t piece = 1 + data[pos] % 64;
    const size_t n = std::min(piece, size - pos);
    d.feed({data + pos, n}, out);
    pos += n;
  }
  const auto& h = d.health();
  const size_t accounted =
      h.frames * frame_bytes + h.identity_frames * ratebench::drivers::kIdentityFrameBytes + h.bytes_discarded;
  if (accounted > size || size - accounted >= std::max(frame_bytes, ratebench::drivers::kIdentityFrameBytes))
    __builtin_trap();
  if ((h.identity_frames > 0) != d.identity().has_value()) __builtin_trap();
  if (out.size() != h.frames) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  run<ratebench::drivers::KvhDecoder>(data, size, ratebench::drivers::kKvhFrameBytes);
  run<ratebench::drivers::StimDecoder>(data, size, ratebench::drivers::kStimDatagramBytes);
  return 0;
}
