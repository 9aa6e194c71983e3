"""The walker's physics without a simulator: dynamic-similarity scaling, the energetics of
eqs. 1-5 (recovery ratios, cost of transport), the analytic spring-mass-damper walker of
eqs. 6-7 and the Fig. 5 curves built from it.  Imports neither MuJoCo nor the rest of the
package above :mod:`tendon_walker_env._validate`."""
