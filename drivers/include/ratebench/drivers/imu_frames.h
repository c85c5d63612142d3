#pragma once
// IMU wire formats: streaming decoders that resynchronise after garbage and
// count what they drop, and the matching encoders (used by the simulated
// lab and by tests). Byte order is big-endian on the wire in both formats.
//
// KVH 1750-style frame, 36 bytes:
//   0  header FE 81 FF 55
//   4  gyro x, y, z      float32 (rad/s, or rad per sample when configured
//                                 for increments)
//  16  accel x, y, z     float32 (g, or m/s per sample for increments)
//  28  status byte       (bit set = sensor fault)
//  29  sequence byte     (0..127 counter)
//  30  temperature       int16, degrees C
//  32  CRC-32/MPEG-2 over bytes 0..31 (poly 04C11DB7, init FFFFFFFF, no
//      reflection, no final xor)
//
// STIM300-style datagram (identifier 0x93: rate, acceleration, inclination
// left out here: ratebench uses the rate + acceleration part):
//   0  identifier 0x93
//   1  gyro x, y, z      24-bit two's complement each, LSB = gyro_lsb
//  10  gyro status byte
//  11  accel x, y, z     24-bit two's complement each, LSB = accel_lsb
//  20  accel status byte
//  21  counter           0..255
//  22  latency           uint16, microseconds
//  24  CRC-32 (the same CRC) over bytes 0..23 followed by zero padding to a
//      multiple of 4 bytes (24 is one already), big-endian
// The scale factors depend on the unit's range options; the defaults are
// those of a 400 deg/s, 10 g unit. The vendor's document is not public: the
// layout follows the public description in docs/wire-formats.md and is kept
// configurable rather than guessed further.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "ratebench/core/samples.h"
#include "ratebench/drivers/instruments.h"

namespace ratebench::drivers {

uint32_t crc32_mpeg2(std::span<const uint8_t> bytes, uint32_t crc = 0xFFFFFFFFu);

inline constexpr size_t kKvhFrameBytes = 36;
inline constexpr size_t kStimDatagramBytes = 28;

struct KvhOptions {
  double accel_unit_mps2 = 9.80665;  // the frame's accelerometer unit (g)
};

struct StimOptions {
  double gyro_lsb_radps = 0.0174532925199432958 / 16384.0;  // 2^-14 deg/s
  double accel_lsb_mps2 = 9.80665 / 524288.0;               // 2^-19 g
};

// A decoder fed arbitrary chunks of bytes. Complete, valid frames come out
// as samples; everything else is counted in health(). The scan is shared:
// find the sync bytes, check the CRC-32 that follows the covered bytes,
// step one byte past a false or corrupt frame, and count counter gaps. Each
// format says only where its fields are.
class FrameDecoder {
 public:
  virtual ~FrameDecoder() = default;
  // Appends decoded samples to `out`.
  void feed(std::span<const uint8_t> bytes, std::vector<ImuSample>& out);
  const ImuHealth& health() const { return health_; }

 protected:
  struct Format {
    std::span<const uint8_t> sync;  // bytes every frame starts with
    size_t frame_bytes;             // the whole frame, CRC included
    size_t crc_covers;              // bytes before the big-endian CRC-32
    int counter_modulus;            // the device counter wraps here
  };
  explicit FrameDecoder(Format f) : f_(f) {}
  // The sample of a frame whose sync and CRC are good, and its counter.
  virtual ImuSample decode(const uint8_t* frame, int* counter) const = 0;

 private:
  Format f_;
  ImuHealth health_;
  std::vector<uint8_t> buf_;
  int last_counter_ = -1;
  bool synced_ = false;
};

class KvhDecoder final : public FrameDecoder {
 public:
  explicit KvhDecoder(KvhOptions options = {});

 private:
  ImuSample decode(const uint8_t* frame, int* counter) const override;
  KvhOptions o_;
};

class StimDecoder final : public FrameDecoder {
 public:
  explicit StimDecoder(StimOptions options = {});

 private:
  ImuSample decode(const uint8_t* frame, int* counter) const override;
  StimOptions o_;
};

std::array<uint8_t, kKvhFrameBytes> encode_kvh(const ImuSample& s, const KvhOptions& o = {});
std::array<uint8_t, kStimDatagramBytes> encode_stim(const ImuSample& s, const StimOptions& o = {});

}  // namespace ratebench::drivers
