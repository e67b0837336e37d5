"""The outbox in the gateway's SQLite logbook: written with what it reports, in one transaction;
ids strictly increasing over every kind; sent only when marked; pruned after its time."""
from __future__ import annotations

import json
import sqlite3

import pytest

from gateway.farmlink.messages import Job
from gateway.farmlink.outbox import Outbox
from gateway.farmlink.recorder import FarmRecorder, last_job, parse_job
from gateway.farmlink.schemas import problems
from gateway.logbook import Logbook
from gateway.plc.exchange_map import load
from gateway.plc.flowlog import FlowRecord

BITS = load().alarm_bits


def rec(seq, alarms=0):
    return FlowRecord(seq, seq * 1000, 300.0, 5.0, 0.1 * seq, 0.2 * seq, 0x801F, 2, alarms)


def payloads(book):
    rows = book.db.execute("SELECT id, topic, payload, sent_at FROM farm_outbox ORDER BY id").fetchall()
    return [(i, t, json.loads(p), s) for i, t, p, s in rows]


@pytest.fixture
def book(tmp_path):
    b = Logbook(tmp_path / "logbook.sqlite", farm=FarmRecorder("sp-1", BITS, Job("B1", "copper")))
    yield b
    b.close()


def test_every_stored_flow_record_is_in_the_outbox_once_valid_and_in_order(book):
    book.add([rec(1), rec(2)], [], received_at=100.0)
    book.add([rec(2), rec(3)], [], received_at=101.0)      # 2 again: the logbook ignores it, so does the outbox
    msgs = payloads(book)
    assert [(d["seq"], d["at"]) for _, _, d, _ in msgs] == [(1, 100.0), (2, 100.0), (3, 101.0)]
    assert [i for i, *_ in msgs] == [d["id"] for _, _, d, _ in msgs] == sorted({i for i, *_ in msgs})
    for _, topic, doc, sent in msgs:
        assert topic == "orchard/v1/sp-1/flow" and sent is None
        assert problems("flow", doc) == [] and doc["epoch"] == book.outbox.epoch
        assert (doc["block"], doc["product"], doc["plc_run"]) == ("B1", "copper", 1)


def test_a_failed_outbox_write_takes_its_flow_record_back_with_it(book):
    book.add([rec(1)], [])
    # the outbox refuses its second row (as a full disk would), after the flow records went in
    book.db.execute("CREATE TRIGGER full BEFORE INSERT ON farm_outbox WHEN (SELECT COUNT(*) FROM farm_outbox) >= 2 "
                    "BEGIN SELECT RAISE(ABORT, 'database or disk is full'); END")
    with pytest.raises(sqlite3.IntegrityError, match="full"):
        book.add([rec(2), rec(3)], [])
    assert [r.seq for r in book.records()] == [1]
    assert [d["seq"] for _, _, d, _ in payloads(book)] == [1]
    book.db.execute("DROP TRIGGER full")
    book.add([rec(2), rec(3)], [])                           # asked again (the service re-reads them): stored once
    assert [r.seq for r in book.records()] == [1, 2, 3]
    assert [d["seq"] for _, _, d, _ in payloads(book)] == [1, 2, 3]


def test_alarm_changes_follow_their_flow_record_and_carry_the_run(book):
    low, estop = BITS["ALM_PRESSURE_LOW"], BITS["ALM_ESTOP"]
    book.add([rec(1, 0), rec(2, low), rec(3, low | estop)], [])
    book.add([rec(4, estop)], [])
    book.new_run()                                           # the PLC restarted; its alarm word did not change
    book.add([rec(1, estop)], [])
    kinds = [(d["schema"], d.get("seq"), d.get("name"), d.get("raised")) for _, _, d, _ in payloads(book)]
    assert kinds == [("orchard.flow/1", 1, None, None), ("orchard.flow/1", 2, None, None),
                     ("orchard.alarm/1", None, "ALM_PRESSURE_LOW", True), ("orchard.flow/1", 3, None, None),
                     ("orchard.alarm/1", None, "ALM_ESTOP", True), ("orchard.flow/1", 4, None, None),
                     ("orchard.alarm/1", None, "ALM_PRESSURE_LOW", False), ("orchard.flow/1", 1, None, None)]
    alarms = [d for _, t, d, _ in payloads(book) if t.endswith("/alarm")]
    assert all(problems("alarm", d) == [] for d in alarms)
    assert alarms[0]["text"] == "Pressure too low: spraying stopped" and alarms[0]["plc_run"] == 1


def test_commands_go_out_with_who_gave_them_and_ids_increase_over_all_kinds(book):
    book.add([rec(1)], [])
    book.add_command("command", {"mode": "sensor"}, True, user="otto", role="operator", client="10.0.0.5")
    book.add_command("login", {"name": "eve"}, False, "401: wrong password", user=None, client="10.0.0.9")
    book.add([rec(2)], [])
    msgs = payloads(book)
    assert [t.rsplit("/", 1)[1] for _, t, _, _ in msgs] == ["flow", "command", "command", "flow"]
    ids = [d["id"] for _, _, d, _ in msgs]
    assert ids == sorted(ids) and len(set(ids)) == 4
    cmd = msgs[1][2]
    assert problems("command", cmd) == []
    assert (cmd["user"], cmd["role"], cmd["client"], cmd["detail"], cmd["accepted"]) == \
        ("otto", "operator", "10.0.0.5", {"mode": "sensor"}, True)
    assert cmd["command_id"] == book.commands()[0].id
    assert msgs[2][2]["reason"] == "401: wrong password" and msgs[2][2]["user"] is None


def test_the_epoch_is_made_once_with_the_file_and_ids_never_restart(tmp_path):
    path = tmp_path / "logbook.sqlite"
    farm = FarmRecorder("sp-1", BITS)
    b = Logbook(path, farm=farm)
    epoch = b.outbox.epoch
    assert len(epoch) == 32 and int(epoch, 16) >= 0
    b.add([rec(1), rec(2)], [])
    ids = [i for i, *_ in payloads(b)]
    b.outbox.mark_sent(ids, at=1000.0)
    assert b.outbox.prune(sent_before=2000.0) == 2 and b.outbox.backlog() == 0
    b.close()
    b = Logbook(path, farm=farm)                             # reopened, everything pruned: ids go on
    assert b.outbox.epoch == epoch
    b.add([rec(3)], [])
    assert payloads(b)[0][0] > max(ids)
    b.close()
    other = Logbook(tmp_path / "other.sqlite", farm=farm)
    assert other.outbox.epoch != epoch                       # another file, another epoch
    other.close()


def test_unsent_in_order_marked_only_when_told_pruned_only_when_sent_and_old(book):
    book.add([rec(s) for s in range(1, 8)], [])
    ob = book.outbox
    first = ob.unsent(0, 3)
    assert [json.loads(r.payload)["seq"] for r in first] == [1, 2, 3]
    assert [json.loads(r.payload)["seq"] for r in ob.unsent(first[-1].id, 100)] == [4, 5, 6, 7]
    ob.mark_sent([first[0].id, first[2].id], at=50.0)
    assert ob.backlog() == 5 and ob.last_ack_at() == 50.0
    assert [json.loads(r.payload)["seq"] for r in ob.unsent(0, 100)] == [2, 4, 5, 6, 7]
    ob.mark_sent([first[0].id], at=99.0)                     # a second PUBACK does not move sent_at
    assert ob.prune(sent_before=40.0) == 0                   # kept for its time
    assert ob.prune(sent_before=60.0) == 2
    assert ob.backlog() == 5 and len(ob.unsent(0, 100)) == 5  # unsent rows are never pruned


def test_without_a_farm_link_the_logbook_has_no_outbox(tmp_path):
    b = Logbook(tmp_path / "plain.sqlite")
    b.add([rec(1)], [])
    b.add_command("command", {}, True)
    assert b.outbox is None
    assert b.db.execute("SELECT name FROM sqlite_master WHERE name = 'farm_outbox'").fetchone() is None
    b.close()


def test_an_outbox_is_not_opened_inside_a_transaction(tmp_path):
    db = sqlite3.connect(str(tmp_path / "x.sqlite"))
    db.execute("CREATE TABLE t (a)")
    db.execute("INSERT INTO t VALUES (1)")
    with pytest.raises(RuntimeError, match="outside a transaction"):
        Outbox(db)


def test_the_job_is_the_last_accepted_job_command_and_is_checked(book):
    assert last_job(book.db) is None
    book.add_command("job", {"block": "B2", "product": "sulfur"}, True, user="otto")
    book.add_command("job", {"block": "B3", "product": None}, False, "refused", user="vera")
    assert last_job(book.db) == Job("B2", "sulfur")
    assert parse_job({"block": " B4 ", "product": None}) == Job("B4", None)
    assert parse_job({}) == Job(None, None)
    for bad, where in (([], "JSON object"), ({"blok": "x"}, "unknown field"), ({"block": ""}, "job.block"),
                       ({"product": 3}, "job.product"), ({"block": "x" * 200}, "job.block")):
        with pytest.raises(ValueError, match=where):
            parse_job(bad)
