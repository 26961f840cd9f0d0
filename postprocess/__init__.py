"""postprocess: from LIGGGHTS dumps (or laser profiles) to h(x,t), W(t), the W^3 slope and mu_eff."""
