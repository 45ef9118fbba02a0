# Paper Fig. 5: critical flow velocity against beta for magnetic polarity patterns
# lam = 1 - s^n and the uniform pipe, without (P = 0) and with (P = 40) the field.
name: fig5
pipe: {gamma: 18.9, alpha: 0.0018}
numerics: {preset: paper, truncation: false}   # N = 4 as in the paper; U_cr(2N) would double the cost
sweep:
  beta: 0.01:0.35:35
  P: [0, 40]
  n: [1, 2, 3, 5, 10, uniform]
outputs: [linear_ucr]
