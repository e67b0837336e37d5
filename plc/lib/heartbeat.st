(* FB_Heartbeat: is the gateway alive? The gateway changes its heartbeat
   word at least every 100 ms; if the word has not changed for TIMEOUT the
   link is stale. It starts stale: a heartbeat never seen is not fresh. *)
FUNCTION_BLOCK FB_Heartbeat
  VAR_INPUT
    counter : UINT;                (* heartbeat word written by the gateway *)
  END_VAR
  VAR_OUTPUT
    fresh : BOOL;
  END_VAR
  VAR CONSTANT
    TIMEOUT : TIME := T#300ms;     (* with a 100 ms writer: fallback well within 0.5 s *)
  END_VAR
  VAR
    last : UINT;
    seen : BOOL;                   (* a first value has been latched *)
    changed : BOOL;
    quiet : TON;
  END_VAR

  (* the first value read is only a reference: it proves nothing by itself *)
  IF NOT seen THEN
    last := counter;
    seen := TRUE;
  END_IF;
  changed := counter <> last;
  last := counter;
  (* time since the last change *)
  quiet(IN := NOT changed, PT := TIMEOUT);
  IF changed THEN
    fresh := TRUE;
  ELSIF quiet.Q THEN
    fresh := FALSE;
  END_IF;
END_FUNCTION_BLOCK
