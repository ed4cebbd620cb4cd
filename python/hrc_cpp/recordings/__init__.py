"""Reading recordings: wrist trajectories from text, CSV and LCM skeleton logs (io), the
lcm-logger file reader that checks every header (lcmlog), and registering a recording to a
cell model's frame when the camera moved (register)."""
