# J-integral contour around the tip (xi): half length ahead of / behind the tip and half height; null: H/5
J_half_length: null
J_half_height: null
# Tip-splitting (torchfrac/diagnostics/branches.py): separate phi < 1/2 runs counted in the node columns from
# branch_near to branch_far xi behind the most advanced point; >= 2 at split_samples consecutive samples: tip_split
branch_near: 2.0
branch_far: 8.0
split_samples: 2
# Energy identity (total_energy - ramp_work - treadmill_energy conserved): its relative error energy_error, against
# the initial energy, is reported once per member above energy_warn; above energy_diverged the member is diverged
energy_warn: 0.01
energy_diverged: 0.5
