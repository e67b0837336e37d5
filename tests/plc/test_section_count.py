"""The boom's section count is FB_Side's NUM_SECTIONS; the places that must restate it
(T_SectionRates' literal bound, FB_LookAhead's guard on that bound, the wrapper's located
points per section) are held to it here, so a change of one that misses another fails."""
from __future__ import annotations

import re

from rig import SECTIONS
from sim_plc.program import sprayer_sources
from sim_plc.st import ast as A
from sim_plc.st import parse_files

FILES = parse_files(sprayer_sources())


def pou(name: str) -> A.Pou:
    return next(p for f in FILES for p in f.pous if p.name.upper() == name.upper())


def decl(p: A.Pou, name: str) -> A.VarDecl:
    return next(d for b in p.blocks for d in b.decls if d.name.upper() == name.upper())


def int_init(d: A.VarDecl) -> int:
    assert isinstance(d.init, A.Literal) and d.init.kind == "int", f"{d.name} is not an integer literal"
    return int(d.init.value)


def test_every_statement_of_the_section_count_agrees_with_fb_sides():
    n = int_init(decl(pou("FB_Side"), "NUM_SECTIONS"))
    rates = next(t for f in FILES for t in f.types if t.name == "T_SectionRates").type
    assert isinstance(rates, A.ArrayTypeRef)
    (lo, hi), = rates.ranges
    assert (lo.value, hi.value) == (1, n)
    look = pou("FB_LookAhead")
    assert int_init(decl(look, "RATE_SECTIONS")) == n
    assert int_init(decl(look, "n_sections")) == n
    assert int_init(decl(pou("FB_PwmBank"), "BANK_SECTIONS")) == n
    wrapper = pou("sprayer_main")
    names = [d.name for b in wrapper.blocks for d in b.decls if d.address]
    for stem in ("do_sec_left", "do_sec_right", "lidar_area_left", "lidar_area_right", "do_pwm_left", "do_pwm_right"):
        found = sorted(int(m[1]) for x in names if (m := re.fullmatch(rf"{stem}_(\d+)", x)))
        assert found == list(range(1, n + 1)), stem
    assert SECTIONS == n                              # the tests' rig


def test_fb_sprayer_states_no_section_count_of_its_own():
    names = {d.name.upper() for b in pou("FB_Sprayer").blocks if b.constant for d in b.decls}
    assert not names & {"NUM_SECTIONS", "ALL_SECTIONS", "RATE_SECTIONS"}
