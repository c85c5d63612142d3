"""An independent Modbus TCP server (python3-pymodbus) serving ratebench's
documented rate-table register map (docs/modbus-register-map.md) with fixed
values, for testing the driver against a peer that is not ratebench's code.
Usage: pymodbus_table_server.py PORT_FILE DUMP_FILE
Writes the chosen port to PORT_FILE; on SIGTERM writes the holding
registers 0..139 to DUMP_FILE (one value a line) and exits."""
import signal
import socket
import struct
import sys
import threading

from pymodbus.datastore import ModbusSequentialDataBlock, ModbusServerContext, ModbusSlaveContext
from pymodbus.server import StartTcpServer


def words(f):
    hi, lo = struct.unpack(">HH", struct.pack(">f", f))
    return [hi, lo]


def text(s, n):
    s = s.encode().ljust(2 * n, b"\0")
    return [(s[2 * i] << 8) | s[2 * i + 1] for i in range(n)]


regs = [0] * 140
regs[0:2] = words(12.5)       # position, deg
regs[2:4] = words(0.0)        # rate
regs[5] = (1 << 0) | (1 << 3) # in position, homed
regs[100] = 1                 # axes
regs[110:126] = text("PYMODBUS-TABLE", 16)
regs[126:134] = text("PY0001", 8)
regs[134:138] = text("3.0", 4)

# pymodbus's sequential block is 1-based internally: address 0 is index 1.
block = ModbusSequentialDataBlock(1, regs)
context = ModbusServerContext(slaves={1: ModbusSlaveContext(hr=block)}, single=False)

sock = socket.socket()
sock.bind(("127.0.0.1", 0))
port = sock.getsockname()[1]
sock.close()


def dump(*_):
    values = block.getValues(1, 140)
    with open(sys.argv[2], "w") as f:
        f.write("\n".join(str(v) for v in values) + "\n")
    sys.stdout.flush()
    import os
    os._exit(0)


signal.signal(signal.SIGTERM, dump)
threading.Timer(0.5, lambda: open(sys.argv[1], "w").write(f"{port}\n")).start()
StartTcpServer(context=context, address=("127.0.0.1", port))
