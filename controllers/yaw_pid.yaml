# Cascade PID for yaw (paper Fig. 7, Table 7).
name: yaw_pid
axis: yaw
type: pid
design_model: none
rate_hz: 100            # ours
source: paper
reference: "Table 7"
pid:
  inner: {kp: 0.1, ki: 0.045, kd: 0.003}
  outer: {kp: 1, ki: 0, kd: 0}
  derivative_cutoff_hz: 20   # ours
limits:
  cmd: 0.5
