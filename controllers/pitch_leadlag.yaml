# Cascade lead-lag compensator for pitch: eq. (32) C_i(s) = 26(s+4)(s+15)(s+18) / (s(s+50)^3),
# eq. (33) C_o(s) = 3 (pitch = roll by symmetry).  Designed by the paper with a 2nd-order Pade
# model of the 60 ms delay (Sec. 3.3.4).
name: pitch_leadlag
axis: pitch
type: leadlag
design_model: motor
rate_hz: 100            # ours
source: paper
reference: "eq. (32)-(33)"
compensator:
  inner: {gain: 26, zeros: [-4, -15, -18], poles: [0, -50, -50, -50]}
  outer: {gain: 3}
  method: tustin        # ours: discretisation of the continuous design
limits:
  cmd: 0.5
