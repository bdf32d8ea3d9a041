# Cascade PID for pitch (paper Fig. 7, Table 6; pitch = roll by symmetry, Sec. 3.1.2).
name: pitch_pid
axis: pitch
type: pid
design_model: none
rate_hz: 100            # ours: the paper gives no loop rate (it logged at 100 Hz)
source: paper
reference: "Table 6"
pid:
  inner: {kp: 0.066, ki: 0.23, kd: 0.0023}   # rate loop
  outer: {kp: 4, ki: 0, kd: 0}               # angle loop
  derivative_cutoff_hz: 20                   # ours: the paper gives no derivative filter
limits:
  cmd: 0.5              # Sec. 3.3.1
