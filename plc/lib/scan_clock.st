(* FB_ScanClock: the time since the previous scan and the time since
   start, measured with a free-running TON so the blocks need no constant
   for the task interval (the same code runs at a 1 ms or a 10 ms task).
   TIME_TO_REAL gives seconds here as MatIEC does; the S7-1200 generator
   rewrites it for TIA, whose TIME_TO_DINT counts milliseconds.
   ET and Q are taken once, as outputs of the call: an S7-1200 updates an
   IEC timer each time its ET or Q is read, so reading them again later in
   the scan would lose the ticks between the reads. *)
FUNCTION_BLOCK FB_ScanClock
  VAR_OUTPUT
    dt_s : REAL;                   (* time since the previous call, s *)
    uptime_ms : UDINT;             (* time since the first call, ms *)
  END_VAR
  VAR CONSTANT
    LAP : TIME := T#10s;           (* restart the TON often: keeps ET small and exact as REAL *)
    LAP_MS : UDINT := 10000;
  END_VAR
  VAR
    lap_timer : TON;
    et : TIME;                     (* ET of this call *)
    lap_done : BOOL;               (* Q of this call: the lap is complete *)
    prev_et : TIME;                (* ET of the previous call *)
    laps : UDINT;                  (* completed laps *)
    started : BOOL;
  END_VAR

  (* the first call only starts the clock *)
  IF NOT started THEN
    lap_timer(IN := TRUE, PT := LAP);
    started := TRUE;
    prev_et := T#0ms;
    dt_s := 0.0;
    RETURN;
  END_IF;
  lap_timer(IN := TRUE, PT := LAP, Q => lap_done, ET => et);
  (* subtract as TIME (exact), convert only the small difference *)
  dt_s := TIME_TO_REAL(et - prev_et);
  prev_et := et;
  uptime_ms := laps * LAP_MS + REAL_TO_UDINT(TIME_TO_REAL(et) * 1000.0);
  (* at the end of a lap restart the TON; ET counts again from this scan *)
  IF lap_done THEN
    lap_timer(IN := FALSE, PT := LAP);
    lap_timer(IN := TRUE, PT := LAP);
    laps := laps + 1;
    prev_et := T#0ms;
  END_IF;
END_FUNCTION_BLOCK
