# Paper Fig. 3 (after Chen et al. [30]): uniform magnetization, field inclined by pi/3 from
# the X-axis, beta 0.142, gamma 18.9, alpha 0.005; time traces and phase planes of eta and
# zeta over one period. The paper's text gives neither U nor P for this figure: the values
# below are assumptions (a case well past flutter with a moderate field).
name: fig3
pipe: {beta: 0.142, gamma: 18.9, alpha: 0.005}
field: {angle_deg: 60.0}
numerics: paper   # the paper's discretization: N = 4, Eq. (19)
sweep:
  U: [10.0]
  P: [10.0]
outputs: [traces, trajectory, shapes]
