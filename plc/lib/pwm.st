(* FB_PwmBank: the PWM nozzle solenoids of one side's sections. A section
   under rate control (asked for, 0 < duty < 1) gets one pulse per PWM
   period, at the start of its own staggered period so the sections do not
   all open at once. The pulse is counted in whole scans: what a scan cannot
   give (a duty of 0.35 is 3.5 scans of a 10-scan period) is carried into
   the next period, so the mean on-time is the duty at any scan time. A
   section that starts mid-period gets the rest of that period's share.
   Duty 1 (or more) is steady open; 0, negative and NaN keep it shut. *)
FUNCTION_BLOCK FB_PwmBank
  VAR_INPUT
    want : WORD;                   (* sections open (section valve), bit k-1 = section k *)
    duty : T_SectionRates;         (* on-time share per section, 0..1 *)
    n_sections : INT := 5;         (* sections in use *)
    phase : REAL;                  (* the shared PWM clock, 0..1 *)
    dt_s : REAL;                   (* scan time, s *)
    period_s : REAL := 0.1;        (* PWM period, s *)
  END_VAR
  VAR_OUTPUT
    open_mask : WORD;              (* nozzle solenoids open this scan *)
  END_VAR
  VAR CONSTANT
    BANK_SECTIONS : INT := 5;      (* T_SectionRates' upper bound (types.st) *)
  END_VAR
  VAR
    credit : T_SectionRates;       (* on-time still owed to each section this period, s *)
    last_p : T_SectionRates;       (* each section's phase in the previous scan *)
    pulsing : WORD;                (* sections under rate control in the previous scan *)
    n : INT;
    k : INT;
    bit : WORD;
    p : REAL;
    d : REAL;
  END_VAR

  n := LIMIT(0, n_sections, BANK_SECTIONS);
  open_mask := 0;
  FOR k := 1 TO n DO
    bit := SHL(WORD#1, k - 1);
    (* this section's phase: the shared clock shifted by its stagger *)
    p := phase + INT_TO_REAL(k - 1) / INT_TO_REAL(n);
    IF p >= 1.0 THEN p := p - 1.0; END_IF;
    d := duty[k];
    IF (want AND bit) = 0 OR NOT (d > 0.0) THEN
      credit[k] := 0.0;
      pulsing := pulsing AND NOT bit;
    ELSIF d >= 1.0 THEN
      open_mask := open_mask OR bit;
      credit[k] := 0.0;
      pulsing := pulsing AND NOT bit;
    ELSE
      IF (pulsing AND bit) = 0 THEN
        (* starting mid-period: the share of what is left of it *)
        credit[k] := d * period_s * (1.0 - p);
        pulsing := pulsing OR bit;
      ELSIF p < last_p[k] THEN
        (* a new period: its on-time on top of what the last one could not give *)
        credit[k] := credit[k] + d * period_s;
      END_IF;
      (* a scan spent open when at least half a scan is owed; a stalled clock cannot pile it up *)
      credit[k] := MIN(credit[k], period_s);
      IF dt_s > 0.0 AND credit[k] >= 0.5 * dt_s THEN
        open_mask := open_mask OR bit;
        credit[k] := credit[k] - dt_s;
      END_IF;
    END_IF;
    last_p[k] := p;
  END_FOR;
END_FUNCTION_BLOCK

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
