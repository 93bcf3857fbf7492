"""Stage 1 — impedance iteration: the model (20)–(24), LQR (11)–(12), the target impedance
(27), the stiffness formula (61) and ADP (Algorithm 1)."""
