(* FB_Analog420: a 4-20 mA transmitter read through an analog input channel.
   The channel's scaling is the target's, so it comes in as parameters:
   the counts at 4 mA and at 20 mA (OpenPLC's 16-bit boards read 0-24 mA
   over 0..65535; an S7-1200 reads 4 mA as 0 and 20 mA as 27648, lower
   currents as negative counts) and the fault limits in counts. The limits
   are NAMUR NE43's: below 3.6 mA (wire break, dead transmitter) or above
   21 mA (short circuit, failed transmitter); the S7's overflow and
   underflow codes (32767, -32768) lie beyond them.
   On a fault the value holds its last good reading and fault is TRUE, so a
   caller that must fail safe checks fault, never the value alone. No
   parameter has a default: a caller that passes none gets a fault, not
   another target's scaling. *)
FUNCTION_BLOCK FB_Analog420
  VAR_INPUT
    raw : DINT;                    (* channel counts, signed *)
    raw_at_4ma : REAL;             (* counts read at 4 mA *)
    raw_at_20ma : REAL;            (* counts read at 20 mA *)
    raw_fault_low : REAL;          (* fewer counts than this is a fault (3.6 mA) *)
    raw_fault_high : REAL;         (* more counts than this is a fault (21 mA, overflow) *)
    lo : REAL := 0.0;              (* engineering value at 4 mA *)
    hi : REAL := 1.0;              (* engineering value at 20 mA *)
  END_VAR
  VAR_OUTPUT
    value : REAL;                  (* engineering value, clamped to lo..hi *)
    current_ma : REAL;             (* measured loop current, mA *)
    fault : BOOL;                  (* outside raw_fault_low..raw_fault_high, or no scaling *)
  END_VAR
  VAR CONSTANT
    MA_ZERO : REAL := 4.0;
    MA_SPAN : REAL := 16.0;
  END_VAR
  VAR
    counts : REAL;
    scaled : REAL;
  END_VAR

  (* 20 mA at or below 4 mA would divide by zero or invert: treat as a fault *)
  IF raw_at_20ma <= raw_at_4ma THEN
    fault := TRUE;
    RETURN;
  END_IF;
  (* counts to loop current *)
  counts := DINT_TO_REAL(raw);
  current_ma := MA_ZERO + (counts - raw_at_4ma) * MA_SPAN / (raw_at_20ma - raw_at_4ma);
  (* fault window in counts; keep the last good value *)
  fault := counts < raw_fault_low OR counts > raw_fault_high;
  IF fault THEN
    RETURN;
  END_IF;
  (* linear scaling 4..20 mA -> lo..hi, clamped: 3.6..4 mA and 20..21 mA are in-band drift *)
  scaled := lo + (current_ma - MA_ZERO) * (hi - lo) / MA_SPAN;
  value := LIMIT(MIN(lo, hi), scaled, MAX(lo, hi));
END_FUNCTION_BLOCK
