// IMU wire formats: the CRC against its published check value, exact round
// trips, and the decoders' behaviour on garbage, corruption and lost frames.

#include <gtest/gtest.h>

#include <random>

#include "ratebench/drivers/imu_frames.h"

namespace ratebench::drivers {
namespace {

std::vector<ImuSample> samples(int n) {
  std::vector<ImuSample> out;
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int i = 0; i < n; ++i) {
    ImuSample s;
    s.omega_b_radps = Eigen::Vector3d(1e-3 * g(rng), 0.5 * g(rng), -7.3e-5);
    s.f_b_mps2 = Eigen::Vector3d(0.01 * g(rng), 0.02 * g(rng), -9.81 + 0.01 * g(rng));
    s.counter = static_cast<uint32_t>(i);
    s.temp_c = 31.0;
    out.push_back(s);
  }
  return out;
}

template <size_t N>
void append(std::vector<uint8_t>& v, const std::array<uint8_t, N>& f) {
  v.insert(v.end(), f.begin(), f.end());
}

TEST(Crc32Mpeg2, MatchesTheCatalogueCheckValue) {
  const std::string check = "123456789";
  EXPECT_EQ(crc32_mpeg2({reinterpret_cast<const uint8_t*>(check.data()), check.size()}), 0x0376E6E7u);
}

TEST(KvhFrames, RoundTripToFloatPrecision) {
  KvhDecoder d;
  std::vector<uint8_t> bytes;
  const auto in = samples(200);
  for (const auto& s : in) append(bytes, encode_kvh(s));
  std::vector<ImuSample> out;
  // Feed in awkward pieces: frames split anywhere.
  for (size_t i = 0; i < bytes.size(); i += 7) d.feed({bytes.data() + i, std::min<size_t>(7, bytes.size() - i)}, out);
  ASSERT_EQ(out.size(), in.size());
  for (size_t i = 0; i < in.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(out[i].omega_b_radps[k], static_cast<double>(static_cast<float>(in[i].omega_b_radps[k])));
      EXPECT_NEAR(out[i].f_b_mps2[k], in[i].f_b_mps2[k], 1e-6);
    }
    EXPECT_EQ(out[i].counter, in[i].counter & 0x7F);
    EXPECT_EQ(out[i].temp_c, 31.0);
  }
  EXPECT_EQ(d.health().frames, 200u);
  EXPECT_EQ(d.health().checksum_errors + d.health().counter_gaps + d.health().bytes_discarded + d.health().resyncs, 0u);
}

TEST(KvhFrames, ResynchronisesAfterGarbageAndCountsIt) {
  KvhDecoder d;
  std::vector<uint8_t> bytes;
  const auto in = samples(10);
  for (int i = 0; i < 5; ++i) append(bytes, encode_kvh(in[static_cast<size_t>(i)]));
  const std::vector<uint8_t> garbage = {0x01, 0xFE, 0x81, 0x00, 0x55, 0xFE, 0x81, 0xFF};  // a false partial header too
  bytes.insert(bytes.end(), garbage.begin(), garbage.end());
  for (int i = 5; i < 10; ++i) append(bytes, encode_kvh(in[static_cast<size_t>(i)]));
  std::vector<ImuSample> out;
  d.feed(bytes, out);
  EXPECT_EQ(out.size(), 10u);
  EXPECT_EQ(d.health().bytes_discarded, garbage.size());
  EXPECT_EQ(d.health().resyncs, 1u);
  EXPECT_EQ(d.health().counter_gaps, 0u);
}

TEST(KvhFrames, CorruptFramesFailTheirCrcAndDroppedOnesShowAsGaps) {
  KvhDecoder d;
  std::vector<uint8_t> bytes;
  const auto in = samples(20);
  for (int i = 0; i < 20; ++i) {
    if (i == 7) continue;  // lost on the line
    auto f = encode_kvh(in[static_cast<size_t>(i)]);
    if (i == 12) f[10] ^= 0x40;  // a flipped bit
    append(bytes, f);
  }
  std::vector<ImuSample> out;
  d.feed(bytes, out);
  EXPECT_EQ(out.size(), 18u);
  EXPECT_EQ(d.health().checksum_errors, 1u);
  EXPECT_EQ(d.health().counter_gaps, 2u);  // frame 7 lost, frame 12 rejected
  EXPECT_EQ(d.health().bytes_discarded, kKvhFrameBytes);
}

TEST(StimDatagrams, RoundTripWithinOneLsbAndCountGaps) {
  StimDecoder d;
  StimOptions o;
  std::vector<uint8_t> bytes = {0x13, 0x37};  // noise before the first datagram
  const auto in = samples(300);
  for (size_t i = 0; i < in.size(); ++i) {
    if (i == 100) continue;
    append(bytes, encode_stim(in[i], o));
  }
  std::vector<ImuSample> out;
  for (size_t i = 0; i < bytes.size(); i += 5) d.feed({bytes.data() + i, std::min<size_t>(5, bytes.size() - i)}, out);
  ASSERT_EQ(out.size(), 299u);
  for (size_t i = 0; i < 50; ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(out[i].omega_b_radps[k], in[i].omega_b_radps[k], 0.5 * o.gyro_lsb_radps + 1e-15);
      EXPECT_NEAR(out[i].f_b_mps2[k], in[i].f_b_mps2[k], 0.5 * o.accel_lsb_mps2 + 1e-12);
    }
  }
  EXPECT_EQ(d.health().counter_gaps, 1u);
  EXPECT_EQ(d.health().bytes_discarded, 2u);
}

// The power-on identification: found among data frames and garbage, in any
// piece sizes, checked by its CRC, and never taken for a sample.
template <typename Decoder, typename Encode, typename EncodeId>
void identification_round_trip(Encode encode, EncodeId encode_id) {
  const Identity said{"KVH-1750-IMU", "SN-240117-0042", "2.3.1", "device"};
  std::vector<uint8_t> bytes = {0x49, 0xB7, 0xFE, 0x81, 0xFF, 0x13};  // garbage with sync look-alikes
  append(bytes, encode_id(said));
  for (const ImuSample& s : samples(20)) append(bytes, encode(s));
  for (size_t piece : {size_t{1}, size_t{7}, size_t{64}, bytes.size()}) {
    Decoder d;
    std::vector<ImuSample> out;
    for (size_t at = 0; at < bytes.size(); at += piece) {
      d.feed({bytes.data() + at, std::min(piece, bytes.size() - at)}, out);
    }
    ASSERT_TRUE(d.identity()) << "piece " << piece;
    EXPECT_EQ(d.identity()->model, said.model);
    EXPECT_EQ(d.identity()->serial, said.serial);
    EXPECT_EQ(d.identity()->firmware, said.firmware);
    EXPECT_EQ(d.identity()->source, "device");
    EXPECT_EQ(d.health().identity_frames, 1u);
    EXPECT_EQ(d.health().frames, 20u);
    EXPECT_EQ(out.size(), 20u);
    EXPECT_EQ(d.health().bytes_discarded, 6u);
  }
  // A corrupt identification is not believed.
  std::vector<uint8_t> bad;
  append(bad, encode_id(said));
  bad[20] ^= 0x01;
  for (const ImuSample& s : samples(3)) append(bad, encode(s));
  Decoder d;
  std::vector<ImuSample> out;
  d.feed(bad, out);
  EXPECT_FALSE(d.identity());
  EXPECT_EQ(d.health().identity_frames, 0u);
  EXPECT_GE(d.health().checksum_errors, 1u);
  EXPECT_EQ(out.size(), 3u);
}

TEST(KvhFrames, IdentificationIsDecodedAmongFramesAndGarbage) {
  identification_round_trip<KvhDecoder>([](const ImuSample& s) { return encode_kvh(s); },
                                        [](const Identity& id) { return encode_kvh_identity(id); });
}

TEST(StimDatagrams, IdentificationIsDecodedAmongFramesAndGarbage) {
  identification_round_trip<StimDecoder>([](const ImuSample& s) { return encode_stim(s); },
                                         [](const Identity& id) { return encode_stim_identity(id); });
}

TEST(IdentificationFrames, FieldsLongerThanTheirSlotAreCut) {
  const Identity id{"A-MODEL-NAME-LONGER-THAN-SIXTEEN", "S", "", "device"};
  StimDecoder d;
  std::vector<ImuSample> out;
  const auto f = encode_stim_identity(id);
  d.feed(f, out);
  ASSERT_TRUE(d.identity());
  EXPECT_EQ(d.identity()->model, "A-MODEL-NAME-LO");  // 15 bytes in the STIM-style layout
  EXPECT_EQ(d.identity()->serial, "S");
  EXPECT_EQ(d.identity()->firmware, "");
}

}  // namespace
}  // namespace ratebench::drivers
