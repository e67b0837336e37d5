"""The gateway's PLC link over real Modbus TCP and S7 servers on 127.0.0.1,
in front of the sprayer program running in the soft PLC; the flow-log
reader and the SQLite logbook across a disconnection that overran the ring."""
import threading
import time

import pytest

from gateway.logbook import Logbook
from gateway.service import GatewayService
from gateway.plc.exchange_map import load
from gateway.plc.flowlog import FlowLogReader, FlowRecord, Gap
from gateway.plc.link import S7_READ_GAP, ModbusLink, PlcLinkError, S7Link, db_runs
from sim_plc.modbus_server import ModbusPlcServer
from sim_plc.program import sprayer_sources
from sim_plc.runtime import SoftPLC
from sim_plc.s7_server import S7PlcServer
from waiting import wait_for

SOURCES = sprayer_sources()


class Clock(threading.Thread):
    """Scans the soft PLC continuously, as its real-time mode does."""

    def __init__(self, plc):
        super().__init__(daemon=True)
        self.plc, self.stop_flag = plc, threading.Event()

    def run(self):
        while not self.stop_flag.is_set():
            self.plc.scan(1)
            time.sleep(0.0005)


@pytest.fixture
def plc():
    p = SoftPLC.from_files(SOURCES)
    clock = Clock(p)
    clock.start()
    yield p
    clock.stop_flag.set()
    clock.join()


@pytest.fixture
def modbus(plc):
    with ModbusPlcServer(plc, port=0) as server:
        link = ModbusLink(port=server.port)
        yield link
        link.close()




def test_commands_reach_the_program_and_status_comes_back(plc, modbus):
    modbus.write({"cmd_mode": 1, "cmd_speed_mps": 1.5, "cfg_valve_open_s": 0.25})
    assert wait_for(lambda: modbus.read(["st_mode"])["st_mode"] == 1)
    back = modbus.read(["cmd_speed_mps", "cfg_valve_open_s", "st_version", "st_alarms", "do_main_valve"])
    assert back["cmd_speed_mps"] == 1.5 and back["cfg_valve_open_s"] == 0.25
    assert back["st_version"] == 0x0100
    # no pressure, no main switch: nothing sprays, and the alarm word says why
    assert back["do_main_valve"] is False
    names = modbus.exchange.alarm_names(back["st_alarms"])
    assert "ALM_PRESSURE_SENSOR" in names and "ALM_ESTOP" in names


def test_the_gateway_may_not_write_what_the_plc_owns(modbus):
    with pytest.raises(PlcLinkError, match="st_status .* written by the plc"):
        modbus.write({"st_status": 0})
    with pytest.raises(ValueError, match="cmd_mode .* out of range"):
        modbus.write({"cmd_mode": 70000})
    with pytest.raises(KeyError, match="not in the PLC exchange map"):
        modbus.read(["no_such_variable"])


def test_unreachable_plc_is_a_clear_error():
    with pytest.raises(PlcLinkError, match="cannot connect to the PLC at 127.0.0.1:1"):
        ModbusLink(port=1, timeout=0.2)


def test_flow_log_survives_a_disconnection_that_overran_the_ring(plc, modbus, tmp_path):
    book = Logbook(tmp_path / "logbook.sqlite")
    reader = FlowLogReader(modbus, last_seq=book.last_seq())
    with plc.lock:
        plc.advance(5.5)
    records, gaps = reader.poll()
    book.add(records, gaps)
    # the clock thread keeps scanning meanwhile: a sixth record may arrive while we read
    first = [r.seq for r in records]
    assert first[:5] == [1, 2, 3, 4, 5] and first == list(range(1, len(first) + 1)) and gaps == []
    assert all(b.time_ms - a.time_ms == 1000 for a, b in zip(records, records[1:]))
    # the gateway is away for 100 s: the 64-record ring overruns
    with plc.lock:
        plc.advance(100.0)
    records, gaps = reader.poll()
    book.add(records, gaps)
    assert len(gaps) == 1 and gaps[0].first_missing == first[-1] + 1
    assert records[0].seq == gaps[0].last_missing + 1 and len(records) >= 64
    assert [r.seq for r in records] == list(range(records[0].seq, records[-1].seq + 1))
    # a restarted reader carries on from the logbook without duplicates
    reader2 = FlowLogReader(modbus, last_seq=book.last_seq())
    more, gaps2 = reader2.poll()
    book.add(more, gaps2)
    assert gaps2 == [] and all(r.seq > records[-1].seq for r in more)
    stored = [r.seq for r in book.records()]
    assert stored == sorted(set(stored)) and book.gaps() == gaps
    book.close()


def test_s7_link_reaches_the_same_exchange_map(plc):
    with S7PlcServer(plc, port=0) as server:
        link = S7Link(port=server.port)
        link.write({"cmd_mode": 2, "cfg_sensor_ahead_m": 1.25})
        assert wait_for(lambda: link.read(["st_mode"])["st_mode"] == 2)
        assert link.read(["cfg_sensor_ahead_m"])["cfg_sensor_ahead_m"] == 1.25
        with pytest.raises(PlcLinkError, match="ai_pressure .* S7 reaches only"):
            link.read(["ai_pressure"])
        # the process image, as an S7-1200 and OpenPLC's S7 server serve it
        plc.set("%IX0.1", True)
        assert wait_for(lambda: link.read(["di_estop_ok"])["di_estop_ok"] is True)
        outputs = ["do_main_valve", "do_alarm", "do_sec_right_3"]      # %Q2.0, %Q2.3, %Q1.2: idle, steady
        assert link.read(outputs) == {n: bool(plc.get(f"instance0.{n}")) for n in outputs}
        assert link.read(["do_alarm"])["do_alarm"] is True                 # lit: no pressure, mode OFF
        link.close()


def test_the_gateway_service_runs_over_s7(plc, tmp_path):
    """The HMI's service over the S7 link: status, a command, the build-id check."""
    with S7PlcServer(plc, port=0) as server:
        service = GatewayService(lambda: S7Link(port=server.port), tmp_path / "book.sqlite").start()
        try:
            assert wait_for(lambda: service.status()["link"] == "up")
            service.command({"mode": "conventional"})
            assert wait_for(lambda: service.status()["mode"] == "conventional")
        finally:
            service.stop()


AREAS = [f"lidar_area_{side}_{k}" for side in ("left", "right") for k in range(1, 6)]


def test_s7_writes_one_request_per_run_of_adjacent_slots():
    m = load()
    # what the LiDAR feed writes with every scan: masks and heartbeat in DB1002, speed and cross-sections in DB1004
    slots = [(*S7Link._where(m[n]), m[n]) for n in ["gw_heartbeat", "lidar_mask_left", "lidar_mask_right",
                                                     "cmd_speed_mps", *AREAS]]
    runs = [(r.db, r.start, r.end, [e.name for e in r.entries]) for r in db_runs(slots, 0)]
    assert runs == [(1002, 6, 12, ["gw_heartbeat", "lidar_mask_left", "lidar_mask_right"]),
                    (1004, 0, 4, ["cmd_speed_mps"]), (1004, 24, 64, AREAS)]
    # a read may span a few unused bytes; a write never does
    far = [(*S7Link._where(m[n]), m[n]) for n in ["cmd_mode", "lidar_mask_right"]]      # DBW0, DBW10
    assert len(db_runs(far, 0)) == 2 and len(db_runs(far, S7_READ_GAP)) == 1


def test_s7_lidar_cross_sections_land_in_one_plc_cycle(plc):
    """Ten cross-sections written together are seen together by every scan, never half old and half new."""
    seen = []
    with S7PlcServer(plc, port=0) as server:
        link = S7Link(port=server.port)
        stop = threading.Event()

        def watch():                          # what each scan used, taken under the scan's lock
            while not stop.is_set():
                with plc.lock:
                    seen.append(tuple(plc.get(f"instance0.{n}") for n in AREAS))
                time.sleep(0.0003)
        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        try:
            for k in range(1, 81):
                link.write({n: float(k) for n in AREAS})
                time.sleep(0.001 * (k % 4))
            assert wait_for(lambda: link.read(AREAS)[AREAS[-1]] == 80.0)
            back = link.read(["cmd_mode", *AREAS, "st_version"])      # one request across the gaps
            assert back["st_version"] == 0x0100 and set(back[n] for n in AREAS) == {80.0}
        finally:
            stop.set()
            watcher.join()
            link.close()
    updates = {s for s in seen if len(set(s)) == 1}
    mixed = [s for s in seen if len(set(s)) > 1]
    assert not mixed, mixed[:3]
    assert len(updates) > 20                  # the watcher saw many of the updates go by


def test_map_file_names_every_variable_the_link_uses():
    m = load()
    for name in ("cmd_mode", "gw_heartbeat", "lidar_mask_left", "lidar_area_right_5", "log_req_seq", "tot_sensor_left_l"):
        assert m[name].writer in ("gateway", "plc")


def test_a_gap_that_grows_while_the_reader_catches_up_is_one_gap(tmp_path):
    plc = SoftPLC.from_files(SOURCES)                 # no clock thread: the test scans
    with ModbusPlcServer(plc, port=0) as server:
        link = ModbusLink(port=server.port)
        reader = FlowLogReader(link)
        plc.advance(80.5)                            # 80 records, 64 held: 1-16 are gone
        records, gaps = reader.step()                # sees the gap, asks for the oldest (17)
        assert gaps == [Gap(1, 16)] and reader.pending == 17
        plc.advance(1.0)                             # record 81 pushes 17 out before the answer
        records, gaps = reader.step()
        assert records == [] and gaps == [Gap(1, 17)]
        book = Logbook(tmp_path / "book.sqlite")
        book.add([], [Gap(1, 16)])
        book.add([], gaps)
        assert book.gaps() == [Gap(1, 17)]
        plc.scan(1)
        records, _ = reader.step()
        assert [r.seq for r in records] == [18]
        link.close()


@pytest.mark.parametrize("away_s, restarts", [(10.0, False), (30.0, True)])
def test_a_resumed_reader_tells_a_plc_restart_from_a_long_absence(tmp_path, away_s, restarts):
    plc = SoftPLC.from_files(SOURCES)
    wall = {"t": 0.0}                                 # the gateway's clock, in step with the PLC's
    with ModbusPlcServer(plc, port=0) as server:
        link = ModbusLink(port=server.port)
        book = Logbook(tmp_path / "book.sqlite")
        reader = FlowLogReader(link, clock=lambda: wall["t"])

        def catch_up(r):
            for _ in range(200):
                recs, gaps = r.step()
                book.add(recs, gaps, received_at=wall["t"])
                plc.scan(1)
                if r.caught_up():
                    return
        plc.advance(20.5)
        wall["t"] = 20.5
        catch_up(reader)
        assert book.last_seq() == 20
        # the gateway goes away; the PLC either keeps running or restarts at once
        if restarts:
            plc.cold_restart()
        plc.advance(away_s)
        wall["t"] += away_s
        resumed = FlowLogReader(link, resume=book.resume_point(), on_restart=book.new_run, clock=lambda: wall["t"])
        catch_up(resumed)
        assert resumed.restarts == int(restarts)
        if restarts:                                  # run 2 holds the new numbering from 1
            assert book.plc_run == 2 and [r.seq for r in book.records()][:3] == [1, 2, 3]
        else:
            assert book.plc_run == 1 and [r.seq for r in book.records()] == list(range(1, 31))
        link.close()


def test_a_plc_with_fewer_records_than_the_logbook_restarted(tmp_path):
    plc = SoftPLC.from_files(SOURCES)
    with ModbusPlcServer(plc, port=0) as server:
        link = ModbusLink(port=server.port)
        book = Logbook(tmp_path / "book.sqlite")
        book.add([FlowRecord(s, 1000 * s, 0.0, 0.0, 0.0, 0.0, 0, 1, 0) for s in range(1, 11)], [], received_at=0.0)
        plc.advance(3.5)                              # a fresh PLC: records 1-3
        reader = FlowLogReader(link, resume=book.resume_point(), on_restart=book.new_run, clock=lambda: 3.5)
        reader.step()
        assert reader.restarts == 1 and book.plc_run == 2
        link.close()
