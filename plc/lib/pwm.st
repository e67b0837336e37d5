(* FC_PwmOn: one section valve's state under pulse-width rate control.
   phase is the shared PWM clock (0..1 over one period); offset staggers
   the sections so they do not all open at the same instant. A duty of 1
   (or more) is steady ON, 0 (or less) is steady OFF. *)
FUNCTION FC_PwmOn : BOOL
  VAR_INPUT
    phase : REAL;                  (* 0..1 *)
    duty : REAL;                   (* 0..1 *)
    offset : REAL;                 (* 0..1 *)
  END_VAR
  VAR
    p : REAL;
  END_VAR
  VAR CONSTANT
    PHASE_EPS : REAL := 0.0001;
  END_VAR

  IF duty >= 1.0 THEN
    FC_PwmOn := TRUE;
  ELSIF duty > 0.0 THEN
    p := phase + offset;
    IF p >= 1.0 THEN p := p - 1.0; END_IF;
    (* the margin keeps float32 phase steps from adding a scan to the pulse *)
    FC_PwmOn := p + PHASE_EPS < duty;
  ELSE
    (* zero, negative and NaN duties keep the valve shut *)
    FC_PwmOn := FALSE;
  END_IF;
END_FUNCTION

(* FB_PwmClock: the phase of the PWM period, advanced by the scan time. *)
FUNCTION_BLOCK FB_PwmClock
  VAR_INPUT
    dt_s : REAL;                   (* scan time, s *)
    period_s : REAL := 1.0;        (* PWM period, s *)
  END_VAR
  VAR_OUTPUT
    phase : REAL;                  (* 0..1 *)
  END_VAR

  (* a non-positive period would divide by zero: hold the phase *)
  IF period_s > 0.0 AND dt_s > 0.0 THEN
    phase := phase + dt_s / period_s;
    IF phase >= 1.0 THEN
      phase := phase - 1.0;
      (* a step longer than a period restarts the period *)
      IF phase >= 1.0 THEN phase := 0.0; END_IF;
    END_IF;
  END_IF;
END_FUNCTION_BLOCK
