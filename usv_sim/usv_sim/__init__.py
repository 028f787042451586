"""usv_sim: the USV simulator (kinematics, heave, GPS, and the truth acoustic channel)."""
