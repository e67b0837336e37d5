(* FB_PressureGuard: injection is allowed only while the supply pressure is
   good. Seed 001: stop injection when the pressure goes below 1.5 bar.
   ok falls when the pressure stays below LOW_BAR for DEBOUNCE (a short dip
   from a valve opening is ignored) or at once on a transmitter fault; it
   rises again only after the pressure has stayed above HIGH_BAR for
   SETTLE. ok starts FALSE: good pressure must be seen first. *)
FUNCTION_BLOCK FB_PressureGuard
  VAR_INPUT
    pressure_bar : REAL;           (* supply pressure, bar *)
    sensor_fault : BOOL;           (* transmitter fault: pressure unknown *)
  END_VAR
  VAR_OUTPUT
    ok : BOOL;                     (* injection allowed *)
    low : BOOL;                    (* pressure below LOW_BAR right now *)
  END_VAR
  VAR CONSTANT
    LOW_BAR : REAL := 1.5;         (* seed 001 cutoff *)
    HIGH_BAR : REAL := 1.6;        (* hysteresis: resume above this *)
    DEBOUNCE : TIME := T#200ms;
    SETTLE : TIME := T#500ms;
  END_VAR
  VAR
    low_timer : TON;
    good_timer : TON;
  END_VAR

  (* instantaneous comparisons *)
  low := pressure_bar < LOW_BAR;
  (* time how long the pressure has been low, and how long it has been good *)
  low_timer(IN := low, PT := DEBOUNCE);
  good_timer(IN := pressure_bar > HIGH_BAR AND NOT sensor_fault, PT := SETTLE);
  (* a fault stops at once; a dip stops after the debounce; recovery waits for the settle *)
  IF sensor_fault OR low_timer.Q THEN
    ok := FALSE;
  ELSIF good_timer.Q THEN
    ok := TRUE;
  END_IF;
END_FUNCTION_BLOCK
