"""rsipi's EchoServer (an independent KUKA RSI controller emulator: it owns the IPOC clock,
validates every <Sen> answer, counts late/invalid packets and breaks off past its budget)
drives railmill's RSI driver.

Usage: rsipi_drive.py RSI_ETHERNET_CONFIG CYCLES
EchoServer binds 0.0.0.0:50000, hard-coded; the socket module it uses is shimmed so it binds
127.0.0.1 on a free port instead (loopback only, no fixed port). Runs CYCLES IPOC cycles,
stops, prints one JSON object.
"""
import json
import socket as _socket
import sys
import time
import types

import RSIPI.rsi_echo_server as es


class LoopbackSocket(_socket.socket):
    def bind(self, address):
        if address == ("0.0.0.0", 50000):
            address = ("127.0.0.1", 0)
        super().bind(address)


shim = types.ModuleType("socket")
shim.__dict__.update(_socket.__dict__)
shim.socket = LoopbackSocket
es.socket = shim

config, cycles = sys.argv[1], int(sys.argv[2])
server = es.EchoServer(config, delay_ms=4, mode="absolute", timeout_packets=100)
print(json.dumps({"bound": server.udp_socket.getsockname()[1]}), flush=True)
server.start()
deadline = time.monotonic() + cycles * 0.02 + 10
while server.running and (server.ipoc_value - server.first_ipoc) // server.ipoc_increment < cycles:
    if time.monotonic() > deadline:
        break
    time.sleep(0.02)
broke_off = not server.running
done = (server.ipoc_value - server.first_ipoc) // server.ipoc_increment
server.stop()
print(json.dumps({
    "cycles": done,
    "faulty_packets": server.faulty_packets,
    "broke_off": broke_off,
    "aipos": server.state.get("AIPos"),
    "eipos": server.state.get("EIPos"),
}), flush=True)
