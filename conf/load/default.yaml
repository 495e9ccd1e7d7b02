# G_0 / Gamma_0; a list makes a batch
G0_over_Gamma0: 2.6
