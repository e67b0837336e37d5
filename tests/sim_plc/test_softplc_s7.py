"""S7 round trip: a snap7 client reads and writes %MW (DB1002) and %MD (DB1004) of the soft PLC."""
import struct

from snap7.client import Client

from sim_plc.runtime import SoftPLC
from sim_plc.s7_server import S7PlcServer
from waiting import wait_for




def test_s7_round_trip_db1002_db1004():
    plc = SoftPLC.from_source("""
PROGRAM Main
  VAR sp AT %MW2 : INT; rate AT %MD3 : REAL; out AT %MW5 : INT; twice AT %MD4 : REAL; END_VAR
  out := sp + 1;
  twice := rate * 2.0;
END_PROGRAM
""", "s7.st")
    with S7PlcServer(plc, port=0) as srv:
        c = Client()
        c.connect("127.0.0.1", 0, 1, tcp_port=srv.port)
        try:
            c.db_write(1002, 4, bytearray(struct.pack(">h", -300)))
            c.db_write(1004, 12, bytearray(struct.pack(">f", 1.5)))
            assert wait_for(lambda: plc.get("instance0.sp") == -300 and plc.get("%MD3") == 1.5)
            plc.scan()
            srv.sync()
            assert struct.unpack(">h", c.db_read(1002, 10, 2))[0] == -299
            assert struct.unpack(">f", c.db_read(1004, 16, 4))[0] == 3.0
            plc.set("instance0.sp", 7)        # the program's value is what the client reads back
            srv.sync()
            assert struct.unpack(">h", c.db_read(1002, 4, 2))[0] == 7
        finally:
            c.disconnect()
