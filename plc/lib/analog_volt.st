(* FB_AnalogVolt: a 0-10 V sensor read through an analog input channel,
   scaled linearly to 0..span. The channel's scaling is the target's, so it
   comes in as parameters: the counts at 10 V (OpenPLC 65535, S7-1200
   27648) and the most counts a good reading has (OpenPLC 65535; the S7
   reads up to 32511 in its overshoot range and 32767 on overflow). A 0-10 V
   signal cannot tell a broken wire from a true zero, so readings below
   min_valid_v are flagged as a fault: the optical and height sensors used
   here never output less than that when powered and connected. *)
FUNCTION_BLOCK FB_AnalogVolt
  VAR_INPUT
    raw : DINT;                    (* channel counts, signed *)
    raw_at_10v : REAL;             (* counts read at 10 V *)
    raw_fault_high : REAL;         (* more counts than this is a fault (overflow) *)
    span : REAL := 1.0;            (* engineering value at 10 V (0 V = 0) *)
    min_valid_v : REAL := 0.0;     (* below this the signal is a fault (wire break) *)
  END_VAR
  VAR_OUTPUT
    value : REAL;                  (* engineering value, 0..span *)
    volts : REAL;                  (* measured voltage, V *)
    fault : BOOL;                  (* below min_valid_v, above raw_fault_high, or no scaling *)
  END_VAR
  VAR CONSTANT
    FULL_SCALE_V : REAL := 10.0;
  END_VAR
  VAR
    counts : REAL;
  END_VAR

  (* guard the division below *)
  IF raw_at_10v <= 0.0 THEN
    fault := TRUE;
    RETURN;
  END_IF;
  (* counts to volts *)
  counts := DINT_TO_REAL(raw);
  volts := counts * FULL_SCALE_V / raw_at_10v;
  (* a wire break reads near 0 V (or, on an S7, as the overflow code) *)
  fault := volts < min_valid_v OR counts > raw_fault_high;
  (* scale and clamp; over-range reads as full span *)
  value := LIMIT(0.0, volts * span / FULL_SCALE_V, span);
END_FUNCTION_BLOCK
