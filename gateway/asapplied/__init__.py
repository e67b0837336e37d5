"""What each tree received: a spray pass's measured output attributed to the trees
(per tree, per section, litres per m3 of canopy) and written as the as-applied map
(GeoJSON, PNG, ISO 11783-10 TaskData)."""
