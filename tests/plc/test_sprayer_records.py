"""Totals that survive a restart, and the flow log ring."""
from rig import Rig

CONV, SENSOR = 1, 2


def test_totals_accumulate_per_mode_and_side_and_survive_a_warm_restart():
    rig = Rig().ready(mode=CONV)
    rig.flow(720.0)                      # 0.2 l/s
    rig.run(10.0)
    conv = rig.get("tot_conv_left_l") + rig.get("tot_conv_right_l")
    assert abs(conv - 2.0) < 0.01
    assert abs(rig.get("tot_conv_left_l") - rig.get("tot_conv_right_l")) < 1e-6
    rig.plc.warm_restart()
    assert rig.get("tot_conv_left_l") + rig.get("tot_conv_right_l") == conv
    rig.ready(mode=SENSOR)
    rig.set("cmd_source", 1)
    rig.optical("left", 1.0)
    rig.height("left", 4.0)
    rig.flow(360.0)
    rig.run(10.0)
    assert abs(rig.get("tot_sensor_left_l") - 1.0) < 0.02   # only the left side sprays
    assert rig.get("tot_sensor_right_l") < 0.01
    assert rig.get("tot_conv_left_l") + rig.get("tot_conv_right_l") == conv


def read_log(rig: Rig, seq: int) -> tuple[int, dict]:
    rig.set("log_req_seq", seq)
    rig.scan(1)
    status = int(rig.get("log_win_status"))
    fields = {f: rig.get("log_win_" + f) for f in ("seq", "time_ms", "flow_lph", "pressure_bar", "valves", "mode")}
    return status, fields


def test_log_records_every_second_with_the_fields():
    rig = Rig().ready(mode=CONV)
    rig.flow(500.0)
    rig.run(5.0)
    head = int(rig.get("log_head_seq"))
    assert head in (5, 6)
    status, rec = read_log(rig, head)
    assert status == 1 and rec["seq"] == head
    assert abs(rec["flow_lph"] - 500.0) < 1.0 and abs(rec["pressure_bar"] - 3.0) < 0.01
    assert rec["valves"] == 0x801F | (0x1F << 8) and rec["mode"] == CONV
    status1, rec1 = read_log(rig, head - 1)
    assert status1 == 1 and rec["time_ms"] - rec1["time_ms"] == 1000


def test_log_ring_reports_a_gap_when_the_reader_falls_behind():
    rig = Rig().ready(mode=CONV)
    rig.run(80.5)                        # more records than the 64-record ring holds (mid-period)
    head, oldest = int(rig.get("log_head_seq")), int(rig.get("log_oldest_seq"))
    assert head - oldest + 1 == 64
    status, _ = read_log(rig, 3)         # a reader that stopped at record 2
    assert status == 2
    status, rec = read_log(rig, oldest)
    assert status == 1 and rec["seq"] == oldest
    status, _ = read_log(rig, head + 5)
    assert status == 3
