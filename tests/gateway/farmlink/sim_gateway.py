"""A gateway process reduced to its farm link, for the kill test: stores one flow record every
PERIOD s into LOGBOOK (with the outbox) and publishes to URL, printing each seq once committed.

    python sim_gateway.py LOGBOOK URL SPRAYER FIRST_SEQ COUNT PERIOD_S
"""
import sys
import time

from gateway.farmlink.messages import Job
from gateway.farmlink.publisher import Publisher, PublisherSettings
from gateway.farmlink.recorder import FarmRecorder
from gateway.logbook import Logbook
from gateway.plc.exchange_map import load
from gateway.plc.flowlog import FlowRecord


def main(path: str, url: str, sprayer: str, first: int, count: int, period_s: float) -> None:
    farm = FarmRecorder(sprayer, load().alarm_bits, Job("B1", "copper"))
    book = Logbook(path, farm=farm)
    pub = Publisher(path, farm, url, settings=PublisherSettings(window=10, reconnect_min_s=1,
                                                               reconnect_max_s=1)).start()
    for seq in range(first, first + count):
        book.add([FlowRecord(seq, seq * 1000, 300.0, 5.0, 0.1 * seq, 0.2 * seq, 0x801F, 2, 0)], [])
        pub.notify()
        print(seq, flush=True)
        time.sleep(period_s)
    print("done", flush=True)
    while True:                     # keeps publishing until killed or stopped
        time.sleep(1)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5]), float(sys.argv[6]))
