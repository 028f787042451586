"""auv_sim: the AUV truth simulator (kinematics, manoeuvre cases, pinger, depth sensor, modem)."""
