#include "ratebench/drivers/imu_frames.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <string>
#include <utility>

namespace ratebench::drivers {

namespace {

// Table-driven, MSB-first CRC-32 (polynomial 0x04C11DB7).
constexpr std::array<uint32_t, 256> make_table() {
  std::array<uint32_t, 256> t{};
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i << 24;
    for (int k = 0; k < 8; ++k) c = (c & 0x80000000u) ? (c << 1) ^ 0x04C11DB7u : c << 1;
    t[i] = c;
  }
  return t;
}
constexpr auto kCrcTable = make_table();

uint32_t be32(const uint8_t* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | p[3];
}
void put_be32(uint8_t* p, uint32_t v) {
  p[0] = static_cast<uint8_t>(v >> 24);
  p[1] = static_cast<uint8_t>(v >> 16);
  p[2] = static_cast<uint8_t>(v >> 8);
  p[3] = static_cast<uint8_t>(v);
}
float be_float(const uint8_t* p) { return std::bit_cast<float>(be32(p)); }
int32_t be24s(const uint8_t* p) {
  const int32_t v = (int32_t{p[0]} << 16) | (int32_t{p[1]} << 8) | p[2];
  return (v & 0x800000) ? v - 0x1000000 : v;
}
void put_be24s(uint8_t* p, double v) {
  const auto q = static_cast<int32_t>(std::clamp(std::lround(v), -8388608L, 8388607L));
  const auto u = static_cast<uint32_t>(q) & 0xFFFFFFu;
  p[0] = static_cast<uint8_t>(u >> 16);
  p[1] = static_cast<uint8_t>(u >> 8);
  p[2] = static_cast<uint8_t>(u);
}

constexpr std::array<uint8_t, 4> kKvhHeader = {0xFE, 0x81, 0xFF, 0x55};
constexpr std::array<uint8_t, 1> kStimId = {0x93};
constexpr std::array<uint8_t, 4> kKvhIdHeader = {0xFE, 0x81, 0xFF, 0x49};
constexpr std::array<uint8_t, 1> kStimIdId = {0xB7};
constexpr std::array<size_t, 3> kKvhIdFields = {16, kIdentitySerialBytes, 8};
constexpr std::array<size_t, 3> kStimIdFields = {15, kIdentitySerialBytes, 12};

template <size_t N>
std::array<uint8_t, kIdentityFrameBytes> encode_identity(const std::array<uint8_t, N>& sync,
                                                         const std::array<size_t, 3>& widths, const Identity& id) {
  std::array<uint8_t, kIdentityFrameBytes> f{};
  std::copy(sync.begin(), sync.end(), f.begin());
  size_t at = N;
  for (size_t k = 0; k < 3; ++k) {
    const std::string& v = k == 0 ? id.model : k == 1 ? id.serial : id.firmware;
    std::copy_n(v.begin(), std::min(v.size(), widths[k]), f.begin() + static_cast<long>(at));
    at += widths[k];
  }
  put_be32(f.data() + kIdentityFrameBytes - 4, crc32_mpeg2({f.data(), kIdentityFrameBytes - 4}));
  return f;
}

}  // namespace

uint32_t crc32_mpeg2(std::span<const uint8_t> bytes, uint32_t crc) {
  for (uint8_t b : bytes) crc = (crc << 8) ^ kCrcTable[((crc >> 24) ^ b) & 0xFF];
  return crc;
}

FrameDecoder::Kind FrameDecoder::kind_at(const uint8_t* p, size_t left) const {
  // A whole sync is a frame's start; a buffer that ends inside one may be.
  bool partial = false;
  for (const auto& [sync, kind] : {std::pair{f_.sync, Kind::kData}, std::pair{f_.id_sync, Kind::kIdentity}}) {
    if (sync.empty()) continue;
    const size_t n = std::min(left, sync.size());
    if (!std::equal(sync.begin(), sync.begin() + static_cast<long>(n), p)) continue;
    if (n == sync.size()) return kind;
    partial = true;
  }
  return partial ? Kind::kNeedMore : Kind::kNone;
}

Identity FrameDecoder::decode_identity(const uint8_t* frame) const {
  std::array<std::string, 3> text;
  size_t at = f_.id_fields_at;
  for (size_t k = 0; k < 3; ++k) {
    const auto* b = reinterpret_cast<const char*>(frame + at);
    text[k].assign(b, strnlen(b, f_.id_field_bytes[k]));
    at += f_.id_field_bytes[k];
  }
  return Identity{text[0], text[1], text[2], "device"};
}

void FrameDecoder::feed(std::span<const uint8_t> bytes, std::vector<ImuSample>& out) {
  buf_.insert(buf_.end(), bytes.begin(), bytes.end());
  size_t pos = 0;
  while (pos < buf_.size()) {
    const uint8_t* p = buf_.data() + pos;
    const size_t left = buf_.size() - pos;
    const Kind kind = kind_at(p, left);
    if (kind == Kind::kNeedMore) break;
    if (kind == Kind::kNone) {
      // Everything before the next (possibly partial) sync is garbage.
      size_t skip = 1;
      while (skip < left && kind_at(p + skip, left - skip) == Kind::kNone) ++skip;
      health_.bytes_discarded += skip;
      if (synced_) ++health_.resyncs, synced_ = false;
      pos += skip;
      continue;
    }
    const bool data = kind == Kind::kData;
    const size_t frame_bytes = data ? f_.frame_bytes : kIdentityFrameBytes;
    const size_t covers = data ? f_.crc_covers : kIdentityFrameBytes - 4;
    if (left < frame_bytes) break;
    if (crc32_mpeg2({p, covers}) != be32(p + covers)) {
      // A corrupt frame or a false sync: step one byte and search again.
      ++health_.checksum_errors;
      health_.bytes_discarded += 1;
      if (synced_) ++health_.resyncs, synced_ = false;
      pos += 1;
      continue;
    }
    synced_ = true;
    pos += frame_bytes;
    if (!data) {
      identity_ = decode_identity(p);
      ++health_.identity_frames;
      continue;
    }
    int counter = 0;
    out.push_back(decode(p, &counter));
    if (last_counter_ >= 0) {
      const int m = f_.counter_modulus;
      health_.counter_gaps += static_cast<uint64_t>(((counter - last_counter_ - 1) % m + m) % m);
    }
    last_counter_ = counter;
    ++health_.frames;
  }
  buf_.erase(buf_.begin(), buf_.begin() + static_cast<long>(pos));
}

KvhDecoder::KvhDecoder(KvhOptions options)
    : FrameDecoder({kKvhHeader, kKvhFrameBytes, 32, 128, kKvhIdHeader, 4, kKvhIdFields}), o_(options) {}

ImuSample KvhDecoder::decode(const uint8_t* p, int* counter) const {
  ImuSample s;
  for (int k = 0; k < 3; ++k) {
    s.omega_b_radps[k] = be_float(p + 4 + 4 * k);
    s.f_b_mps2[k] = be_float(p + 16 + 4 * k) * o_.accel_unit_mps2;
  }
  s.status = p[28];
  s.counter = p[29];
  s.temp_c = static_cast<int16_t>((uint16_t{p[30]} << 8) | p[31]);
  *counter = p[29] & 0x7F;
  return s;
}

StimDecoder::StimDecoder(StimOptions options)
    : FrameDecoder({kStimId, kStimDatagramBytes, 24, 256, kStimIdId, 1, kStimIdFields}), o_(options) {}

ImuSample StimDecoder::decode(const uint8_t* p, int* counter) const {
  ImuSample s;
  for (int k = 0; k < 3; ++k) {
    s.omega_b_radps[k] = be24s(p + 1 + 3 * k) * o_.gyro_lsb_radps;
    s.f_b_mps2[k] = be24s(p + 11 + 3 * k) * o_.accel_lsb_mps2;
  }
  s.status = (uint32_t{p[10]} << 8) | p[20];
  s.counter = p[21];
  *counter = p[21];
  return s;
}

std::array<uint8_t, kKvhFrameBytes> encode_kvh(const ImuSample& s, const KvhOptions& o) {
  std::array<uint8_t, kKvhFrameBytes> f{};
  std::copy(kKvhHeader.begin(), kKvhHeader.end(), f.begin());
  for (int k = 0; k < 3; ++k) {
    put_be32(f.data() + 4 + 4 * k, std::bit_cast<uint32_t>(static_cast<float>(s.omega_b_radps[k])));
    put_be32(f.data() + 16 + 4 * k, std::bit_cast<uint32_t>(static_cast<float>(s.f_b_mps2[k] / o.accel_unit_mps2)));
  }
  f[28] = static_cast<uint8_t>(s.status);
  f[29] = static_cast<uint8_t>(s.counter & 0x7F);
  const auto t = static_cast<int16_t>(std::lround(s.temp_c));
  f[30] = static_cast<uint8_t>(static_cast<uint16_t>(t) >> 8);
  f[31] = static_cast<uint8_t>(static_cast<uint16_t>(t));
  put_be32(f.data() + 32, crc32_mpeg2({f.data(), 32}));
  return f;
}

std::array<uint8_t, kStimDatagramBytes> encode_stim(const ImuSample& s, const StimOptions& o) {
  std::array<uint8_t, kStimDatagramBytes> f{};
  f[0] = kStimId[0];
  for (int k = 0; k < 3; ++k) {
    put_be24s(f.data() + 1 + 3 * k, s.omega_b_radps[k] / o.gyro_lsb_radps);
    put_be24s(f.data() + 11 + 3 * k, s.f_b_mps2[k] / o.accel_lsb_mps2);
  }
  f[10] = static_cast<uint8_t>(s.status >> 8);
  f[20] = static_cast<uint8_t>(s.status);
  f[21] = static_cast<uint8_t>(s.counter);
  f[22] = 0;
  f[23] = 0;
  put_be32(f.data() + 24, crc32_mpeg2({f.data(), 24}));
  return f;
}

std::array<uint8_t, kIdentityFrameBytes> encode_kvh_identity(const Identity& id) {
  static_assert(4 + 16 + kIdentitySerialBytes + 8 + 4 == kIdentityFrameBytes);
  return encode_identity(kKvhIdHeader, kKvhIdFields, id);
}

std::array<uint8_t, kIdentityFrameBytes> encode_stim_identity(const Identity& id) {
  static_assert(1 + 15 + kIdentitySerialBytes + 12 + 4 == kIdentityFrameBytes);
  return encode_identity(kStimIdId, kStimIdFields, id);
}

}  // namespace ratebench::drivers
