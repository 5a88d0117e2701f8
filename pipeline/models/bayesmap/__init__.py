"""Bayesian Maps (Diard, Gilet, Simonin, Bessière 2010): a map is a joint distribution
P(P L_t L_t+dt A) = P(L_t) P(P | L_t) P(L_t+dt | L_t A) P(A) over a perception P, a location
at two times and an action; behaviours are answers to questions such as P(A | P, L_t+dt = goal).

Small files, one thing each: ``terms`` (the learned terms, scikit-learn estimators),
``inversion`` (the behaviour questions as numpy tables), ``information`` (the conditional mutual
information that chooses dt), ``network`` (the same map as a pgmpy DiscreteBayesianNetwork, to
specify, learn and check), ``prox_map`` (BM_prox: terms + behaviours, saved as JSON),
``controller`` (BM_prox's closed-loop decision, its settings carried by the JSON: one loop for
every stage that drives with the map).
"""
