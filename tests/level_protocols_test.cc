// Digital level protocols: the Nivel request and answer, the BEI stream,
// round trips through the formatters, and every malformed line counted.

#include <gtest/gtest.h>

#include "ratebench/drivers/level_protocols.h"

namespace ratebench::drivers {
namespace {

TEST(Nivel, RequestIsTheDocumentedBytes) {
  EXPECT_EQ(nivel_request(), std::string("\x16\x02N0C0 G A\x03\r\n"));
  EXPECT_EQ(nivel_request(1, 2), std::string("\x16\x02N1C2 G A\x03\r\n"));
}

TEST(Nivel, ParsesAnswersInMradToDegrees) {
  auto s = parse_nivel_answer("C1N1 X:+0.123 Y:-1.500 T:+23.45\r\n");
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_NEAR(s->tilt_x_deg, 0.123e-3 * 180.0 / M_PI, 1e-12);
  EXPECT_NEAR(s->tilt_y_deg, -1.5e-3 * 180.0 / M_PI, 1e-12);
  EXPECT_TRUE(s->has_temp);
  EXPECT_DOUBLE_EQ(s->temp_c, 23.45);
  LevelSample in;
  in.tilt_x_deg = 0.0123;
  in.tilt_y_deg = -0.0456;
  in.temp_c = 21.5;
  auto back = parse_nivel_answer(format_nivel_answer(in));
  ASSERT_TRUE(back);
  EXPECT_NEAR(back->tilt_x_deg, in.tilt_x_deg, 1e-5);
  EXPECT_NEAR(back->tilt_y_deg, in.tilt_y_deg, 1e-5);
}

TEST(Nivel, MalformedAnswersNameTheField) {
  auto a = parse_nivel_answer("C1N1 X:abc Y:-1.5 T:20");
  ASSERT_FALSE(a);
  EXPECT_EQ(a.error().kind, ErrorKind::kFault);
  EXPECT_NE(a.error().message.find("field X"), std::string::npos);
  EXPECT_NE(parse_nivel_answer("C1N1 X:+0.1 T:20").error().message.find("field Y"), std::string::npos);
  EXPECT_FALSE(parse_nivel_answer("C1N1 X:+500 Y:0"));
  EXPECT_FALSE(parse_nivel_answer(""));
}

TEST(Nivel, IdentificationRequestAndAnswer) {
  EXPECT_EQ(nivel_identity_request(1, 2), std::string("\x16\x02N1C2 G I\x03\r\n"));
  auto id = parse_nivel_identity("C2N1 ID:Nivel210,N210-1234,3.01\r\n");
  ASSERT_TRUE(id);
  EXPECT_EQ(id->model, "Nivel210");
  EXPECT_EQ(id->serial, "N210-1234");
  EXPECT_EQ(id->firmware, "3.01");
  EXPECT_EQ(id->source, "device");
  const Identity in{"Nivel 220", "7", "", "device"};
  auto back = parse_nivel_identity(format_nivel_identity(in));
  ASSERT_TRUE(back);
  EXPECT_EQ(back->model, "Nivel 220");
  EXPECT_EQ(back->serial, "7");
  // A measurement, too few or too many fields, or no model: not an identification.
  EXPECT_FALSE(parse_nivel_identity("C0N0 X:+0.1 Y:+0.2 T:+20.0"));
  EXPECT_FALSE(parse_nivel_identity("C0N0 ID:Nivel210,123"));
  EXPECT_FALSE(parse_nivel_identity("C0N0 ID:a,b,c,d"));
  EXPECT_FALSE(parse_nivel_identity("C0N0 ID:,1,2"));
}

TEST(Bei, PairsLinesAcrossPiecesAndCountsTheBadOnes) {
  BeiStreamParser p;
  std::vector<LevelSample> out;
  const std::string stream =
      "X=+00.430\r\nY=-00.084\r\n"
      "Y=+01.000\r\n"                            // a Y without X
      "X=+00.100\r\nX=+00.200\r\nY=+00.300\r\n"  // X, X, Y
      "garbage\r\n"
      "X=+0a.000\r\n"
      "X=-10.500\r\nY=+02.250\r\n";
  for (size_t i = 0; i < stream.size(); i += 3) p.feed(std::string_view(stream).substr(i, 3), out);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_DOUBLE_EQ(out[0].tilt_x_deg, 0.43);
  EXPECT_DOUBLE_EQ(out[0].tilt_y_deg, -0.084);
  EXPECT_DOUBLE_EQ(out[1].tilt_x_deg, 0.2);
  EXPECT_DOUBLE_EQ(out[2].tilt_x_deg, -10.5);
  EXPECT_DOUBLE_EQ(out[2].tilt_y_deg, 2.25);
  EXPECT_EQ(p.health().samples, 3u);
  EXPECT_EQ(p.health().unpaired, 2u);
  EXPECT_EQ(p.health().bad_lines, 2u);
}

TEST(Bei, FormatRoundTrips) {
  LevelSample s;
  s.tilt_x_deg = -1.234;
  s.tilt_y_deg = 0.005;
  BeiStreamParser p;
  std::vector<LevelSample> out;
  p.feed(format_bei(s), out);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_DOUBLE_EQ(out[0].tilt_x_deg, -1.234);
  EXPECT_DOUBLE_EQ(out[0].tilt_y_deg, 0.005);
}

}  // namespace
}  // namespace ratebench::drivers
