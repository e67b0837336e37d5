(* FB_OpticalPresence: canopy present in front of an optical distance
   sensor. The canopy is there when the measured distance is inside the
   window near_m..far_on_m; it stays there until the distance exceeds
   far_off_m (hysteresis against leaves fluttering at the edge). A sensor
   fault always reads as no canopy: a fault never opens a valve. *)
FUNCTION_BLOCK FB_OpticalPresence
  VAR_INPUT
    distance_m : REAL;             (* measured distance to the nearest object, m *)
    sensor_fault : BOOL;
    near_m : REAL := 0.2;          (* closer than this is not canopy (sensor's dead zone) *)
    far_on_m : REAL := 2.5;        (* canopy appears when closer than this *)
    far_off_m : REAL := 2.7;       (* canopy disappears when farther than this *)
  END_VAR
  VAR_OUTPUT
    present : BOOL;
  END_VAR

  IF sensor_fault OR distance_m < near_m THEN
    present := FALSE;
  ELSIF distance_m <= far_on_m THEN
    present := TRUE;
  ELSIF distance_m > far_off_m THEN
    present := FALSE;
  END_IF;
  (* between far_on_m and far_off_m the previous state holds *)
END_FUNCTION_BLOCK
