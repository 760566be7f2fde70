"""The planner's workflow around a solve: from a DEM to an instance, from a verified plan to the field.

``make_instance`` (a DEM and positions → an instance file, checked against the model),
``simplify`` (a plan's flights by hidden chords), ``terrain_frame`` (the path an autopilot
holding height above ground flies), ``export`` (ground-station missions), ``nofly`` (the
exposed ground as geofence polygons) and ``plot`` (maps and the 3D view).  It sits above the
model and the verifier: every file it writes is of a plan the verifier accepted.
"""
