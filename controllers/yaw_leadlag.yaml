# Cascade lead-lag compensator for yaw: eq. (34) C_i(s) = 100(s+3)(s+16)^2 / (s(s+50)^3),
# eq. (35) C_o(s) = 1.
name: yaw_leadlag
axis: yaw
type: leadlag
design_model: motor
rate_hz: 100            # ours
source: paper
reference: "eq. (34)-(35)"
compensator:
  inner: {gain: 100, zeros: [-3, -16, -16], poles: [0, -50, -50, -50]}
  outer: {gain: 1}
  method: tustin        # ours
limits:
  cmd: 0.5
