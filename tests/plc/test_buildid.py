"""The build id: a hash of the ST sources in which the BUILD_ID literal counts as 0, stamped
into the wrapper by `sprayer plc build` and carried by the exchange map."""
from __future__ import annotations

import json

import pytest

from sprayer.plcbuild import SOURCES, buildid
from sprayer.plcbuild.build import GATEWAY_MAP, load_sources
from sprayer.plcbuild.exchange_map import current_build_id


def _sources():
    return [(str(p), p.read_text(encoding="utf-8")) for p in SOURCES]


def test_the_sources_carry_their_own_id_and_the_map_has_it():
    src = _sources()
    assert buildid.declared(src) == buildid.build_id(src)
    assert json.loads(GATEWAY_MAP.read_text())["build_id"] == buildid.build_id(src)


def test_the_id_ignores_its_own_literal_and_the_checkout_but_not_a_change_of_the_st():
    src = _sources()
    base = buildid.build_id(src)
    relit = [(p, buildid.LITERAL.sub(r"\g<1>16#DEADBEEF", t)) for p, t in src]
    assert buildid.build_id(relit) == base
    moved = [(f"/elsewhere/{p.rsplit('/', 1)[-1]}", t) for p, t in src]
    assert buildid.build_id(moved) == base
    edited = src[:-1] + [(src[-1][0], src[-1][1].replace("16#0100", "16#0101", 1))]
    assert buildid.build_id(edited) != base


def test_stamp_writes_the_id_and_a_stale_literal_is_refused(tmp_path):
    copies = []
    for p in SOURCES:
        q = tmp_path / p.name
        q.write_text(p.read_text(encoding="utf-8").replace("16#0100", "16#0102"), encoding="utf-8")
        copies.append(q)
    with pytest.raises(ValueError, match="run `sprayer plc build`"):
        current_build_id(load_sources(copies))
    assert buildid.stamp(copies) == copies[-1]
    assert buildid.stamp(copies) is None                       # stamped once, current after
    assert current_build_id(load_sources(copies)) == buildid.build_id([(str(q), q.read_text()) for q in copies])
