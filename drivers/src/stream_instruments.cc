#include "ratebench/drivers/stream_instruments.h"

#include <algorithm>
#include <cstdio>

namespace ratebench::drivers {

namespace {
ImuHealth& operator+=(ImuHealth& a, const ImuHealth& b) {
  a.frames += b.frames;
  a.identity_frames += b.identity_frames;
  a.checksum_errors += b.checksum_errors;
  a.counter_gaps += b.counter_gaps;
  a.resyncs += b.resyncs;
  a.bytes_discarded += b.bytes_discarded;
  return a;
}
}  // namespace

StreamImu::StreamImu(std::unique_ptr<ByteStream> link, const StreamImuConfig& c, Clock& clock, Clock* wall)
    : link_(std::move(link)),
      c_(c),
      clock_(clock),
      own_wall_(wall ? nullptr : std::make_unique<MonotonicClock>()),
      wall_(wall ? *wall : *own_wall_),
      buf_(64 * 1024),
      modulus_(c.format == ImuFormat::kKvh ? 128 : 256) {
  restart();
}

std::unique_ptr<FrameDecoder> StreamImu::make_decoder() const {
  if (c_.format == ImuFormat::kKvh) return std::make_unique<KvhDecoder>(c_.kvh);
  return std::make_unique<StimDecoder>(c_.stim);
}

ImuHealth StreamImu::health() const {
  ImuHealth h = earlier_;
  return h += decoder_->health();
}

void StreamImu::restart() {
  anchored_ = false;
  seen_frame_ = false;
  last_counter_ = -1;
  restarted_s_ = clock_.now_s();
  restarted_wall_s_ = wall_.now_s();
  link_->flush_input();
  // The flush cut the stream anywhere: a fresh decoder holds no partial
  // frame and no last counter, so the discarded frames are neither a
  // checksum error nor a gap. Its counts add to the earlier records'.
  if (decoder_) {
    earlier_ += decoder_->health();
    if (decoder_->identity()) earlier_identity_ = decoder_->identity();
  }
  decoder_ = make_decoder();
  decoded_.clear();
}

bool StreamImu::silent_for(double now_s, double bench_s, double wall_s, double fast_wall_s) const {
  const double since_s = now_s - (seen_frame_ ? last_frame_clock_s_ : restarted_s_);
  const double since_wall_s = wall_.now_s() - (seen_frame_ ? last_frame_wall_s_ : restarted_wall_s_);
  const bool fast_clock = since_s > 2.0 * since_wall_s;
  return since_s > bench_s && since_wall_s > (fast_clock ? std::max(wall_s, fast_wall_s) : wall_s);
}

Result<size_t> StreamImu::poll(std::vector<ImuSample>& out, size_t max) {
  // Take what has arrived (briefly waiting for the first byte).
  for (int reads = 0; reads < 64; ++reads) {
    Result<size_t> n = link_->read(buf_, reads == 0 ? 2 : 0);
    if (!n) return n.error();
    if (*n == 0) break;
    decoder_->feed(std::span<const uint8_t>(buf_.data(), *n), decoded_);
    if (decoded_.size() >= max) break;
  }
  const double now_s = clock_.now_s();
  const double dt_s = 1.0 / c_.rate_hz;
  if (decoded_.empty()) {
    const double silent_s = now_s - (seen_frame_ ? last_frame_clock_s_ : restarted_s_);
    if (silent_for(now_s, c_.stale_s, kStaleWall_s, kStaleWallFast_s)) {
      char b[128];
      std::snprintf(b, sizeof b, ": no valid IMU frame for %.1f s", silent_s);
      return Error::fault(link_->name() + b);
    }
    return size_t{0};
  }
  const size_t take = std::min(max, decoded_.size());
  // Count frames by the device counter, so a missing frame keeps its slot
  // (held in t_s until the anchor is known).
  int64_t k = frames_since_anchor_;
  int first_step = 1;
  for (size_t i = 0; i < take; ++i) {
    const int c = static_cast<int>(decoded_[i].counter % static_cast<uint32_t>(modulus_));
    const int step = last_counter_ < 0 ? 1 : (c - last_counter_ + modulus_) % modulus_;
    if (i == 0) first_step = step;
    k += std::max(step, 1);
    decoded_[i].t_s = static_cast<double>(k);
    last_counter_ = c;
  }
  // Anchor (again) at the first frame, after a power cycle the caller did
  // not announce, or when stamps would run ahead of the clock. Frames that
  // merely arrive late, in bursts, keep their slots: at a high simulated
  // speed a few milliseconds of delivery are seconds of bench time, and a
  // loaded machine may hold up the reader or the device's sender for longer.
  // So a silence alone does not re-anchor: frames after it that continue the
  // counter were queued; a power cycle restarts the counter (it continues
  // by chance once in `modulus_` cycles: those stamps then stay behind).
  // A new anchor never takes the record's time back: the batch's first frame
  // comes after the last one stamped. A unit whose clock runs fast (50 ppm is
  // half a second in under three hours) keeps its own pace ahead of the
  // bench's rather than stepping back, which would break every analysis.
  const double last_t = anchor_t_s_ + static_cast<double>(k) * dt_s;
  const bool power_cycled = seen_frame_ && first_step != 1 && silent_for(now_s, 1.0, kReanchorWall_s);
  if (!anchored_ || power_cycled || last_t - now_s > 0.5) {
    double anchor_s = now_s - static_cast<double>(k) * dt_s;
    if (seen_frame_) anchor_s = std::max(anchor_s, last_stamp_s_ + dt_s - decoded_[0].t_s * dt_s);
    anchored_ = true;
    anchor_t_s_ = anchor_s;
  }
  for (size_t i = 0; i < take; ++i) {
    ImuSample s = decoded_[i];
    s.t_s = anchor_t_s_ + s.t_s * dt_s;
    last_stamp_s_ = s.t_s;
    out.push_back(s);
  }
  frames_since_anchor_ = k;
  decoded_.erase(decoded_.begin(), decoded_.begin() + static_cast<long>(take));
  seen_frame_ = true;
  last_frame_clock_s_ = now_s;
  last_frame_wall_s_ = wall_.now_s();
  return take;
}

Result<Identity> StreamImu::identify() {
  if (decoder_->identity()) return *decoder_->identity();
  if (earlier_identity_) return *earlier_identity_;
  return c_.identity;
}

Result<Identity> NivelLevel::identify() {
  link_->flush_input();
  pending_.clear();
  if (Status s = link_->write(nivel_identity_request(c_.node, c_.channel)); !s) return s.error();
  Result<std::string> line = read_line(*link_, pending_, c_.timeout_ms);
  std::optional<Identity> said = line ? parse_nivel_identity(*line) : std::nullopt;
  link_->flush_input();  // a late answer must not pass for a reading
  pending_.clear();
  return said ? *said : c_.identity;
}

Result<LevelSample> NivelLevel::read() {
  link_->flush_input();  // a late answer to an earlier request is stale
  pending_.clear();
  if (Status s = link_->write(nivel_request(c_.node, c_.channel)); !s) return s.error();
  Result<std::string> line = read_line(*link_, pending_, c_.timeout_ms);
  if (!line) return line.error();
  Result<LevelSample> s = parse_nivel_answer(*line);
  if (!s) return Error::fault(link_->name() + ": " + s.error().message);
  s->t_s = clock_.now_s();
  return s;
}

Result<LevelSample> BeiLevel::read() {
  // The answer timeout is the protocol's, in wall time (as the link's reads).
  MonotonicClock wall;
  const int64_t deadline_ns = wall.now_ns() + int64_t{c_.timeout_ms} * 1'000'000;
  got_.clear();
  uint8_t b[1024];
  for (;;) {
    // Take what is already there (the newest pair wins) ...
    for (;;) {
      Result<size_t> n = link_->read(b, 0);
      if (!n) return n.error();
      if (*n == 0) break;
      parser_.feed(std::string_view(reinterpret_cast<const char*>(b), *n), got_);
    }
    if (!got_.empty()) break;
    // ... or wait for the next line of the stream.
    const int64_t left_ms = (deadline_ns - wall.now_ns()) / 1'000'000;
    if (left_ms <= 0) {
      return Error::fault(link_->name() + ": no level reading within " + std::to_string(c_.timeout_ms) + " ms");
    }
    Result<size_t> n = link_->read(b, static_cast<int>(left_ms));
    if (!n) return n.error();
    parser_.feed(std::string_view(reinterpret_cast<const char*>(b), *n), got_);
  }
  LevelSample s = got_.back();
  s.t_s = clock_.now_s();
  return s;
}

}  // namespace ratebench::drivers
