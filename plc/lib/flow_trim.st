(* FB_FlowTrim: the flowmeter's correction of the nozzles' capacity. The
   dose law turns a wanted flow into PWM duty with the capacity the nozzle
   chart gives at the measured pressure; worn nozzles, a clogged filter or a
   wrong chart make the real flow differ. This block compares the flowmeter
   with the flow the open sections should give (the target, passed through
   the meter's own lag), both averaged over AVG_TAU_S so that every second
   of spraying weighs the same (a relative error taken scan by scan would
   weigh the low flows at a canopy's edge most), and slowly moves one shared
   factor on the capacity:
   more flow than targeted means the nozzles give more per unit of duty, so
   the factor rises and the duties fall. A PI, bounded to FACTOR_MIN ..
   FACTOR_MAX, whose integral stops at the bounds (anti-windup) and holds
   while the reading cannot be trusted (run FALSE: flowmeter fault, nothing
   open, a target too small to compare, or the meter near its full scale). *)
FUNCTION_BLOCK FB_FlowTrim
  VAR_INPUT
    target_lph : REAL;             (* flow the open sections should give now, l/h *)
    measured_lph : REAL;           (* flowmeter, l/h *)
    run : BOOL;                    (* the comparison is valid this scan *)
    dt_s : REAL;                   (* scan time, s *)
  END_VAR
  VAR_OUTPUT
    factor : REAL := 1.0;          (* real / charted capacity of the nozzles *)
    at_limit : BOOL;               (* the factor sits on a bound: the flow cannot be trimmed *)
  END_VAR
  VAR CONSTANT
    KP : REAL := 0.05;             (* proportional gain on the relative error *)
    KI : REAL := 0.4;              (* integral gain, 1/s: about 2.5 s to take up an error *)
    FACTOR_MIN : REAL := 0.6;
    FACTOR_MAX : REAL := 1.6;
    METER_TAU_S : REAL := 0.3;     (* the flowmeter's and the pipes' lag, s *)
    AVG_TAU_S : REAL := 1.0;       (* averaging of both flows before they are compared, s *)
    MIN_TARGET_LPH : REAL := 20.0; (* below this the meter's noise is the error *)
    MAX_STEP_S : REAL := 1.0;      (* a longer step is a stalled clock *)
  END_VAR
  VAR
    target_f : REAL;               (* the target as the meter would show it, l/h *)
    target_avg : REAL;             (* target_f averaged while run, l/h *)
    measured_avg : REAL;           (* the meter averaged while run, l/h *)
    integ : REAL;                  (* integral part of the factor, around 0 *)
    e : REAL;                      (* relative flow error *)
    a : REAL;
  END_VAR

  (* the target through the meter's lag, so that a section opening is not an error *)
  IF dt_s > 0.0 AND dt_s <= MAX_STEP_S AND target_lph >= 0.0 THEN
    a := dt_s / (METER_TAU_S + dt_s);
    target_f := target_f + (target_lph - target_f) * a;
  END_IF;
  e := 0.0;
  IF run AND dt_s > 0.0 AND dt_s <= MAX_STEP_S AND measured_lph >= 0.0 THEN
    a := dt_s / (AVG_TAU_S + dt_s);
    target_avg := target_avg + (target_f - target_avg) * a;
    measured_avg := measured_avg + (measured_lph - measured_avg) * a;
  END_IF;
  IF run AND target_avg > MIN_TARGET_LPH AND dt_s > 0.0 AND dt_s <= MAX_STEP_S THEN
    (* positive: the nozzles give more than charted; bounded, and a NaN counts as none *)
    e := (measured_avg - target_avg) / target_avg;
    IF NOT (e >= -1.0 AND e <= 1.0) THEN
      IF e > 1.0 THEN e := 1.0; ELSIF e < -1.0 THEN e := -1.0; ELSE e := 0.0; END_IF;
    END_IF;
    integ := integ + KI * e * dt_s * factor;
    (* anti-windup: the integral alone never leaves the bounds *)
    integ := LIMIT(FACTOR_MIN - 1.0, integ, FACTOR_MAX - 1.0);
  END_IF;
  factor := LIMIT(FACTOR_MIN, 1.0 + integ + KP * e, FACTOR_MAX);
  at_limit := factor <= FACTOR_MIN OR factor >= FACTOR_MAX;
END_FUNCTION_BLOCK
