// Runs the real Modbus table driver against any server that claims
// ratebench's register map and prints what it reads, for tests with
// independent peers (python3-pymodbus): table_probe PORT
// Prints identity and state, then commands a move to 45 deg at 10 deg/s.

#include <cstdio>
#include <cstdlib>

#include "ratebench/drivers/modbus_table.h"

int main(int argc, char** argv) {
  using namespace ratebench::drivers;
  if (argc != 2) return 2;
  ModbusTableConfig c;
  c.port = std::atoi(argv[1]);
  auto t = ModbusRateTable::connect(c);
  if (!t) {
    std::fprintf(stderr, "%s\n", t.error().message.c_str());
    return t.error().exit_code();
  }
  auto id = (*t)->identify();
  auto st = (*t)->state(0);
  if (!id || !st) return 3;
  std::printf("model=%s serial=%s firmware=%s axes=%d\n", id->model.c_str(), id->serial.c_str(), id->firmware.c_str(),
              (*t)->axes());
  std::printf("position=%.4f rate=%.4f homed=%d in_position=%d\n", st->position_deg, st->rate_degps, st->flags.homed,
              st->flags.in_position);
  if (!(*t)->move_absolute(0, 45.0, 10.0, 20.0)) return 3;
  std::printf("moved\n");
  return 0;
}
