# Paper Fig. 4: critical flow velocity of the uniformly magnetized pipe over the mass ratio
# beta (0 < beta <= 0.35) and the magnetic parameter P (0 <= P <= 40); stability only.
name: fig4
pipe: {gamma: 18.9, alpha: 0.0018}
numerics: {preset: paper, truncation: false}   # N = 4 as in the paper; U_cr(2N) would double the cost
sweep:
  beta: 0.01:0.35:35
  P: 0:40:41
outputs: [linear_ucr]
