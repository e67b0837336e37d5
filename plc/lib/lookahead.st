(* FB_LookAhead: a distance-based queue between a canopy sensor and the
   nozzles. The sensor rides ahead_m in front of the nozzles, so what it
   sees now must reach the valves when the nozzles have travelled ahead_m
   further. Each change of the sensed section mask is queued with the
   odometer reading; a queued change is applied when the odometer has
   moved on by ahead_m - lead, where lead is how far the sprayer travels
   while a valve opens (lead_on_m) or closes (lead_off_m), so the spray
   edge lands on the canopy edge. Being shifted by distance, not by time,
   a change of speed does not move the edges. A lead longer than ahead_m
   cannot be honoured (the sensor has not seen that far): it is limited to
   ahead_m and lead_limited says so. The per-section values seen with the
   canopy (the LiDAR's canopy cross-sections) travel in the same queue, so
   each section doses the canopy in front of its nozzle, not the canopy the
   sensor sees now. *)
FUNCTION_BLOCK FB_LookAhead
  VAR_INPUT
    mask_in : WORD;                (* sections the sensor sees canopy for *)
    dist_m : REAL;                 (* distance travelled since the previous call, m *)
    ahead_m : REAL;                (* sensor ahead of the nozzles, m *)
    lead_on_m : REAL;              (* open this far before the canopy edge, m *)
    lead_off_m : REAL;             (* close this far before the canopy end, m *)
    rates_in : T_SectionRates;     (* value per section with that canopy (any unit) *)
    n_sections : INT := 5;         (* sections in use (rates compared 1..n_sections) *)
    with_rates : BOOL := TRUE;     (* FALSE: rates are not queued (a presence-only sensor) *)
    rate_step : REAL := 2.0;       (* a change of a value smaller than this is not queued, its unit *)
  END_VAR
  VAR_OUTPUT
    mask_out : WORD;               (* sections to open at the nozzles *)
    rates_out : T_SectionRates;    (* the values of the canopy at the opening look-point *)
    overflow : BOOL;               (* queue was full: changes merged into the newest entry *)
    lead_limited : BOOL;           (* a lead longer than ahead_m was cut to ahead_m *)
  END_VAR
  VAR CONSTANT
    QLEN : INT := 128;
    EPS_M : LREAL := 0.0001;       (* float32 steps must not cost a whole scan *)
    RATE_SECTIONS : INT := 5;      (* T_SectionRates' upper bound (types.st): MatIEC has no UPPER_BOUND *)
  END_VAR
  VAR
    odo : LREAL;                   (* odometer, m *)
    q_pos : ARRAY [0..127] OF LREAL;  (* odometer at the sensed change *)
    q_mask : ARRAY [0..127] OF WORD;  (* mask from that point on *)
    q_rates : ARRAY [0..127] OF T_RatesEntry;  (* rates from that point on *)
    base_rates : T_SectionRates;   (* rates in force before the oldest entry *)
    last_rates : T_SectionRates;
    r_on : INT;                    (* queue index of the rates under the opening look-point, -1 = base *)
    changed : BOOL;
    k : INT;
    head : INT;                    (* oldest entry *)
    count : INT;
    base : WORD;                   (* mask in force before the oldest entry *)
    last_in : WORD;
    tail : INT;
    ahead : REAL;
    lead_on : REAL;
    lead_off : REAL;
    x_on : LREAL;
    x_off : LREAL;
    x_min : LREAL;
    m_on : WORD;
    m_off : WORD;
    prev_on : WORD;                (* m_on and m_off of the previous call, for their edges *)
    prev_off : WORD;
    i : INT;
    idx : INT;
  END_VAR

  (* negative or NaN distances never move the odometer backwards *)
  IF dist_m > 0.0 THEN
    odo := odo + REAL_TO_LREAL(dist_m);
  END_IF;
  (* sanitise the geometry: NaN fails every comparison and becomes 0 *)
  ahead := 0.0;
  IF ahead_m > 0.0 THEN ahead := ahead_m; END_IF;
  lead_on := 0.0;
  IF lead_on_m > 0.0 THEN lead_on := lead_on_m; END_IF;
  lead_off := 0.0;
  IF lead_off_m > 0.0 THEN lead_off := lead_off_m; END_IF;
  lead_limited := lead_on > ahead OR lead_off > ahead;
  lead_on := MIN(lead_on, ahead);
  lead_off := MIN(lead_off, ahead);

  (* queue a change of the sensed mask or of a rate *)
  changed := mask_in <> last_in;
  IF with_rates THEN
    FOR k := 1 TO LIMIT(1, n_sections, RATE_SECTIONS) DO
      IF ABS(rates_in[k] - last_rates[k]) > rate_step THEN
        changed := TRUE;
      END_IF;
    END_FOR;
  END_IF;
  IF changed THEN
    last_in := mask_in;
    last_rates := rates_in;
    IF count < QLEN THEN
      tail := (head + count) MOD QLEN;
      q_pos[tail] := odo;
      q_mask[tail] := mask_in;
      q_rates[tail].rates := rates_in;
      count := count + 1;
      overflow := FALSE;
    ELSE
      (* full: the newest entry takes the latest values, so the final state stays right *)
      tail := (head + count - 1) MOD QLEN;
      q_mask[tail] := mask_in;
      q_rates[tail].rates := rates_in;
      overflow := TRUE;
    END_IF;
  END_IF;

  (* the sensed masks now under the opening and the closing look-points *)
  x_on := odo - REAL_TO_LREAL(ahead - lead_on) + EPS_M;
  x_off := odo - REAL_TO_LREAL(ahead - lead_off) + EPS_M;
  m_on := base;
  m_off := base;
  r_on := -1;
  FOR i := 0 TO count - 1 DO
    idx := (head + i) MOD QLEN;
    IF q_pos[idx] > x_on AND q_pos[idx] > x_off THEN
      EXIT;
    END_IF;
    IF q_pos[idx] <= x_on THEN
      m_on := q_mask[idx];
      r_on := idx;
    END_IF;
    IF q_pos[idx] <= x_off THEN m_off := q_mask[idx]; END_IF;
  END_FOR;
  IF with_rates THEN
    IF r_on >= 0 THEN
      rates_out := q_rates[r_on].rates;
    ELSE
      rates_out := base_rates;
    END_IF;
  END_IF;
  (* a section opens when canopy reaches the opening look-point and closes when its end
     reaches the closing look-point: edges, not levels, because with different leads the
     two look-points disagree for a while at each edge (a level rule would chatter) *)
  mask_out := (mask_out OR (m_on AND NOT prev_on)) AND NOT (prev_off AND NOT m_off);
  prev_on := m_on;
  prev_off := m_off;

  (* entries behind both look-points are history: fold them into base *)
  x_min := MIN(x_on, x_off);
  WHILE count > 0 AND q_pos[head] <= x_min DO
    base := q_mask[head];
    base_rates := q_rates[head].rates;
    head := (head + 1) MOD QLEN;
    count := count - 1;
  END_WHILE;
END_FUNCTION_BLOCK
