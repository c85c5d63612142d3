#include "ratebench/drivers/imu_frames.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>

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

constexpr uint8_t kKvhHeader[4] = {0xFE, 0x81, 0xFF, 0x55};
constexpr uint8_t kStimId = 0x93;

}  // namespace

uint32_t crc32_mpeg2(std::span<const uint8_t> bytes, uint32_t crc) {
  for (uint8_t b : bytes) crc = (crc << 8) ^ kCrcTable[((crc >> 24) ^ b) & 0xFF];
  return crc;
}

void KvhDecoder::feed(std::span<const uint8_t> bytes, std::vector<ImuSample>& out) {
  buf_.insert(buf_.end(), bytes.begin(), bytes.end());
  size_t pos = 0;
  while (buf_.size() - pos >= kKvhFrameBytes) {
    const uint8_t* p = buf_.data() + pos;
    if (std::memcmp(p, kKvhHeader, 4) != 0) {
      // Search for the next header; everything before it is garbage.
      const uint8_t* end = buf_.data() + buf_.size();
      const auto* next = std::search(p + 1, end, std::begin(kKvhHeader), std::end(kKvhHeader));
      // No header yet: keep the last 3 bytes, which may begin one.
      const size_t skip = next != end ? static_cast<size_t>(next - p) : std::max<size_t>(1, buf_.size() - pos - 3);
      health_.bytes_discarded += skip;
      if (synced_) ++health_.resyncs, synced_ = false;
      pos += skip;
      continue;
    }
    if (crc32_mpeg2({p, 32}) != be32(p + 32)) {
      // A header that fails its CRC: corrupt frame or false header; step one byte.
      ++health_.checksum_errors;
      health_.bytes_discarded += 1;
      if (synced_) ++health_.resyncs, synced_ = false;
      pos += 1;
      continue;
    }
    ImuSample s;
    for (int k = 0; k < 3; ++k) {
      s.omega_b_radps[k] = be_float(p + 4 + 4 * k);
      s.f_b_mps2[k] = be_float(p + 16 + 4 * k) * o_.accel_unit_mps2;
    }
    s.status = p[28];
    s.counter = p[29];
    s.temp_c = static_cast<int16_t>((uint16_t{p[30]} << 8) | p[31]);
    const int seq = p[29] & 0x7F;
    if (last_seq_ >= 0) {
      const int gap = (seq - last_seq_ - 1 + 128) % 128;
      health_.counter_gaps += static_cast<uint64_t>(gap);
    }
    last_seq_ = seq;
    ++health_.frames;
    synced_ = true;
    out.push_back(s);
    pos += kKvhFrameBytes;
  }
  buf_.erase(buf_.begin(), buf_.begin() + static_cast<long>(pos));
}

void StimDecoder::feed(std::span<const uint8_t> bytes, std::vector<ImuSample>& out) {
  buf_.insert(buf_.end(), bytes.begin(), bytes.end());
  size_t pos = 0;
  while (buf_.size() - pos >= kStimDatagramBytes) {
    const uint8_t* p = buf_.data() + pos;
    if (p[0] != kStimId) {
      const uint8_t* next = std::find(p + 1, static_cast<const uint8_t*>(buf_.data() + buf_.size()), kStimId);
      const size_t skip = static_cast<size_t>(next - p);
      health_.bytes_discarded += skip;
      if (synced_) ++health_.resyncs, synced_ = false;
      pos += skip;
      continue;
    }
    if (crc32_mpeg2({p, 24}) != be32(p + 24)) {
      ++health_.checksum_errors;
      health_.bytes_discarded += 1;
      if (synced_) ++health_.resyncs, synced_ = false;
      pos += 1;
      continue;
    }
    ImuSample s;
    for (int k = 0; k < 3; ++k) {
      s.omega_b_radps[k] = be24s(p + 1 + 3 * k) * o_.gyro_lsb_radps;
      s.f_b_mps2[k] = be24s(p + 11 + 3 * k) * o_.accel_lsb_mps2;
    }
    s.status = (uint32_t{p[10]} << 8) | p[20];
    s.counter = p[21];
    const int c = p[21];
    if (last_counter_ >= 0) health_.counter_gaps += static_cast<uint64_t>((c - last_counter_ - 1 + 256) % 256);
    last_counter_ = c;
    ++health_.frames;
    synced_ = true;
    out.push_back(s);
    pos += kStimDatagramBytes;
  }
  buf_.erase(buf_.begin(), buf_.begin() + static_cast<long>(pos));
}

std::array<uint8_t, kKvhFrameBytes> encode_kvh(const ImuSample& s, const KvhOptions& o) {
  std::array<uint8_t, kKvhFrameBytes> f{};
  std::memcpy(f.data(), kKvhHeader, 4);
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
  f[0] = kStimId;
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

}  // namespace ratebench::drivers
