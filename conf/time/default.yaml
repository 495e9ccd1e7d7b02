dt: 0.005
t_end: 200.0
arrest_time: 40.0
# phi may at most fall to phi_keep * phi in one step (0: no limit); docs/numerics.md "Breaking-rate limit"
phi_keep: 0.5
