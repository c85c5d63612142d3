// Test helper for the kill -9 test: records a deterministic IMU stream into a
// store in real time (one chunk per simulated second, 50 simulated seconds
// per wall second) and prints "committed N" after each commit, until killed.
//   store_writer DB RATE_HZ

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <thread>

#include "ratebench/db/store.h"

int main(int argc, char** argv) {
  using namespace ratebench;
  if (argc != 3) return 2;
  const double rate = std::atof(argv[2]);
  Result<db::Store> store = db::Store::open(argv[1]);
  if (!store) {
    std::fprintf(stderr, "%s\n", store.error().message.c_str());
    return 3;
  }
  const int64_t imu = *store->imu("SN-KILL");
  db::RunInfo run;
  run.procedure_name = "kill-test";
  run.imu_id = imu;
  const int64_t run_id = *store->begin_run(run);
  db::TrialInfo trial;
  trial.run_id = run_id;
  trial.imu_id = imu;
  trial.seq = 1;
  trial.source = "live";
  const int64_t trial_id = *store->begin_trial(trial);
  using log::Column;
  auto w = store->open_stream(trial_id, "imu",
                              {Column::t, Column::gx, Column::gy, Column::gz, Column::ax, Column::ay, Column::az}, rate,
                              1.0, 1);
  std::printf("run %lld trial %lld\n", static_cast<long long>(run_id), static_cast<long long>(trial_id));
  std::fflush(stdout);
  log::LogData block;
  int64_t i = 0, reported = 0;
  for (;;) {
    block.clear();
    for (int k = 0; k < 10; ++k, ++i) {
      const double t = static_cast<double>(i + 1) / rate;
      block[Column::t].push_back(t);
      for (auto c : {Column::gx, Column::gy, Column::gz, Column::ax, Column::ay, Column::az}) {
        block[c].push_back(static_cast<double>(i) * 1e-3 + static_cast<double>(static_cast<int>(c)));
      }
    }
    if (Status s = w->append(block); !s) {
      std::fprintf(stderr, "%s\n", s.error().message.c_str());
      return 3;
    }
    if (w->committed_rows() != reported) {
      reported = w->committed_rows();
      std::printf("committed %lld\n", static_cast<long long>(reported));
      std::fflush(stdout);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
}
