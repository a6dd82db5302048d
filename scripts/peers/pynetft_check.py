"""pynetft (independent Net F/T client) reads `railmill emulate ft-sensor`.

Usage: pynetft_check.py HOST RDT_PORT HTTP_PORT N
Discovers the calibration over HTTP (netftapi2.xml), starts the RDT stream, reads N samples,
stops. Prints one JSON object with what it saw.
"""
import json
import sys

from pynetft import Client, Config
from pynetft.types import RecoveryPolicy

host, rdt_port, http_port, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
cfg = Config(sensor_host=host, rdt_port=rdt_port, http_port=http_port, recovery_policy=RecoveryPolicy.FAIL_STOP)
seqs, forces = [], []
with Client(cfg, queue_size=4096) as c:
    it = c.samples(timeout=2.0)
    for _ in range(n):
        s = next(it)
        seqs.append(s.rdt_sequence)
        forces.append(list(s.wrench))
    h = c.health()
cal = h.sensor_configuration.calibration
print(json.dumps({
    "samples": len(seqs),
    "first_seq": seqs[0], "last_seq": seqs[-1],
    "gaps": sum(1 for a, b in zip(seqs, seqs[1:]) if b != a + 1),
    "lost": h.lost_count, "malformed": h.malformed_count, "duplicates": h.duplicate_count,
    "queue_dropped": h.python_queue_dropped_count,
    "cpf": cal.counts_per_force_unit, "cpt": cal.counts_per_torque_unit,
    "force_unit": cal.force_unit.value, "torque_unit": cal.torque_unit.value,
    "source": h.sensor_configuration.source.value,
    "product": h.sensor_configuration.product_name,
    "last_wrench": forces[-1],
}))
