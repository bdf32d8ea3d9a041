# An annotated system file: a 10 deg roll step on the paper's linear roll model (eq. 28) with the
# 60 ms transport delay (Sec. 3.1.5), a lead-filtered PD controller at 100 Hz and a noisy angle
# sensor (Table 3's R(1,1) variance).  The controller is ours, a demo of the format, not one of the
# paper's designs (those are in controllers/ and testcases/*.yaml).
#
#   bench sim testcases/systems/example.yaml -o example.csv
#
#   ref ─▶ err ─▶ ctrl ─▶ limit ─▶ delay ─▶ plant ─┐
#           ▲(−)                                   │
#           └──────────── sensor ◀─────────────────┘
description: 10 deg roll step, linear roll axis (eq. 28) with 60 ms delay, lead-PD at 100 Hz (ours)

step_s: 0.001          # master communication step h [s]; every time is k*h on an integer clock
stop_time_s: 5.0       # default run length for `bench sim` (--stop-time overrides)

blocks:                # name -> {kind, params, rate_hz}; names become CSV columns / MCAP topics
  ref:
    kind: step         # see bench/blocks/registry.py for every kind
    params: {time_s: 0.5, initial: 0.0, final: 0.17453292519943295, unit: rad}   # 10 deg
  err:
    kind: sum
    params: {signs: "+-"}          # y = u1 - u2 (reference minus measurement)
  ctrl:
    kind: lti                      # continuous tf, discretised at the block's own 10 ms period
    params:
      num: [0.01, 0.01]            # C(s) = 0.01 (s + 1) / (0.02 s + 1)   (ours)
      den: [0.02, 1.0]
      method: zoh                  # exact for the held (zero-order-hold) input
      output_unit: "1"             # a normalised torque command tau_x_cmd
    rate_hz: 100                   # updates every 10 ticks, output held in between
  limit:
    kind: saturation
    params: {lower: -0.5, upper: 0.5}   # the paper's manual cap on normalised commands (Sec. 3.3.1)
  delay:
    kind: delay
    params: {delay_s: 0.06}        # 60 ticks; a delay off the tick grid is an error unless interpolate: true
  plant:
    kind: lti
    params:
      num: [2687.0]                # eq. (28): phi / tau_x_cmd = 2687 / (s^2 (s + 15.36))
      den: [1.0, 15.36, 0.0, 0.0]
      input_unit: "1"
      output_unit: rad
  sensor:
    kind: noise
    params: {variance: 2.5e-4, seed: 1}   # Table 3 R(1,1) is a variance [rad^2]; or give sigma
    rate_hz: 100

connections:           # "src.port -> dst.port", or a [src, dst] pair
  - ref.y -> err.u1
  - sensor.y -> err.u2
  - err.y -> ctrl.u
  - ctrl.y -> limit.u
  - limit.y -> delay.u
  - delay.y -> plant.u
  - [plant.y, sensor.u]
