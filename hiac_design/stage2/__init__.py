"""Stage 2 — optimal implementation: the switched error system (48)–(53), its stability
regions, the sampled-data implementation model and the duty-cycle map."""
