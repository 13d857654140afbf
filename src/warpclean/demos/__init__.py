"""The bundled demo clips, keyframed by our own code with artifacts put in on purpose: the single character's
step-and-reach (`step_reach`), two walkers whose paths cross (`duo`), and a kick with a ball (`kick`)."""
