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
//
// Identification, sent once at every power-on before the first data frame
// (ratebench's layout: the vendors' documents are not public; a unit that
// does not send it keeps the identity its bench file gives). ASCII fields,
// NUL-padded:
//   KVH-style, 64 bytes: header FE 81 FF 49, model 16, serial 32,
//     firmware 8, CRC-32 over bytes 0..59
//   STIM-style, 64 bytes: identifier 0xB7, model 15, serial 32, firmware 12,
//     CRC-32 over bytes 0..59
// The scale factors depend on the unit's range options; the defaults are
// those of a 400 deg/s, 10 g unit. The vendor's document is not public: the
// layout follows the public description in docs/wire-formats.md and is kept
// configurable rather than guessed further.

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "ratebench/core/samples.h"
#include "ratebench/drivers/instruments.h"

namespace ratebench::drivers {

uint32_t crc32_mpeg2(std::span<const uint8_t> bytes, uint32_t crc = 0xFFFFFFFFu);

inline constexpr size_t kKvhFrameBytes = 36;
inline constexpr size_t kStimDatagramBytes = 28;
inline constexpr size_t kIdentityFrameBytes = 64;   // both formats
inline constexpr size_t kIdentitySerialBytes = 32;  // the longest serial it carries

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
  // Appends decoded samples to `out`; an identification frame sets identity().
  void feed(std::span<const uint8_t> bytes, std::vector<ImuSample>& out);
  const ImuHealth& health() const { return health_; }
  // The last identification frame decoded, if any.
  const std::optional<Identity>& identity() const { return identity_; }

 protected:
  struct Format {
    std::span<const uint8_t> sync;     // bytes every frame starts with
    size_t frame_bytes;                // the whole frame, CRC included
    size_t crc_covers;                 // bytes before the big-endian CRC-32
    int counter_modulus;               // the device counter wraps here
    std::span<const uint8_t> id_sync;  // the identification frame's first bytes
    size_t id_fields_at;               // where its model, serial and firmware start
    std::array<size_t, 3> id_field_bytes;
  };
  explicit FrameDecoder(Format f) : f_(f) {}
  // The sample of a frame whose sync and CRC are good, and its counter.
  virtual ImuSample decode(const uint8_t* frame, int* counter) const = 0;

 private:
  enum class Kind { kData, kIdentity, kNone, kNeedMore };
  Kind kind_at(const uint8_t* p, size_t left) const;
  Identity decode_identity(const uint8_t* frame) const;
  Format f_;
  ImuHealth health_;
  std::optional<Identity> identity_;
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
// The identification frame; a field longer than its slot is cut.
std::array<uint8_t, kIdentityFrameBytes> encode_kvh_identity(const Identity& id);
std::array<uint8_t, kIdentityFrameBytes> encode_stim_identity(const Identity& id);

}  // namespace ratebench::drivers
