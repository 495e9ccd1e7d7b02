# @package _global_
# Griffith threshold in a small strip: the crack should stay put below G0/Gamma0 = 1 and run above.
geometry:
  H: 12.6
  W: 25.2
  crack_tip: 0.5
  end_margin: 3.0
load:
  G0_over_Gamma0: [0.8, 1.0, 1.2, 1.5]
time:
  t_end: 60.0
  arrest_time: 20.0
