"""NetFT (independent Net F/T client, raw counts, no calibration support) reads
`railmill emulate ft-sensor`.

Usage: netft_check.py HOST RDT_PORT N
NetFT hard-codes port 49152 in its constructor; the test emulator runs on a free port, so the
library's own UDP socket is re-pointed at it (a UDP connect() may be repeated). Then: a
counted request of N samples (all N must arrive), endless streaming for N samples, stop.
"""
import json
import socket
import sys

from NetFT import Sensor

host, port, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
s = Sensor(host)
s.sock.connect((host, port))
s.sock.settimeout(2.0)
counted = []
s.getMeasurements(n)           # RDT start with sample count N
for _ in range(n):
    counted.append(s.receive())
extra = 0
s.sock.settimeout(0.2)
try:
    s.receive()                # nothing more may come after a counted request
    extra = 1
except socket.timeout:
    pass
s.sock.settimeout(2.0)
s.startStreaming(handler=False)  # endless
streamed = [s.receive() for _ in range(n)]
s.stopStreaming()                # RDT stop
print(json.dumps({"counted": len(counted), "extra_after_count": extra, "streamed": len(streamed),
                  "last_counts": streamed[-1]}))
