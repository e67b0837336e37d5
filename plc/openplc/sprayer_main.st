(* OpenPLC wrapper of the sprayer: the located variables that form the I/O
   list and the Modbus exchange map, and the task. It holds no logic: every
   decision is FB_Sprayer's (plc/lib). This file is the one place that
   declares the PLC's addresses; `sprayer plc build` derives the map file,
   the S7-1200 exchange DB and the README tables from it. Each section's
   solenoid, PWM nozzle drive and canopy cross-section is its own address in the exchange map, so
   the section count shows here as those points.
   Modbus (OpenPLC): %IX discrete inputs, %QX coils, %IW input registers,
   %MW holding 1024+n, %MD holding 2048+2n (high word first), %ML 4096+4n. *)
PROGRAM sprayer_main
  (* --- hardware inputs --- *)
  VAR
    di_main_switch AT %IX0.0 : BOOL;      (* operator main spray switch *)
    di_estop_ok AT %IX0.1 : BOOL;         (* emergency-stop chain healthy (NC), FALSE = stop *)
    di_mode_sensor AT %IX0.2 : BOOL;      (* mode switch: TRUE = SENSOR *)
    ai_pressure AT %IW0 : UINT;           (* pressure transmitter 4-20 mA = 0-10 bar *)
    ai_flow AT %IW1 : UINT;               (* flowmeter 4-20 mA = 0-1000 l/h *)
    ai_optical_left AT %IW2 : UINT;       (* optical canopy sensor left, 0-10 V = 0-3 m *)
    ai_optical_right AT %IW3 : UINT;      (* optical canopy sensor right, 0-10 V = 0-3 m *)
    ai_height_left AT %IW4 : UINT;        (* laser canopy height left, 0-10 V = 0-5 m *)
    ai_height_right AT %IW5 : UINT;       (* laser canopy height right, 0-10 V = 0-5 m *)
  END_VAR
  (* --- hardware outputs --- *)
  VAR
    do_sec_left_1 AT %QX0.0 : BOOL;       (* solenoid left section 1 (lowest) *)
    do_sec_left_2 AT %QX0.1 : BOOL;       (* solenoid left section 2 *)
    do_sec_left_3 AT %QX0.2 : BOOL;       (* solenoid left section 3 *)
    do_sec_left_4 AT %QX0.3 : BOOL;       (* solenoid left section 4 *)
    do_sec_left_5 AT %QX0.4 : BOOL;       (* solenoid left section 5 (highest) *)
    do_sec_right_1 AT %QX1.0 : BOOL;      (* solenoid right section 1 (lowest) *)
    do_sec_right_2 AT %QX1.1 : BOOL;      (* solenoid right section 2 *)
    do_sec_right_3 AT %QX1.2 : BOOL;      (* solenoid right section 3 *)
    do_sec_right_4 AT %QX1.3 : BOOL;      (* solenoid right section 4 *)
    do_sec_right_5 AT %QX1.4 : BOOL;      (* solenoid right section 5 (highest) *)
    do_main_valve AT %QX2.0 : BOOL;       (* main valve *)
    do_lamp_left AT %QX2.1 : BOOL;        (* guide lamp: a left section sprays *)
    do_lamp_right AT %QX2.2 : BOOL;       (* guide lamp: a right section sprays *)
    do_alarm AT %QX2.3 : BOOL;            (* alarm lamp *)
    do_pwm_left_1 AT %QX3.0 : BOOL;       (* PWM nozzle solenoids left section 1, TRUE = shut (off-phase) *)
    do_pwm_left_2 AT %QX3.1 : BOOL;       (* PWM nozzle solenoids left section 2 *)
    do_pwm_left_3 AT %QX3.2 : BOOL;       (* PWM nozzle solenoids left section 3 *)
    do_pwm_left_4 AT %QX3.3 : BOOL;       (* PWM nozzle solenoids left section 4 *)
    do_pwm_left_5 AT %QX3.4 : BOOL;       (* PWM nozzle solenoids left section 5 *)
    do_pwm_right_1 AT %QX4.0 : BOOL;      (* PWM nozzle solenoids right section 1, TRUE = shut (off-phase) *)
    do_pwm_right_2 AT %QX4.1 : BOOL;      (* PWM nozzle solenoids right section 2 *)
    do_pwm_right_3 AT %QX4.2 : BOOL;      (* PWM nozzle solenoids right section 3 *)
    do_pwm_right_4 AT %QX4.3 : BOOL;      (* PWM nozzle solenoids right section 4 *)
    do_pwm_right_5 AT %QX4.4 : BOOL;      (* PWM nozzle solenoids right section 5 *)
  END_VAR
  (* --- commands and setpoints from the gateway / HMI --- *)
  VAR
    cmd_mode AT %MW0 : INT;               (* 0 OFF, 1 CONVENTIONAL, 2 SENSOR *)
    cmd_source AT %MW1 : INT;             (* 0 AUTO (LiDAR while fresh), 1 OPTICAL only, 2 MAP (tree map while fresh) *)
    cmd_compensate AT %MW2 : INT;         (* 1 = look-ahead compensation of valve delays *)
    gw_heartbeat AT %MW3 : UINT;          (* gateway heartbeat, changed at least every 100 ms *)
    lidar_mask_left AT %MW4 : WORD;       (* LiDAR canopy per left section, bit k-1 = section k *)
    lidar_mask_right AT %MW5 : WORD;      (* LiDAR canopy per right section *)
    cmd_speed_mps AT %MD0 : REAL;         (* ground speed from GNSS, m/s *)
    cfg_sensor_ahead_m AT %MD1 : REAL;    (* optical sensors ahead of the nozzles, m *)
    cfg_lidar_ahead_m AT %MD2 : REAL;     (* LiDAR data reference ahead of the nozzles, m *)
    cfg_valve_open_s AT %MD3 : REAL;      (* delay from valve command to spray, s *)
    cfg_valve_close_s AT %MD4 : REAL;     (* delay from valve command to spray stop, s *)
    log_req_seq AT %MD5 : UDINT;          (* flow-log record wanted by the gateway *)
    lidar_area_left_1 AT %MD6 : REAL;     (* LiDAR canopy cross-section left section 1, m2 *)
    lidar_area_left_2 AT %MD7 : REAL;     (* LiDAR canopy cross-section left section 2, m2 *)
    lidar_area_left_3 AT %MD8 : REAL;     (* LiDAR canopy cross-section left section 3, m2 *)
    lidar_area_left_4 AT %MD9 : REAL;     (* LiDAR canopy cross-section left section 4, m2 *)
    lidar_area_left_5 AT %MD10 : REAL;    (* LiDAR canopy cross-section left section 5, m2 *)
    lidar_area_right_1 AT %MD11 : REAL;   (* LiDAR canopy cross-section right section 1, m2 *)
    lidar_area_right_2 AT %MD12 : REAL;   (* LiDAR canopy cross-section right section 2, m2 *)
    lidar_area_right_3 AT %MD13 : REAL;   (* LiDAR canopy cross-section right section 3, m2 *)
    lidar_area_right_4 AT %MD14 : REAL;   (* LiDAR canopy cross-section right section 4, m2 *)
    lidar_area_right_5 AT %MD15 : REAL;   (* LiDAR canopy cross-section right section 5, m2 *)
    (* settings: in %MD, which OpenPLC's persistent storage keeps (VAR RETAIN it does not) *)
    cfg_dose_l_m3 AT %MD16 : REAL;        (* dose, litres per m3 of canopy *)
    cfg_nozzle_flow_lps AT %MD17 : REAL;  (* one section's nozzles at cfg_nozzle_ref_bar, l/s *)
    cfg_nozzle_ref_bar AT %MD18 : REAL;   (* the pressure of that chart flow, bar *)
  END_VAR
  (* --- status read back by the gateway / HMI --- *)
  VAR
    st_version AT %MW10 : UINT;           (* program version, 16#0100 = 1.0 *)
    st_heartbeat AT %MW11 : UINT;         (* PLC heartbeat, +1 every scan *)
    st_status AT %MW12 : WORD;            (* status bits (FB_Sprayer STS_) *)
    st_alarms AT %MW13 : WORD;            (* alarm bits (FB_Sprayer ALM_) *)
    st_mode AT %MW14 : INT;               (* active mode: 0 OFF, 1 CONVENTIONAL, 2 SENSOR *)
    st_valves AT %MW15 : WORD;            (* valves: bits 0-4 left, 8-12 right, 15 main *)
    st_build_id AT %MD34 : UDINT;         (* build id: hash of the ST, the exchange map's build_id *)
    (* the totals again as REAL: OpenPLC's S7 server declares DB1008 (%ML) but serves only
       DB1002 and DB1004, so an S7 client reads these; Modbus and the S7-1200 serve %ML too *)
    st_tot_conv_left_l AT %MD35 : REAL;   (* litres, conventional mode, left (REAL copy of tot_conv_left_l) *)
    st_tot_conv_right_l AT %MD36 : REAL;  (* litres, conventional mode, right (REAL copy of tot_conv_right_l) *)
    st_tot_sensor_left_l AT %MD37 : REAL; (* litres, sensor mode, left (REAL copy of tot_sensor_left_l) *)
    st_tot_sensor_right_l AT %MD38 : REAL; (* litres, sensor mode, right (REAL copy of tot_sensor_right_l) *)
    st_trim AT %MD39 : REAL;              (* flowmeter trim: real / charted nozzle capacity *)
    st_target_flow_lph AT %MD40 : REAL;   (* flow the open sections should give, l/h *)
    st_max_speed_mps AT %MD41 : REAL;     (* highest speed at which the dose can be held, m/s, 0 = not dosing *)
    st_pressure_bar AT %MD20 : REAL;      (* supply pressure, bar *)
    st_flow_lph AT %MD21 : REAL;          (* flow, l/h *)
    (* the flow-log window: %MD22-%MD33 in one block, so one request reads it whole *)
    log_head_seq AT %MD22 : UDINT;        (* newest flow-log record *)
    log_oldest_seq AT %MD23 : UDINT;      (* oldest flow-log record still held *)
    log_win_seq AT %MD24 : UDINT;         (* the request this window answers *)
    log_win_status AT %MD25 : DINT;       (* 0 none asked, 1 valid, 2 overwritten (gap), 3 not yet *)
    log_win_time_ms AT %MD26 : UDINT;     (* log record: PLC uptime, ms *)
    log_win_flow_lph AT %MD27 : REAL;     (* log record: flow, l/h *)
    log_win_pressure_bar AT %MD28 : REAL; (* log record: pressure, bar *)
    log_win_left_l AT %MD29 : REAL;       (* log record: litres left since start-up *)
    log_win_right_l AT %MD30 : REAL;      (* log record: litres right since start-up *)
    log_win_valves AT %MD31 : UDINT;      (* log record: valves, bits as st_valves *)
    log_win_mode AT %MD32 : DINT;         (* log record: active mode *)
    log_win_alarms AT %MD33 : UDINT;      (* log record: alarm bits *)
  END_VAR
  (* --- totals: %ML is what OpenPLC persists across a power cycle --- *)
  VAR
    tot_conv_left_l AT %ML0 : LREAL;      (* litres, conventional mode, left *)
    tot_conv_right_l AT %ML1 : LREAL;     (* litres, conventional mode, right *)
    tot_sensor_left_l AT %ML2 : LREAL;    (* litres, sensor mode, left *)
    tot_sensor_right_l AT %ML3 : LREAL;   (* litres, sensor mode, right *)
  END_VAR
  VAR CONSTANT
    PROGRAM_VERSION : UINT := 16#0100;
    BUILD_ID : UDINT := 16#45050754;      (* written by `sprayer plc build`: a hash of the ST with this literal as 0 *)
    (* the analog scaling of OpenPLC's 16-bit inputs, in counts; `sprayer plc build` writes
       the S7-1200's for that target (sprayer/plcbuild/scl.py, S7_ANALOG_SCALING) *)
    ADC_AT_4MA : REAL := 10922.5;         (* current input over 0-24 mA: 4 mA *)
    ADC_AT_20MA : REAL := 54612.5;        (* 20 mA; room to see NE43 faults above 21 mA *)
    ADC_420_FAULT_LOW : REAL := 9830.25;  (* 3.6 mA, NE43 *)
    ADC_420_FAULT_HIGH : REAL := 57343.125; (* 21 mA, NE43 *)
    ADC_AT_10V : REAL := 65535.0;         (* voltage input over 0-10 V: 10 V *)
    ADC_VOLT_FAULT_HIGH : REAL := 65535.0; (* the whole 16-bit range is a reading *)
  END_VAR
  VAR
    sprayer : FB_Sprayer;
    areas_left : T_SectionRates;
    areas_right : T_SectionRates;
    totals : T_Totals;
  END_VAR

  (* inputs to the block *)
  areas_left[1] := lidar_area_left_1;
  areas_left[2] := lidar_area_left_2;
  areas_left[3] := lidar_area_left_3;
  areas_left[4] := lidar_area_left_4;
  areas_left[5] := lidar_area_left_5;
  areas_right[1] := lidar_area_right_1;
  areas_right[2] := lidar_area_right_2;
  areas_right[3] := lidar_area_right_3;
  areas_right[4] := lidar_area_right_4;
  areas_right[5] := lidar_area_right_5;
  totals.conv_left_l := tot_conv_left_l;
  totals.conv_right_l := tot_conv_right_l;
  totals.sensor_left_l := tot_sensor_left_l;
  totals.sensor_right_l := tot_sensor_right_l;

  sprayer(main_switch := di_main_switch, estop_ok := di_estop_ok, mode_switch_sensor := di_mode_sensor,
          pressure_raw := UINT_TO_DINT(ai_pressure), flow_raw := UINT_TO_DINT(ai_flow),
          optical_left_raw := UINT_TO_DINT(ai_optical_left), optical_right_raw := UINT_TO_DINT(ai_optical_right),
          height_left_raw := UINT_TO_DINT(ai_height_left), height_right_raw := UINT_TO_DINT(ai_height_right),
          raw_at_4ma := ADC_AT_4MA, raw_at_20ma := ADC_AT_20MA,
          raw_420_fault_low := ADC_420_FAULT_LOW, raw_420_fault_high := ADC_420_FAULT_HIGH,
          raw_at_10v := ADC_AT_10V, raw_volt_fault_high := ADC_VOLT_FAULT_HIGH,
          cmd_mode := cmd_mode, cmd_source := cmd_source, cmd_compensate := cmd_compensate,
          gw_heartbeat := gw_heartbeat, speed_mps := cmd_speed_mps,
          lidar_mask_left := lidar_mask_left, lidar_mask_right := lidar_mask_right,
          lidar_area_left := areas_left, lidar_area_right := areas_right,
          dose_l_m3 := cfg_dose_l_m3, nozzle_flow_lps := cfg_nozzle_flow_lps, nozzle_ref_bar := cfg_nozzle_ref_bar,
          sensor_ahead_m := cfg_sensor_ahead_m, lidar_ahead_m := cfg_lidar_ahead_m,
          valve_open_s := cfg_valve_open_s, valve_close_s := cfg_valve_close_s,
          log_req_seq := log_req_seq, totals := totals);

  (* outputs of the block *)
  tot_conv_left_l := totals.conv_left_l;
  tot_conv_right_l := totals.conv_right_l;
  tot_sensor_left_l := totals.sensor_left_l;
  tot_sensor_right_l := totals.sensor_right_l;
  st_tot_conv_left_l := LREAL_TO_REAL(tot_conv_left_l);
  st_tot_conv_right_l := LREAL_TO_REAL(tot_conv_right_l);
  st_tot_sensor_left_l := LREAL_TO_REAL(tot_sensor_left_l);
  st_tot_sensor_right_l := LREAL_TO_REAL(tot_sensor_right_l);
  do_sec_left_1 := (sprayer.valves_left AND 16#0001) <> 0;
  do_sec_left_2 := (sprayer.valves_left AND 16#0002) <> 0;
  do_sec_left_3 := (sprayer.valves_left AND 16#0004) <> 0;
  do_sec_left_4 := (sprayer.valves_left AND 16#0008) <> 0;
  do_sec_left_5 := (sprayer.valves_left AND 16#0010) <> 0;
  do_sec_right_1 := (sprayer.valves_right AND 16#0001) <> 0;
  do_sec_right_2 := (sprayer.valves_right AND 16#0002) <> 0;
  do_sec_right_3 := (sprayer.valves_right AND 16#0004) <> 0;
  do_sec_right_4 := (sprayer.valves_right AND 16#0008) <> 0;
  do_sec_right_5 := (sprayer.valves_right AND 16#0010) <> 0;
  do_pwm_left_1 := (sprayer.pwm_shut_left AND 16#0001) <> 0;
  do_pwm_left_2 := (sprayer.pwm_shut_left AND 16#0002) <> 0;
  do_pwm_left_3 := (sprayer.pwm_shut_left AND 16#0004) <> 0;
  do_pwm_left_4 := (sprayer.pwm_shut_left AND 16#0008) <> 0;
  do_pwm_left_5 := (sprayer.pwm_shut_left AND 16#0010) <> 0;
  do_pwm_right_1 := (sprayer.pwm_shut_right AND 16#0001) <> 0;
  do_pwm_right_2 := (sprayer.pwm_shut_right AND 16#0002) <> 0;
  do_pwm_right_3 := (sprayer.pwm_shut_right AND 16#0004) <> 0;
  do_pwm_right_4 := (sprayer.pwm_shut_right AND 16#0008) <> 0;
  do_pwm_right_5 := (sprayer.pwm_shut_right AND 16#0010) <> 0;
  do_main_valve := sprayer.main_valve;
  do_lamp_left := sprayer.lamp_left;
  do_lamp_right := sprayer.lamp_right;
  do_alarm := sprayer.alarm_lamp;
  st_version := PROGRAM_VERSION;
  st_build_id := BUILD_ID;
  st_heartbeat := sprayer.heartbeat_out;
  st_status := sprayer.status;
  st_alarms := sprayer.alarms;
  st_mode := sprayer.active_mode;
  st_valves := sprayer.valves;
  st_pressure_bar := sprayer.pressure_bar;
  st_flow_lph := sprayer.flow_lph;
  st_trim := sprayer.trim_factor;
  st_target_flow_lph := sprayer.target_flow_lph;
  st_max_speed_mps := sprayer.dose_max_speed_mps;
  log_head_seq := sprayer.log_head_seq;
  log_oldest_seq := sprayer.log_oldest_seq;
  log_win_status := INT_TO_DINT(sprayer.log_win_status);
  log_win_seq := sprayer.log_win.seq;
  log_win_time_ms := sprayer.log_win.time_ms;
  log_win_flow_lph := sprayer.log_win.flow_lph;
  log_win_pressure_bar := sprayer.log_win.pressure_bar;
  log_win_left_l := sprayer.log_win.left_l;
  log_win_right_l := sprayer.log_win.right_l;
  log_win_valves := WORD_TO_UDINT(sprayer.log_win.valves);
  log_win_mode := INT_TO_DINT(sprayer.log_win.mode);
  log_win_alarms := WORD_TO_UDINT(sprayer.log_win.alarms);
END_PROGRAM

CONFIGURATION Config0
  RESOURCE Res0 ON PLC
    TASK main_task(INTERVAL := T#10ms, PRIORITY := 0);
    PROGRAM instance0 WITH main_task : sprayer_main;
  END_RESOURCE
END_CONFIGURATION
