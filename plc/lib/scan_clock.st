(* FB_ScanClock: the time since the previous scan and the time since
   start, measured with a free-running TON so the blocks need no constant
   for the task interval (the same code runs at a 1 ms or a 10 ms task).
   TIME_TO_REAL gives seconds here as MatIEC does; the S7-1200 generator
   rewrites it for TIA, whose TIME_TO_DINT counts milliseconds. *)
FUNCTION_BLOCK FB_ScanClock
  VAR_OUTPUT
    dt_s : REAL;                   (* time since the previous call, s *)
    uptime_ms : UDINT;             (* time since the first call, ms *)
  END_VAR
  VAR CONSTANT
    LAP : TIME := T#1h;            (* restart the TON before it saturates *)
    LAP_MS : UDINT := 3600000;
  END_VAR
  VAR
    timer : TON;
    prev_s : REAL;                 (* ET of the previous call, s *)
    now_s : REAL;
    laps : UDINT;                  (* completed laps *)
    started : BOOL;
  END_VAR

  (* the first call only starts the clock *)
  IF NOT started THEN
    timer(IN := TRUE, PT := LAP);
    started := TRUE;
    prev_s := 0.0;
    dt_s := 0.0;
    RETURN;
  END_IF;
  timer(IN := TRUE, PT := LAP);
  now_s := TIME_TO_REAL(timer.ET);
  dt_s := now_s - prev_s;
  prev_s := now_s;
  uptime_ms := laps * LAP_MS + REAL_TO_UDINT(now_s * 1000.0);
  (* at the end of a lap restart the TON; ET counts again from this scan *)
  IF timer.Q THEN
    timer(IN := FALSE);
    timer(IN := TRUE, PT := LAP);
    laps := laps + 1;
    prev_s := 0.0;
  END_IF;
END_FUNCTION_BLOCK
