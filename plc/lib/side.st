(* FB_Side: the valve decisions of one side of the boom, written once for
   both sides. The optical sensor's canopy becomes a section mask by the
   canopy height; the LiDAR's canopy cross-sections are clamped to 0 ..
   MAX_AREA_M2; the optical and the LiDAR data each go through their
   look-ahead queue (both run every scan so a source switch finds its queue
   current). The side asks for every section in CONVENTIONAL and for the
   followed source's queued canopy in SENSOR (none below the minimum speed);
   a section asked for opens its section valve while the interlock chain
   allows. Following the LiDAR with a valid dose, each open section is
   dosed: flow = dose x its queued canopy cross-section x ground speed,
   made into PWM duty of its nozzles with their (trimmed) capacity at the
   measured pressure, and the nozzle solenoids shut whenever the section is
   closed; otherwise the nozzles stay open and the section valve alone acts. *)
FUNCTION_BLOCK FB_Side
  VAR_INPUT
    opt_present : BOOL;            (* the optical sensor sees canopy and the height reading is good *)
    height_m : REAL;               (* canopy-top height, m *)
    lidar_mask : WORD;             (* LiDAR: canopy per section (bit k-1 = section k) *)
    lidar_areas : T_SectionRates;  (* LiDAR canopy cross-section per section band, m2 *)
    dist_m : REAL;                 (* distance travelled since the previous scan, m *)
    sensor_ahead_m : REAL;         (* optical sensor ahead of the nozzles, m *)
    lidar_ahead_m : REAL;          (* LiDAR data reference ahead of the nozzles, m *)
    lead_on_m : REAL;              (* open this far before the canopy edge, m *)
    lead_off_m : REAL;             (* close this far before the canopy end, m *)
    conventional : BOOL;           (* CONVENTIONAL mode: every section *)
    sensor : BOOL;                 (* SENSOR mode: the sections follow the canopy *)
    slow : BOOL;                   (* below the minimum speed: SENSOR opens nothing *)
    source_lidar : BOOL;           (* SENSOR follows the LiDAR data, else the optical sensor *)
    enable : BOOL;                 (* the interlock chain is whole *)
    phase : REAL;                  (* the shared PWM clock, 0..1 *)
    dt_s : REAL;                   (* scan time, s *)
    period_s : REAL := 0.1;        (* PWM period, s *)
    dose_ok : BOOL;                (* dose_l_m3 is a valid dose: the dose law runs *)
    dose_l_m3 : REAL;              (* litres per m3 of canopy *)
    speed_mps : REAL;              (* ground speed, m/s *)
    capacity_lps : REAL;           (* one section's nozzles fully open at the measured pressure, trimmed, l/s *)
  END_VAR
  VAR_OUTPUT
    valves : WORD;                 (* section solenoids, bit k-1 = section k *)
    pwm_shut : WORD;               (* nozzle solenoids held shut: the off-phase of a section's pulse *)
    n_open : INT;                  (* sections open this scan *)
    target_lps : REAL;             (* flow the open sections should give, l/s *)
    dose_short : BOOL;             (* an open section needs more than its nozzles give *)
    max_speed_mps : REAL;          (* highest speed at which every open section holds the dose, 0 = none dosed *)
    clamped : BOOL;                (* a LiDAR canopy cross-section was out of 0 .. MAX_AREA_M2 *)
    overflow : BOOL;               (* a look-ahead queue was full *)
    lead_limited : BOOL;           (* the followed source's queue cut a lead to its look-ahead *)
  END_VAR
  VAR CONSTANT
    (* the boom's section count; T_SectionRates' bound (types.st) must equal it *)
    NUM_SECTIONS : INT := 5;
    MAX_AREA_M2 : REAL := 3.0;     (* a section band (0.6 m) 5 m deep: more is not canopy *)
    AREA_STEP_M2 : REAL := 0.005;  (* a smaller change of a cross-section is not queued *)
    SHORT_DUTY : REAL := 2.0;      (* the duty of a section whose nozzles give nothing *)
    BOOM_BASE_M : REAL := 0.5;     (* bottom of section 1 (seed 001: boom at 0.5 m) *)
    SECTION_PITCH_M : REAL := 0.6;
    SECTION_OVERLAP_M : REAL := 0.1;
  END_VAR
  VAR
    q_opt : FB_LookAhead;
    q_lidar : FB_LookAhead;
    opt_mask : WORD;
    all_sections : WORD;           (* bits 0 .. NUM_SECTIONS-1 *)
    areas : T_SectionRates;        (* LiDAR cross-sections after clamping, m2 *)
    duties : T_SectionRates;       (* PWM duty per section, 0..1 (more: the dose cannot be held) *)
    bank : FB_PwmBank;
    want : WORD;                   (* sections asked for *)
    area : REAL;
    duty : REAL;
    need : REAL;                   (* flow a section's canopy needs, l/s *)
    dosing : BOOL;
    bit : WORD;
    k : INT;
  END_VAR

  all_sections := NOT SHL(WORD#16#FFFF, NUM_SECTIONS);
  opt_mask := 0;
  IF opt_present THEN
    opt_mask := FC_HeightMask(height_m := height_m, n_sections := NUM_SECTIONS,
                              base_m := BOOM_BASE_M, pitch_m := SECTION_PITCH_M, overlap_m := SECTION_OVERLAP_M);
  END_IF;
  (* clamp what is out of range (NaN fails both tests and becomes 0) *)
  clamped := FALSE;
  FOR k := 1 TO NUM_SECTIONS DO
    area := lidar_areas[k];
    IF NOT (area >= 0.0 AND area <= MAX_AREA_M2) THEN
      clamped := TRUE;
      IF area > MAX_AREA_M2 THEN area := MAX_AREA_M2; ELSE area := 0.0; END_IF;
    END_IF;
    areas[k] := area;
  END_FOR;
  q_opt(mask_in := opt_mask, dist_m := dist_m, ahead_m := sensor_ahead_m, lead_on_m := lead_on_m,
        lead_off_m := lead_off_m, with_rates := FALSE);
  q_lidar(mask_in := lidar_mask AND all_sections, dist_m := dist_m, ahead_m := lidar_ahead_m,
          lead_on_m := lead_on_m, lead_off_m := lead_off_m, rates_in := areas, n_sections := NUM_SECTIONS,
          rate_step := AREA_STEP_M2);
  overflow := q_opt.overflow OR q_lidar.overflow;
  lead_limited := (source_lidar AND q_lidar.lead_limited) OR (NOT source_lidar AND q_opt.lead_limited);

  IF conventional THEN
    want := all_sections;
  ELSIF sensor AND NOT slow THEN
    IF source_lidar THEN
      want := q_lidar.mask_out;
    ELSE
      want := q_opt.mask_out;
    END_IF;
  ELSE
    want := 0;
  END_IF;

  (* each section: its valve, and its duty by the dose law *)
  dosing := sensor AND source_lidar AND dose_ok;
  valves := 0;
  n_open := 0;
  target_lps := 0.0;
  dose_short := FALSE;
  max_speed_mps := 0.0;
  FOR k := 1 TO NUM_SECTIONS DO
    bit := SHL(WORD#1, k - 1);
    duty := 1.0;
    IF dosing THEN
      need := dose_l_m3 * q_lidar.rates_out[k] * speed_mps;
      IF capacity_lps > 0.0 THEN
        duty := need / capacity_lps;
      ELSIF need > 0.0 THEN
        duty := SHORT_DUTY;
      ELSE
        duty := 0.0;
      END_IF;
    END_IF;
    duties[k] := duty;
    IF enable AND (want AND bit) <> 0 THEN
      valves := valves OR bit;
      n_open := n_open + 1;
      target_lps := target_lps + MIN(duty, 1.0) * MAX(capacity_lps, 0.0);
      IF dosing AND q_lidar.rates_out[k] > 0.0 THEN
        dose_short := dose_short OR duty > 1.0;
        (* the speed at which this section's duty would reach 1 *)
        need := capacity_lps / (dose_l_m3 * q_lidar.rates_out[k]);
        IF max_speed_mps <= 0.0 OR need < max_speed_mps THEN max_speed_mps := MAX(need, 0.0); END_IF;
      END_IF;
    END_IF;
  END_FOR;
  bank(want := valves, duty := duties, n_sections := NUM_SECTIONS, phase := phase, dt_s := dt_s, period_s := period_s);
  (* dosing, the nozzle solenoids are the fast shut-off: shut whenever their section is closed,
     so the pipe's residual pressure does not spray the gap; otherwise they are only pulsed *)
  IF dosing THEN
    pwm_shut := all_sections AND NOT bank.open_mask;
  ELSE
    pwm_shut := valves AND NOT bank.open_mask;
  END_IF;
END_FUNCTION_BLOCK
