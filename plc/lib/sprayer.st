(* FB_Sprayer: every valve decision of the orchard sprayer, once per scan.
   All I/O arrives as parameters, so the same block runs on OpenPLC, on the
   S7-1200 and in the soft PLC; the per-target wrapper only maps it.

   Modes (the operator's choice; the hard-wired switch wins over the HMI):
   - CONVENTIONAL: every section sprays while the main switch is on and the
     pressure is good.
   - SENSOR: sections follow the canopy. The source is the gateway's
     section data while its heartbeat is fresh (cmd_source = AUTO: from the
     live LiDAR; MAP: from a survey's tree map at the GNSS pose, the same
     registers), the optical sensors otherwise; either goes through a distance look-ahead
     queue so the spray starts and stops at the canopy edges. Below
     MIN_SPEED_MPS the sections stay shut: a stopped sprayer must not
     drench one tree. Following the LiDAR, the sections are dosed: the
     gateway sends each section's canopy cross-section (m2), the PLC makes
     it flow = dose x cross-section x the ground speed of this scan, and PWM
     duty with the nozzles' capacity at the measured pressure, corrected by
     the flowmeter (FB_FlowTrim). Where the nozzles cannot give the dose at
     the speed driven, ALM_DOSE_SHORT, and dose_max_speed_mps says how fast the
     dose can be held.
   Always: the emergency stop, a pressure below 1.5 bar, the main switch
   off, or mode OFF close every valve in the same scan. *)
FUNCTION_BLOCK FB_Sprayer
  VAR_INPUT
    main_switch : BOOL;            (* operator's main spray switch *)
    estop_ok : BOOL;               (* emergency-stop chain healthy (NC): FALSE = stop *)
    mode_switch_sensor : BOOL;     (* hard-wired mode switch: TRUE = SENSOR *)
    pressure_raw : DINT;           (* 4-20 mA = 0-10 bar, channel counts *)
    flow_raw : DINT;               (* 4-20 mA = 0-1000 l/h, channel counts *)
    optical_left_raw : DINT;       (* 0-10 V = 0-3 m canopy distance, channel counts *)
    optical_right_raw : DINT;
    height_left_raw : DINT;        (* 0-10 V = 0-5 m canopy height, channel counts *)
    height_right_raw : DINT;
    (* the target's analog scaling, in counts (FB_Analog420, FB_AnalogVolt) *)
    raw_at_4ma : REAL;
    raw_at_20ma : REAL;
    raw_420_fault_low : REAL;
    raw_420_fault_high : REAL;
    raw_at_10v : REAL;
    raw_volt_fault_high : REAL;
    cmd_mode : INT;                (* HMI: 0 OFF, 1 CONVENTIONAL, 2 SENSOR *)
    cmd_source : INT;              (* 0 AUTO (LiDAR when fresh), 1 OPTICAL only, 2 MAP (tree map when fresh) *)
    cmd_compensate : INT;          (* 1 = open/close early by the valve delays *)
    gw_heartbeat : UINT;           (* gateway's heartbeat counter *)
    speed_mps : REAL;              (* ground speed, m/s *)
    lidar_mask_left : WORD;        (* LiDAR: canopy per section (bit k-1 = section k) *)
    lidar_mask_right : WORD;
    lidar_area_left : T_SectionRates;  (* LiDAR canopy cross-section per section band, m2 *)
    lidar_area_right : T_SectionRates;
    dose_l_m3 : REAL;              (* dose, litres per m3 of canopy *)
    nozzle_flow_lps : REAL;        (* one section's nozzles at nozzle_ref_bar, l/s *)
    nozzle_ref_bar : REAL;         (* the pressure of that chart flow, bar *)
    sensor_ahead_m : REAL;         (* optical sensors ahead of the nozzles, m *)
    lidar_ahead_m : REAL;          (* LiDAR data reference ahead of the nozzles, m *)
    valve_open_s : REAL;           (* solenoid + pipe delay to start spraying, s *)
    valve_close_s : REAL;          (* solenoid + pipe delay to stop spraying, s *)
    log_req_seq : UDINT;           (* flow-log record the gateway asks for *)
  END_VAR
  VAR_IN_OUT
    totals : T_Totals;             (* litres per mode and side (retentive storage) *)
  END_VAR
  VAR_OUTPUT
    valves_left : WORD;            (* section solenoids, bit k-1 = section k *)
    valves_right : WORD;
    pwm_shut_left : WORD;          (* PWM nozzle solenoids held shut, bit k-1 = section k *)
    pwm_shut_right : WORD;
    valves : WORD;                 (* all valves: left sections from bit 0, right from bit 8, main valve bit 15 *)
    main_valve : BOOL;
    lamp_left : BOOL;              (* guide lamp: a left section sprays *)
    lamp_right : BOOL;
    alarm_lamp : BOOL;
    active_mode : INT;             (* 0 OFF, 1 CONVENTIONAL, 2 SENSOR *)
    source_lidar : BOOL;           (* SENSOR mode is following LiDAR data (else optical) *)
    status : WORD;                 (* see the STS_ bits *)
    alarms : WORD;                 (* see the ALM_ bits *)
    pressure_bar : REAL;
    flow_lph : REAL;
    heartbeat_out : UINT;          (* counts scans, for the gateway's watchdog *)
    trim_factor : REAL;            (* flowmeter trim: real / charted nozzle capacity *)
    target_flow_lph : REAL;        (* flow the open sections should give, l/h *)
    dose_max_speed_mps : REAL;     (* highest speed at which the dose can be held, 0 = not dosing *)
    log_head_seq : UDINT;          (* newest flow-log record, 0 = none *)
    log_oldest_seq : UDINT;        (* oldest record still held *)
    log_win : T_LogRecord;         (* the record asked for by log_req_seq *)
    log_win_status : INT;          (* 0 none asked, 1 valid, 2 overwritten (gap), 3 not yet written *)
  END_VAR
  VAR CONSTANT
    MODE_OFF : INT := 0;
    MODE_CONVENTIONAL : INT := 1;
    MODE_SENSOR : INT := 2;
    SOURCE_AUTO : INT := 0;
    SOURCE_OPTICAL : INT := 1;
    SOURCE_MAP : INT := 2;         (* the gateway's geometry from a tree map: followed as the LiDAR's *)
    MIN_SPEED_MPS : REAL := 0.3;   (* about 1 km/h *)
    MAX_SPEED_MPS : REAL := 10.0;  (* faster is not a plausible reading *)
    PRESSURE_SPAN_BAR : REAL := 10.0;
    FLOW_SPAN_LPH : REAL := 1000.0;
    OPTICAL_SPAN_M : REAL := 3.0;
    HEIGHT_SPAN_M : REAL := 5.0;
    OPTICAL_MIN_V : REAL := 0.1;   (* below: wire break *)
    PWM_PERIOD_S : REAL := 0.1;    (* 10 Hz, as PWM nozzle control runs *)
    MAX_DOSE_L_M3 : REAL := 1.0;   (* 30 times seed 000's 0.033 l/m3: more is a typing error *)
    MAX_NOZZLE_LPS : REAL := 0.5;  (* 30 l/min per section *)
    TRIM_MAX_FLOW : REAL := 0.95;  (* share of the flowmeter's span above which it is not trusted *)
    SHORT_DELAY : TIME := T#300ms; (* a dose short for less (a PWM period, a pressure dip) is no alarm *)
    LOG_PERIOD_MS : UDINT := 1000;
    RIGHT_VALVES_BIT : INT := 8;   (* the right side's first bit in the valve word *)
    MAIN_VALVE_BIT : WORD := 16#8000;
    (* status bits *)
    STS_SPRAYING : WORD := 16#0001;
    STS_PRESSURE_OK : WORD := 16#0002;
    STS_SOURCE_LIDAR : WORD := 16#0004;
    STS_GATEWAY_FRESH : WORD := 16#0008;
    STS_ESTOP : WORD := 16#0010;
    STS_BELOW_MIN_SPEED : WORD := 16#0020;
    STS_MAIN_SWITCH : WORD := 16#0040;
    STS_MODE_SENSOR : WORD := 16#0080;
    STS_MODE_CONV : WORD := 16#0100;
    STS_COMPENSATE : WORD := 16#0200;
    (* alarm bits *)
    ALM_PRESSURE_SENSOR : WORD := 16#0001;
    ALM_FLOW_SENSOR : WORD := 16#0002;
    ALM_PRESSURE_LOW : WORD := 16#0004;
    ALM_GATEWAY_STALE : WORD := 16#0008;
    ALM_SETPOINT_CLAMPED : WORD := 16#0010;
    ALM_QUEUE_OVERFLOW : WORD := 16#0020;
    ALM_OPTICAL_LEFT : WORD := 16#0040;
    ALM_OPTICAL_RIGHT : WORD := 16#0080;
    ALM_HEIGHT_LEFT : WORD := 16#0100;
    ALM_HEIGHT_RIGHT : WORD := 16#0200;
    ALM_ESTOP : WORD := 16#0400;
    ALM_BAD_COMMAND : WORD := 16#0800;
    ALM_LEAD_LIMITED : WORD := 16#1000;
    ALM_SPEED_INVALID : WORD := 16#2000;
    ALM_DOSE_SHORT : WORD := 16#4000;
    ALM_TRIM_LIMIT : WORD := 16#8000;
  END_VAR
  VAR
    clock : FB_ScanClock;
    pressure_in : FB_Analog420;
    flow_in : FB_Analog420;
    optical_left_in : FB_AnalogVolt;
    optical_right_in : FB_AnalogVolt;
    height_left_in : FB_AnalogVolt;
    height_right_in : FB_AnalogVolt;
    presence_left : FB_OpticalPresence;
    presence_right : FB_OpticalPresence;
    guard : FB_PressureGuard;
    hb : FB_Heartbeat;
    side_left : FB_Side;
    side_right : FB_Side;
    pwm : FB_PwmClock;
    trim : FB_FlowTrim;
    short_timer : TON;
    tot_conv_left : FB_Totalizer;
    tot_conv_right : FB_Totalizer;
    tot_sensor_left : FB_Totalizer;
    tot_sensor_right : FB_Totalizer;
    flow_log : FB_FlowLog;
    step_s : REAL;                 (* this scan's time step, s *)
    speed : REAL;
    prev_speed : REAL;             (* speed read in the previous scan, m/s *)
    dist : REAL;
    lead_on : REAL;
    lead_off : REAL;
    mode_ok : BOOL;
    enable : BOOL;
    slow : BOOL;
    share_left : REAL := 0.5;      (* share of the measured flow going to the left *)
    dose_ok : BOOL;                (* the dose and nozzle settings are valid *)
    dosing : BOOL;                 (* SENSOR mode following the LiDAR with a valid dose *)
    capacity : REAL;               (* one section's nozzles fully open now, l/s *)
    target_lps : REAL;             (* the sides' target flow of the previous scan, l/s *)
    enable_prev : BOOL;            (* the interlock chain of the previous scan *)
    last_sensor_mode : BOOL;       (* bucket for flow measured while mode is OFF *)
    rec : T_LogRecord;
    log_left_l : LREAL;            (* per-side litres since start-up, for the log *)
    log_right_l : LREAL;
  END_VAR

  (* --- time and inputs ------------------------------------------------ *)
  clock();
  step_s := clock.dt_s;
  alarms := 0;
  pressure_in(raw := pressure_raw, raw_at_4ma := raw_at_4ma, raw_at_20ma := raw_at_20ma,
              raw_fault_low := raw_420_fault_low, raw_fault_high := raw_420_fault_high, lo := 0.0, hi := PRESSURE_SPAN_BAR);
  flow_in(raw := flow_raw, raw_at_4ma := raw_at_4ma, raw_at_20ma := raw_at_20ma,
          raw_fault_low := raw_420_fault_low, raw_fault_high := raw_420_fault_high, lo := 0.0, hi := FLOW_SPAN_LPH);
  optical_left_in(raw := optical_left_raw, raw_at_10v := raw_at_10v, raw_fault_high := raw_volt_fault_high,
                    span := OPTICAL_SPAN_M, min_valid_v := OPTICAL_MIN_V);
  optical_right_in(raw := optical_right_raw, raw_at_10v := raw_at_10v, raw_fault_high := raw_volt_fault_high,
                    span := OPTICAL_SPAN_M, min_valid_v := OPTICAL_MIN_V);
  height_left_in(raw := height_left_raw, raw_at_10v := raw_at_10v, raw_fault_high := raw_volt_fault_high,
                    span := HEIGHT_SPAN_M, min_valid_v := 0.0);
  height_right_in(raw := height_right_raw, raw_at_10v := raw_at_10v, raw_fault_high := raw_volt_fault_high,
                    span := HEIGHT_SPAN_M, min_valid_v := 0.0);
  pressure_bar := pressure_in.value;
  flow_lph := flow_in.value;
  IF pressure_in.fault THEN alarms := alarms OR ALM_PRESSURE_SENSOR; END_IF;
  IF flow_in.fault THEN alarms := alarms OR ALM_FLOW_SENSOR; END_IF;
  IF optical_left_in.fault THEN alarms := alarms OR ALM_OPTICAL_LEFT; END_IF;
  IF optical_right_in.fault THEN alarms := alarms OR ALM_OPTICAL_RIGHT; END_IF;
  IF height_left_in.fault THEN alarms := alarms OR ALM_HEIGHT_LEFT; END_IF;
  IF height_right_in.fault THEN alarms := alarms OR ALM_HEIGHT_RIGHT; END_IF;

  (* speed: NaN, negative or implausible readings count as standstill *)
  IF speed_mps >= 0.0 AND speed_mps <= MAX_SPEED_MPS THEN
    speed := speed_mps;
  ELSE
    speed := 0.0;
    alarms := alarms OR ALM_SPEED_INVALID;
  END_IF;
  (* the distance since the previous scan was covered at the speed read then *)
  dist := prev_speed * step_s;
  prev_speed := speed;
  slow := speed < MIN_SPEED_MPS;

  (* --- supervision ---------------------------------------------------- *)
  guard(pressure_bar := pressure_bar, sensor_fault := pressure_in.fault);
  IF guard.low AND main_switch THEN alarms := alarms OR ALM_PRESSURE_LOW; END_IF;
  IF NOT estop_ok THEN alarms := alarms OR ALM_ESTOP; END_IF;
  hb(counter := gw_heartbeat);

  (* --- mode: the hard-wired switch wins; an unknown command is OFF ----- *)
  IF mode_switch_sensor THEN
    active_mode := MODE_SENSOR;
  ELSIF cmd_mode = MODE_CONVENTIONAL OR cmd_mode = MODE_SENSOR THEN
    active_mode := cmd_mode;
  ELSE
    active_mode := MODE_OFF;
    IF cmd_mode <> MODE_OFF THEN alarms := alarms OR ALM_BAD_COMMAND; END_IF;
  END_IF;
  IF cmd_source <> SOURCE_AUTO AND cmd_source <> SOURCE_OPTICAL AND cmd_source <> SOURCE_MAP THEN
    alarms := alarms OR ALM_BAD_COMMAND;
  END_IF;
  source_lidar := hb.fresh AND (cmd_source = SOURCE_AUTO OR cmd_source = SOURCE_MAP);
  IF active_mode = MODE_SENSOR AND (cmd_source = SOURCE_AUTO OR cmd_source = SOURCE_MAP) AND NOT hb.fresh THEN
    alarms := alarms OR ALM_GATEWAY_STALE;
  END_IF;

  (* --- dose law: the settings, the nozzles' capacity at this pressure ---- *)
  dose_ok := dose_l_m3 > 0.0 AND dose_l_m3 <= MAX_DOSE_L_M3
             AND nozzle_flow_lps > 0.0 AND nozzle_flow_lps <= MAX_NOZZLE_LPS
             AND nozzle_ref_bar > 0.0 AND nozzle_ref_bar <= PRESSURE_SPAN_BAR;
  dosing := active_mode = MODE_SENSOR AND source_lidar AND dose_ok;
  IF active_mode = MODE_SENSOR AND source_lidar AND NOT dose_ok THEN
    alarms := alarms OR ALM_BAD_COMMAND;
  END_IF;
  (* the flowmeter against what the open sections should have given (previous scan) *)
  trim(target_lph := target_lps * 3600.0, measured_lph := flow_lph, dt_s := step_s,
       run := dose_ok AND enable_prev AND NOT flow_in.fault AND NOT pressure_in.fault
              AND flow_lph < TRIM_MAX_FLOW * FLOW_SPAN_LPH);
  trim_factor := trim.factor;
  IF trim.at_limit THEN alarms := alarms OR ALM_TRIM_LIMIT; END_IF;
  capacity := 0.0;
  IF dose_ok AND pressure_bar > 0.0 AND NOT pressure_in.fault THEN
    capacity := trim.factor * nozzle_flow_lps * SQRT(pressure_bar / nozzle_ref_bar);
  END_IF;

  (* --- valve-delay leads, canopy presence ----------------------------- *)
  lead_on := 0.0;
  lead_off := 0.0;
  IF cmd_compensate = 1 THEN
    IF valve_open_s > 0.0 THEN lead_on := speed * valve_open_s; END_IF;
    IF valve_close_s > 0.0 THEN lead_off := speed * valve_close_s; END_IF;
  END_IF;
  presence_left(distance_m := optical_left_in.value, sensor_fault := optical_left_in.fault);
  presence_right(distance_m := optical_right_in.value, sensor_fault := optical_right_in.fault);

  (* --- the interlock chain: any break closes everything this scan ----- *)
  mode_ok := active_mode = MODE_CONVENTIONAL OR active_mode = MODE_SENSOR;
  enable := main_switch AND estop_ok AND guard.ok AND mode_ok;
  enable_prev := enable;

  (* --- each side: queues, what it asks for, PWM per section ------------ *)
  pwm(dt_s := step_s, period_s := PWM_PERIOD_S);
  side_left(opt_present := presence_left.present AND NOT height_left_in.fault, height_m := height_left_in.value,
            lidar_mask := lidar_mask_left, lidar_areas := lidar_area_left, dist_m := dist,
            sensor_ahead_m := sensor_ahead_m, lidar_ahead_m := lidar_ahead_m, lead_on_m := lead_on, lead_off_m := lead_off,
            conventional := active_mode = MODE_CONVENTIONAL, sensor := active_mode = MODE_SENSOR, slow := slow,
            source_lidar := source_lidar, enable := enable, phase := pwm.phase, dt_s := step_s,
            period_s := PWM_PERIOD_S, dose_ok := dose_ok, dose_l_m3 := dose_l_m3, speed_mps := speed,
            capacity_lps := capacity);
  side_right(opt_present := presence_right.present AND NOT height_right_in.fault, height_m := height_right_in.value,
             lidar_mask := lidar_mask_right, lidar_areas := lidar_area_right, dist_m := dist,
             sensor_ahead_m := sensor_ahead_m, lidar_ahead_m := lidar_ahead_m, lead_on_m := lead_on, lead_off_m := lead_off,
             conventional := active_mode = MODE_CONVENTIONAL, sensor := active_mode = MODE_SENSOR, slow := slow,
             source_lidar := source_lidar, enable := enable, phase := pwm.phase, dt_s := step_s,
             period_s := PWM_PERIOD_S, dose_ok := dose_ok, dose_l_m3 := dose_l_m3, speed_mps := speed,
             capacity_lps := capacity);
  IF side_left.clamped OR side_right.clamped THEN alarms := alarms OR ALM_SETPOINT_CLAMPED; END_IF;
  IF side_left.overflow OR side_right.overflow THEN alarms := alarms OR ALM_QUEUE_OVERFLOW; END_IF;
  IF cmd_compensate = 1 AND (side_left.lead_limited OR side_right.lead_limited) THEN
    alarms := alarms OR ALM_LEAD_LIMITED;
  END_IF;
  (* the dose: the flow to compare next scan, the alarm, the speed it holds to *)
  target_lps := side_left.target_lps + side_right.target_lps;
  target_flow_lph := target_lps * 3600.0;
  short_timer(IN := dosing AND (side_left.dose_short OR side_right.dose_short), PT := SHORT_DELAY);
  IF short_timer.Q THEN alarms := alarms OR ALM_DOSE_SHORT; END_IF;
  IF NOT dosing THEN
    dose_max_speed_mps := 0.0;
  ELSIF side_left.max_speed_mps > 0.0 AND side_right.max_speed_mps > 0.0 THEN
    dose_max_speed_mps := MIN(side_left.max_speed_mps, side_right.max_speed_mps);
  ELSIF side_left.max_speed_mps > 0.0 OR side_right.max_speed_mps > 0.0 THEN
    dose_max_speed_mps := MAX(side_left.max_speed_mps, side_right.max_speed_mps);
  END_IF;
  valves_left := side_left.valves;
  valves_right := side_right.valves;
  pwm_shut_left := side_left.pwm_shut;
  pwm_shut_right := side_right.pwm_shut;
  main_valve := enable;
  lamp_left := valves_left <> 0;
  lamp_right := valves_right <> 0;
  valves := valves_left OR SHL(valves_right, RIGHT_VALVES_BIT);
  IF main_valve THEN valves := valves OR MAIN_VALVE_BIT; END_IF;

  (* --- flow: split between the sides by their targets, per mode --------- *)
  IF target_lps > 0.0 THEN
    share_left := side_left.target_lps / target_lps;
  ELSIF side_left.n_open + side_right.n_open > 0 THEN
    share_left := INT_TO_REAL(side_left.n_open) / INT_TO_REAL(side_left.n_open + side_right.n_open);
  END_IF;
  IF active_mode = MODE_SENSOR THEN
    last_sensor_mode := TRUE;
  ELSIF active_mode = MODE_CONVENTIONAL THEN
    last_sensor_mode := FALSE;
  END_IF;
  tot_conv_left(flow_lph := flow_lph * share_left, dt_s := step_s, run := NOT flow_in.fault AND NOT last_sensor_mode, total_l := totals.conv_left_l);
  tot_conv_right(flow_lph := flow_lph * (1.0 - share_left), dt_s := step_s, run := NOT flow_in.fault AND NOT last_sensor_mode, total_l := totals.conv_right_l);
  tot_sensor_left(flow_lph := flow_lph * share_left, dt_s := step_s, run := NOT flow_in.fault AND last_sensor_mode, total_l := totals.sensor_left_l);
  tot_sensor_right(flow_lph := flow_lph * (1.0 - share_left), dt_s := step_s, run := NOT flow_in.fault AND last_sensor_mode, total_l := totals.sensor_right_l);
  log_left_l := log_left_l + REAL_TO_LREAL(tot_conv_left.litres + tot_sensor_left.litres);
  log_right_l := log_right_l + REAL_TO_LREAL(tot_conv_right.litres + tot_sensor_right.litres);

  (* --- status, lamps, log ---------------------------------------------- *)
  status := 0;
  IF valves_left <> 0 OR valves_right <> 0 THEN status := status OR STS_SPRAYING; END_IF;
  IF guard.ok THEN status := status OR STS_PRESSURE_OK; END_IF;
  IF source_lidar THEN status := status OR STS_SOURCE_LIDAR; END_IF;
  IF hb.fresh THEN status := status OR STS_GATEWAY_FRESH; END_IF;
  IF NOT estop_ok THEN status := status OR STS_ESTOP; END_IF;
  IF slow THEN status := status OR STS_BELOW_MIN_SPEED; END_IF;
  IF main_switch THEN status := status OR STS_MAIN_SWITCH; END_IF;
  IF active_mode = MODE_SENSOR THEN status := status OR STS_MODE_SENSOR; END_IF;
  IF active_mode = MODE_CONVENTIONAL THEN status := status OR STS_MODE_CONV; END_IF;
  IF cmd_compensate = 1 THEN status := status OR STS_COMPENSATE; END_IF;
  alarm_lamp := alarms <> 0;
  heartbeat_out := heartbeat_out + 1;

  rec.flow_lph := flow_lph;
  rec.pressure_bar := pressure_bar;
  rec.left_l := LREAL_TO_REAL(log_left_l);
  rec.right_l := LREAL_TO_REAL(log_right_l);
  rec.valves := valves;
  rec.mode := active_mode;
  rec.alarms := alarms;
  flow_log(uptime_ms := clock.uptime_ms, period_ms := LOG_PERIOD_MS, rec := rec, req_seq := log_req_seq);
  log_head_seq := flow_log.head_seq;
  log_oldest_seq := flow_log.oldest_seq;
  log_win := flow_log.win;
  log_win_status := flow_log.win_status;
END_FUNCTION_BLOCK
