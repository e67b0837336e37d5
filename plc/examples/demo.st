(* Soft-PLC demo: one boom section with an optical canopy sensor and a
   pressure cutoff.  The valve opens while the sensor sees canopy (held
   0.3 s after it ends) and only while the line pressure is at least
   1.5 bar; pulses of the flowmeter are counted. *)

FUNCTION_BLOCK PressureGuard
  (* TRUE once the pressure has been at or above the cutoff for T_CONFIRM *)
  VAR_INPUT
    pressure : REAL;            (* line pressure, bar *)
  END_VAR
  VAR_OUTPUT
    ok : BOOL;                  (* pressure good for spraying *)
  END_VAR
  VAR CONSTANT
    CUTOFF : REAL := 1.5;       (* bar *)
    T_CONFIRM : TIME := T#200ms;
  END_VAR
  VAR
    confirm : TON;
  END_VAR
  (* debounce the comparison so that a dip shorter than T_CONFIRM does not chatter the valve *)
  confirm(IN := pressure >= CUTOFF, PT := T_CONFIRM);
  ok := confirm.Q;
END_FUNCTION_BLOCK

PROGRAM Demo
  VAR
    canopy AT %IX0.0 : BOOL;    (* optical sensor sees canopy *)
    flow_pulse AT %IX0.1 : BOOL; (* flowmeter pulse *)
  END_VAR
  VAR
    pressure_raw AT %IW0 : INT; (* pressure, 0..10000 = 0..10 bar *)
  END_VAR
  VAR
    valve AT %QX0.0 : BOOL;     (* section solenoid valve *)
  END_VAR
  VAR
    pulses AT %MD0 : DINT;      (* flow pulses counted *)
  END_VAR
  VAR
    guard : PressureGuard;
    hold : TOF;
    count : CTU;
    pressure : REAL;
  END_VAR
  pressure := INT_TO_REAL(pressure_raw) / 1000.0;
  guard(pressure := pressure);
  hold(IN := canopy, PT := T#300ms);
  valve := hold.Q AND guard.ok;
  count(CU := flow_pulse, R := FALSE, PV := 32767);
  pulses := INT_TO_DINT(count.CV);
END_PROGRAM

CONFIGURATION Config0
  RESOURCE Res0 ON PLC
    TASK main_task (INTERVAL := T#10ms, PRIORITY := 0);
    PROGRAM instance0 WITH main_task : Demo;
  END_RESOURCE
END_CONFIGURATION
