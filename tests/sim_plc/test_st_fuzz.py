"""A bounded fuzz run of the ST front end and compiler: mutated programs are refused with
diagnostics or run; nothing else (no traceback, no hang) may come out of them."""
from __future__ import annotations

import random
import time

from sim_plc.runtime import SoftPLC
from sim_plc.st import StError

SEED_PROGRAM = """FUNCTION_BLOCK FB_Guard
  VAR_INPUT bar : REAL; fault : BOOL; END_VAR
  VAR_OUTPUT ok : BOOL; END_VAR
  VAR low : TON; n : INT; END_VAR
  low(IN := bar < 1.5 OR fault, PT := T#200ms);
  IF low.Q THEN ok := FALSE; ELSIF bar > 1.6 THEN ok := TRUE; END_IF;
  FOR n := 1 TO 3 DO bar := bar * 0.5 + INT_TO_REAL(n); END_FOR;
END_FUNCTION_BLOCK
PROGRAM fuzz_main
  VAR p AT %MD0 : REAL; q AT %QX0.0 : BOOL; w AT %MW0 : WORD; END_VAR
  VAR g : FB_Guard; k : INT; END_VAR
  g(bar := p, fault := w > 16#00FF);
  q := g.ok AND NOT (w = 0);
  CASE k MOD 4 OF 0: w := SHL(w, 1); 1, 2: w := w OR 16#0001; ELSE w := 0; END_CASE;
  k := k + 1;
END_PROGRAM
CONFIGURATION Config0
  RESOURCE Res0 ON PLC
    TASK t(INTERVAL := T#10ms, PRIORITY := 0);
    PROGRAM instance0 WITH t : fuzz_main;
  END_RESOURCE
END_CONFIGURATION
"""
TOKENS = [" ", ";", ":=", "(", ")", "+", "-", "*", "/", " MOD ", " AND ", " NOT ", " IF ", " THEN ", " END_IF",
          " FOR ", " END_FOR", " VAR ", " END_VAR", "%MD7", "%IX0.1", "16#FFFF", "1.0E38", "T#5s", "'s'", "\n",
          "(*", "*)", "//", "#x", '"q"', "..", "[", "]", "ARRAY", "0", "-32768", "REAL#", "Q", "DT"]
HANG_S = 60.0          # one input this slow is a loop in the front end, whatever the machine's load
BUDGET = 300          # about 0.1 s each on an idle core: the seeded run stays short in CI


SWAPS = [("+", "-"), ("*", "/"), ("<", ">"), (" AND ", " OR "), ("1.5", "-1.0E30"), ("3 DO", "30000 DO"),
         ("0.5", "0.0"), ("T#200ms", "T#0ms"), ("16#00FF", "16#FFFF"), ("MOD 4", "MOD 0"), ("k + 1", "k * 2 + 1")]


def mutate(rng: random.Random, text: str) -> str:
    if rng.random() < 0.3:                       # keep the syntax, change the meaning: these run
        for _ in range(rng.randint(1, 3)):
            a, b = rng.choice(SWAPS)
            text = text.replace(a, b, 1) if rng.random() < 0.5 else text.replace(b, a, 1)
        return text
    for _ in range(rng.randint(1, 4)):
        i = rng.randrange(len(text))
        kind = rng.random()
        if kind < 0.35:
            text = text[:i] + text[i + rng.randint(1, 8):]                 # cut
        elif kind < 0.75:
            text = text[:i] + rng.choice(TOKENS) + text[i:]               # insert a token
        elif kind < 0.9:
            j = rng.randrange(len(text))
            text = text[:i] + text[j:j + rng.randint(1, 30)] + text[i:]   # duplicate a piece
        else:
            text = text[:i] + chr(rng.randint(0, 0x2FF)) + text[i + 1:]  # a stray character
    return text


def test_mutated_programs_are_refused_or_run():
    rng = random.Random(2026)
    refused = ran = faulted = 0
    slowest = 0.0
    for k in range(BUDGET):
        text = mutate(rng, SEED_PROGRAM)
        t0 = time.monotonic()
        try:
            plc = SoftPLC.from_source(text, f"fuzz{k}.st")
        except StError as exc:
            assert exc.errors and all("\n" not in d.message for d in exc.errors)
            refused += 1
        else:
            if "%MD0" in {v.address for v in plc.located()}:
                plc.set("%MD0", rng.choice([0.0, 1.4, 3.0, float("nan")]))
            plc.scan(20)
            faulted += plc.fault is not None
            ran += 1
        slowest = max(slowest, time.monotonic() - t0)
    assert refused + ran == BUDGET and refused > BUDGET // 3 and ran > BUDGET // 10
    # a hang guard, not a speed check (about 0.1 s each on an idle core; 10 s was seen at load 11)
    assert slowest < HANG_S, f"one input took {slowest:.1f} s: the checker or compiler hangs on it"
