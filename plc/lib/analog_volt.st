(* FB_AnalogVolt: a 0-10 V sensor read through a 16-bit ADC channel,
   scaled linearly to 0..span. A 0-10 V signal cannot tell a broken wire
   from a true zero, so readings below min_valid_v are flagged as a fault:
   the optical and height sensors used here never output less than that
   when powered and connected. *)
FUNCTION_BLOCK FB_AnalogVolt
  VAR_INPUT
    raw : UINT;                    (* ADC counts *)
    raw_at_10v : REAL := 65535.0;  (* counts read at 10 V *)
    span : REAL := 1.0;            (* engineering value at 10 V (0 V = 0) *)
    min_valid_v : REAL := 0.0;     (* below this the signal is a fault (wire break) *)
  END_VAR
  VAR_OUTPUT
    value : REAL;                  (* engineering value, 0..span *)
    volts : REAL;                  (* measured voltage, V *)
    fault : BOOL;                  (* below min_valid_v, or bad full scale *)
  END_VAR
  VAR CONSTANT
    FULL_SCALE_V : REAL := 10.0;
  END_VAR

  (* guard the division below *)
  IF raw_at_10v <= 0.0 THEN
    fault := TRUE;
    RETURN;
  END_IF;
  (* counts to volts *)
  volts := UINT_TO_REAL(raw) * FULL_SCALE_V / raw_at_10v;
  (* a wire break reads near 0 V *)
  fault := volts < min_valid_v;
  (* scale and clamp; over-range reads as full span *)
  value := LIMIT(0.0, volts * span / FULL_SCALE_V, span);
END_FUNCTION_BLOCK
