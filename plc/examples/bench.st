(* Benchmark program for the soft PLC: about 200 statements per scan, with
   timers, edge detection, FB instances, REAL arithmetic and a FOR over an
   array of 10.  Shaped like the sprayer program: six boom sections, a
   pressure guard, a flow totalizer and a rate ramp. *)

FUNCTION_BLOCK Section
  (* one boom section: open while canopy is seen (held by a TOF), rate as PWM duty *)
  VAR_INPUT
    canopy : BOOL;          (* optical sensor *)
    enable : BOOL := TRUE;  (* mode and pressure allow spraying *)
    setpoint : REAL;        (* l/min *)
    flow : REAL;            (* l/min measured *)
  END_VAR
  VAR_OUTPUT
    valve : BOOL;
    duty : REAL;            (* 0..1 *)
  END_VAR
  VAR CONSTANT
    HOLD : TIME := T#300ms;
    KP : REAL := 0.05;
  END_VAR
  VAR
    hold_t : TOF;
    edge : R_TRIG;
    err : REAL;
    starts : DINT;
  END_VAR
  hold_t(IN := canopy, PT := HOLD);
  edge(CLK := hold_t.Q);
  IF edge.Q THEN starts := starts + 1; END_IF;
  valve := hold_t.Q AND enable;
  err := setpoint - flow;
  IF valve THEN
    duty := duty + KP * err;
  ELSE
    duty := 0.0;
  END_IF;
  duty := LIMIT(0.0, duty, 1.0);
END_FUNCTION_BLOCK

FUNCTION_BLOCK PressureGuard
  VAR_INPUT raw : INT; END_VAR      (* 4-20 mA as 0..27648 *)
  VAR_OUTPUT ok : BOOL; bar : REAL; wire_break : BOOL; END_VAR
  VAR CONSTANT CUTOFF : REAL := 1.5; SPAN : REAL := 10.0; FULL : REAL := 27648.0; END_VAR
  VAR confirm : TON; END_VAR
  wire_break := raw < 0;
  IF wire_break THEN
    bar := 0.0;
  ELSE
    bar := INT_TO_REAL(raw) * SPAN / FULL;
  END_IF;
  confirm(IN := bar >= CUTOFF AND NOT wire_break, PT := T#200ms);
  ok := confirm.Q;
END_FUNCTION_BLOCK

FUNCTION_BLOCK Totalizer
  VAR_INPUT flow : REAL; dt_s : REAL; reset : BOOL; END_VAR   (* l/min, s *)
  VAR_OUTPUT total : REAL; END_VAR                          (* l *)
  IF reset THEN
    total := 0.0;
  ELSE
    total := total + flow * dt_s / 60.0;
  END_IF;
END_FUNCTION_BLOCK

FUNCTION_BLOCK FB_Ramp
  VAR_INPUT target : REAL; step_size : REAL := 0.5; END_VAR
  VAR_OUTPUT out : REAL; END_VAR
  IF out < target - step_size THEN
    out := out + step_size;
  ELSIF out > target + step_size THEN
    out := out - step_size;
  ELSE
    out := target;
  END_IF;
END_FUNCTION_BLOCK

PROGRAM Bench
  VAR
    pressure_raw AT %IW0 : INT;
  END_VAR
  VAR
    auto_btn AT %IX0.0 : BOOL;
  END_VAR
  VAR
    valve0 AT %QX0.0 : BOOL; valve1 AT %QX0.1 : BOOL; valve2 AT %QX0.2 : BOOL;
    valve3 AT %QX0.3 : BOOL; valve4 AT %QX0.4 : BOOL; valve5 AT %QX0.5 : BOOL;
  END_VAR
  VAR
    total_l AT %MD0 : REAL;
  END_VAR
  VAR
    sec0 : Section; sec1 : Section; sec2 : Section; sec3 : Section; sec4 : Section; sec5 : Section;
    guard : PressureGuard;
    tot : Totalizer;
    rate_ramp : FB_Ramp;
    mode_edge : R_TRIG;
    watchdog : TON;
    auto_mode : BOOL;
    pressure_ok : BOOL;
    canopy : ARRAY[0..5] OF BOOL;
    rate_sp : ARRAY[0..5] OF REAL;
    flow : ARRAY[0..5] OF REAL;
    duty : ARRAY[0..5] OF REAL;
    hist : ARRAY[0..9] OF REAL;
    i : INT;
    k : DINT;
    phase : INT;
    open_count : INT;
    sum : REAL;
    mean : REAL;
    peak : REAL;
    total_flow : REAL;
    dev : REAL;
    hold_scans : ARRAY[0..5] OF DINT;
    missed_scans : ARRAY[0..5] OF DINT;
    lamp : ARRAY[0..5] OF BOOL;
    alarm : ARRAY[0..5] OF BOOL;
    sprayed : ARRAY[0..5] OF REAL;
  END_VAR
  VAR CONSTANT STEP_S : REAL := 0.001; END_VAR
  (* operator mode: toggled on each press of the AUTO button *)
  mode_edge(CLK := auto_btn);
  IF mode_edge.Q THEN auto_mode := NOT auto_mode; END_IF;
  guard(raw := pressure_raw);
  pressure_ok := guard.ok;
  (* a synthetic canopy pattern that moves along the boom *)
  k := k + 1;
  phase := DINT_TO_INT(k MOD 600);
  canopy[0] := phase < 300;
  canopy[1] := phase >= 50 AND phase < 350;
  canopy[2] := phase >= 100 AND phase < 400;
  canopy[3] := phase >= 150 AND phase < 450;
  canopy[4] := phase >= 200 AND phase < 500;
  canopy[5] := phase >= 250 AND phase < 550;
  rate_ramp(target := guard.bar * 2.0);
  rate_sp[0] := rate_ramp.out; rate_sp[1] := rate_ramp.out * 1.1; rate_sp[2] := rate_ramp.out * 1.2;
  rate_sp[3] := rate_ramp.out; rate_sp[4] := rate_ramp.out * 1.1; rate_sp[5] := rate_ramp.out * 1.2;
  (* plant stand-in: flow follows duty *)
  FOR i := 0 TO 5 DO
    flow[i] := duty[i] * 4.0;
  END_FOR;
  open_count := 0;
  sec0(canopy := canopy[0], enable := auto_mode AND pressure_ok, setpoint := rate_sp[0], flow := flow[0]);
  valve0 := sec0.valve;
  duty[0] := sec0.duty;
  IF sec0.valve THEN open_count := open_count + 1; END_IF;
  sec1(canopy := canopy[1], enable := auto_mode AND pressure_ok, setpoint := rate_sp[1], flow := flow[1]);
  valve1 := sec1.valve;
  duty[1] := sec1.duty;
  IF sec1.valve THEN open_count := open_count + 1; END_IF;
  sec2(canopy := canopy[2], enable := auto_mode AND pressure_ok, setpoint := rate_sp[2], flow := flow[2]);
  valve2 := sec2.valve;
  duty[2] := sec2.duty;
  IF sec2.valve THEN open_count := open_count + 1; END_IF;
  sec3(canopy := canopy[3], enable := auto_mode AND pressure_ok, setpoint := rate_sp[3], flow := flow[3]);
  valve3 := sec3.valve;
  duty[3] := sec3.duty;
  IF sec3.valve THEN open_count := open_count + 1; END_IF;
  sec4(canopy := canopy[4], enable := auto_mode AND pressure_ok, setpoint := rate_sp[4], flow := flow[4]);
  valve4 := sec4.valve;
  duty[4] := sec4.duty;
  IF sec4.valve THEN open_count := open_count + 1; END_IF;
  sec5(canopy := canopy[5], enable := auto_mode AND pressure_ok, setpoint := rate_sp[5], flow := flow[5]);
  valve5 := sec5.valve;
  duty[5] := sec5.duty;
  IF sec5.valve THEN open_count := open_count + 1; END_IF;
  (* section 0: lamp, coverage statistics and alarms *)
  IF valve0 AND NOT canopy[0] THEN
    hold_scans[0] := hold_scans[0] + 1;
  ELSIF canopy[0] AND NOT valve0 THEN
    missed_scans[0] := missed_scans[0] + 1;
  END_IF;
  lamp[0] := valve0 OR (canopy[0] AND NOT pressure_ok);
  dev := rate_sp[0] - flow[0];
  IF dev < 0.0 THEN dev := -dev; END_IF;
  alarm[0] := valve0 AND dev > 0.8 * rate_sp[0] + 0.2;
  sprayed[0] := sprayed[0] + flow[0] * STEP_S / 60.0;
  (* section 1: lamp, coverage statistics and alarms *)
  IF valve1 AND NOT canopy[1] THEN
    hold_scans[1] := hold_scans[1] + 1;
  ELSIF canopy[1] AND NOT valve1 THEN
    missed_scans[1] := missed_scans[1] + 1;
  END_IF;
  lamp[1] := valve1 OR (canopy[1] AND NOT pressure_ok);
  dev := rate_sp[1] - flow[1];
  IF dev < 0.0 THEN dev := -dev; END_IF;
  alarm[1] := valve1 AND dev > 0.8 * rate_sp[1] + 0.2;
  sprayed[1] := sprayed[1] + flow[1] * STEP_S / 60.0;
  (* section 2: lamp, coverage statistics and alarms *)
  IF valve2 AND NOT canopy[2] THEN
    hold_scans[2] := hold_scans[2] + 1;
  ELSIF canopy[2] AND NOT valve2 THEN
    missed_scans[2] := missed_scans[2] + 1;
  END_IF;
  lamp[2] := valve2 OR (canopy[2] AND NOT pressure_ok);
  dev := rate_sp[2] - flow[2];
  IF dev < 0.0 THEN dev := -dev; END_IF;
  alarm[2] := valve2 AND dev > 0.8 * rate_sp[2] + 0.2;
  sprayed[2] := sprayed[2] + flow[2] * STEP_S / 60.0;
  (* section 3: lamp, coverage statistics and alarms *)
  IF valve3 AND NOT canopy[3] THEN
    hold_scans[3] := hold_scans[3] + 1;
  ELSIF canopy[3] AND NOT valve3 THEN
    missed_scans[3] := missed_scans[3] + 1;
  END_IF;
  lamp[3] := valve3 OR (canopy[3] AND NOT pressure_ok);
  dev := rate_sp[3] - flow[3];
  IF dev < 0.0 THEN dev := -dev; END_IF;
  alarm[3] := valve3 AND dev > 0.8 * rate_sp[3] + 0.2;
  sprayed[3] := sprayed[3] + flow[3] * STEP_S / 60.0;
  (* section 4: lamp, coverage statistics and alarms *)
  IF valve4 AND NOT canopy[4] THEN
    hold_scans[4] := hold_scans[4] + 1;
  ELSIF canopy[4] AND NOT valve4 THEN
    missed_scans[4] := missed_scans[4] + 1;
  END_IF;
  lamp[4] := valve4 OR (canopy[4] AND NOT pressure_ok);
  dev := rate_sp[4] - flow[4];
  IF dev < 0.0 THEN dev := -dev; END_IF;
  alarm[4] := valve4 AND dev > 0.8 * rate_sp[4] + 0.2;
  sprayed[4] := sprayed[4] + flow[4] * STEP_S / 60.0;
  (* section 5: lamp, coverage statistics and alarms *)
  IF valve5 AND NOT canopy[5] THEN
    hold_scans[5] := hold_scans[5] + 1;
  ELSIF canopy[5] AND NOT valve5 THEN
    missed_scans[5] := missed_scans[5] + 1;
  END_IF;
  lamp[5] := valve5 OR (canopy[5] AND NOT pressure_ok);
  dev := rate_sp[5] - flow[5];
  IF dev < 0.0 THEN dev := -dev; END_IF;
  alarm[5] := valve5 AND dev > 0.8 * rate_sp[5] + 0.2;
  sprayed[5] := sprayed[5] + flow[5] * STEP_S / 60.0;
  (* total flow, history of 10 and its statistics *)
  total_flow := flow[0] + flow[1] + flow[2] + flow[3] + flow[4] + flow[5];
  tot(flow := total_flow, dt_s := STEP_S, reset := FALSE);
  total_l := tot.total;
  FOR i := 9 TO 1 BY -1 DO
    hist[i] := hist[i - 1];
  END_FOR;
  hist[0] := total_flow;
  sum := 0.0;
  peak := 0.0;
  FOR i := 0 TO 9 DO
    sum := sum + hist[i];
    IF hist[i] > peak THEN peak := hist[i]; END_IF;
  END_FOR;
  mean := sum / 10.0;
  watchdog(IN := open_count = 0, PT := T#5s);
  CASE open_count OF
    0: phase := phase;
    1..3: sum := sum * 0.5;
  ELSE
    sum := sum * 0.25;
  END_CASE;
END_PROGRAM

CONFIGURATION Config0
  RESOURCE Res0 ON PLC
    TASK main_task (INTERVAL := T#1ms, PRIORITY := 0);
    PROGRAM instance0 WITH main_task : Bench;
  END_RESOURCE
END_CONFIGURATION
