dt: 0.005
t_end: 200.0
arrest_time: 40.0
