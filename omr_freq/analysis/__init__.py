"""Analysis of designs: frequency responses, noise, metrics, stability bounds, the linearized
sampled loop, loop margins, the equivalent PID, tuning."""
