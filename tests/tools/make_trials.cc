// Fills a store with simulated turn-ons of one IMU (see
// ratebench/testutil/sim_trials.h): make_trials DB SERIAL N [SECONDS [RATE_HZ [--align] [--rotation]]]

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "ratebench/core/units.h"
#include "ratebench/testutil/sim_trials.h"

int main(int argc, char** argv) {
  using namespace ratebench;
  if (argc < 4) {
    std::fprintf(stderr, "usage: make_trials DB SERIAL N [SECONDS [RATE_HZ [--align] [--rotation]]]\n");
    return 2;
  }
  testutil::SimTrialsOptions o;
  o.serial = argv[2];
  o.trials = std::atoi(argv[3]);
  if (argc > 4) o.seconds = std::atof(argv[4]);
  if (argc > 5) o.rate_hz = std::atof(argv[5]);
  for (int i = 6; i < argc; ++i) {
    if (std::strcmp(argv[i], "--align") == 0) {
      o.align = true;
    } else if (std::strcmp(argv[i], "--rotation") == 0) {
      o.rotation = true;
    } else {
      std::fprintf(stderr, "make_trials: unknown option %s\n", argv[i]);
      return 2;
    }
  }
  auto store = db::Store::open(argv[1]);
  if (!store) {
    std::fprintf(stderr, "%s\n", store.error().message.c_str());
    return 3;
  }
  auto biases = testutil::add_simulated_trials(*store, o);
  if (!biases) {
    std::fprintf(stderr, "%s\n", biases.error().message.c_str());
    return 3;
  }
  for (size_t k = 0; k < biases->size(); ++k) {
    const auto& b = (*biases)[k];
    std::printf("trial %zu: gyro turn-on bias %.4f %.4f %.4f deg/h\n", k + 1, units::radps_to_degph(b.x()),
                units::radps_to_degph(b.y()), units::radps_to_degph(b.z()));
  }
  return 0;
}
